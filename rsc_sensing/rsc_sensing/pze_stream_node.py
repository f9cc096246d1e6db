"""Node ``pze_stream``: raw PzE chunks in, spectral feature frames out.

Thin wrapper of :class:`rsc_sensing.pze_features.PzeFeatureExtractor`: converts
``rsc_msgs/PzeChunk`` to arrays, publishes one ``rsc_msgs/PzeFeatures`` per hop stamped
with the sensor time of the newest sample of its window, and reports continuity faults
(gaps, duplicates/reordering, NaN/inf, wrong layout) in the log and in each frame's
``continuity``/``status_message``. A gap of at most ``max_bridge_gap`` is bridged
(window kept, frames flagged ``CONTINUITY_BRIDGED``), a longer one restarts the window
(``CONTINUITY_GAP``); an index far behind the expected one (a driver restart, or the
return after one chunk that jumped ahead) restarts it (``CONTINUITY_RESET``).

Input validation (rsc_common.validation), at the top of the callback: a chunk with an
invalid stamp (nanosec >= 10^9, negative, beyond the
far-future bound, or not after the previous chunk's while the index goes on; zero only
at a (re)start of the stream), an index
whose chunk would overflow int64, inconsistent array lengths or duplicated channel names
is dropped with a throttled warning per field that names the field and the value; the
next good chunk is processed normally. See rsc_sensing/PZE_STREAM.md.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

from rclpy.node import Node

from rsc_common.cdr import PZE_CHUNK
from rsc_common.conversions import stamp_to_sec
from rsc_common.diagnostics import attach as attach_diagnostics
from rsc_common.node_runtime import run_node
from rsc_common.params import ParameterRefused, ParamSpec, declare_parameters, specs_of
from rsc_common.qos import SENSOR, SENSOR_STREAM, fresh, overridable
from rsc_common.subscriptions import decoding
from rsc_common.validation import StampOrder
from rsc_common.warnings import ThrottledWarner
from rsc_msgs.msg import PzeChunk, PzeFeatures
from rsc_sensing.pze_features import FeatureConfig, PzeFeatureExtractor
from rsc_sensing.pze_intake import (
    FEATURE_PARAMS,
    MAX_BRIDGE_GAP_DOC,
    MAX_BRIDGE_GAP_S,
    RESTART_AFTER_DOC,
    RESTART_AFTER_S,
    PzeChunkIntake,
    bridge_samples_from,
    feature_config_from,
    reorder_samples_from,
)

PARAMS = (
    *specs_of(FeatureConfig),
    ParamSpec("max_bridge_gap", MAX_BRIDGE_GAP_S, MAX_BRIDGE_GAP_DOC, low=0.0, high=0.2),
    ParamSpec("restart_after", RESTART_AFTER_S, RESTART_AFTER_DOC, low=0.0, high=3600.0),
    ParamSpec("log_interval", 2.0, "Minimum time between two identical continuity warnings [s].", low=0.0, high=3600.0),
)

__all__ = ["PARAMS", "PzeStreamNode", "bridge_samples_from", "feature_config_from", "main", "reorder_samples_from"]


class PzeStreamNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("pze_stream", **kwargs)
        self.params = declare_parameters(self, PARAMS, on_change=self._on_change)
        #: Chunks dropped by input validation, and each warning kind (for tests and status).
        self.counts: Counter[str] = Counter()
        self._warn = ThrottledWarner(
            self, lambda: self.params["log_interval"], self.counts, with_count=False,
            now=lambda: self.get_clock().now().nanoseconds * 1e-9,
        )
        try:
            self.intake = PzeChunkIntake(self.params, self._warn)
        except ValueError as exc:
            raise ParameterRefused(f"feature parameters: {exc}") from exc
        self.pub = self.create_publisher(
            PzeFeatures, "tactile/pze/features", fresh(SENSOR), qos_overriding_options=overridable()
        )
        # Taken as bytes and decoded straight into a float32 array (rsc_common.cdr).
        self.sub = self.create_subscription(
            PzeChunk, "tactile/pze/raw", decoding(PZE_CHUNK, self.on_chunk, self.intake.malformed_bytes),
            fresh(SENSOR_STREAM), qos_overriding_options=overridable(), raw=True,
        )
        self.get_logger().info(self.intake.describe())
        self.diag = attach_diagnostics(self, ["tactile/pze/raw"], self._warn)

    # The stream's state lives in the intake (shared with slip_detector's pze_input: raw).
    @property
    def extractor(self) -> PzeFeatureExtractor:
        return self.intake.extractor

    @property
    def _stamps(self) -> StampOrder:
        return self.intake.stamps

    def _on_change(self, changes: dict[str, Any]) -> str | None:
        why = self.intake.reconfigure(changes)
        if why is None:
            self.params.update(changes)
            if any(k in FEATURE_PARAMS for k in changes):
                self.get_logger().info(f"feature layout changed to {self.intake.config.to_dict()}; stream restarted")
        return why

    def on_chunk(self, msg: PzeChunk) -> None:
        self.diag.health.received("tactile/pze/raw", stamp_to_sec(msg.header.stamp))
        for out in self.intake.take(msg):
            self.pub.publish(out)


def main(args: list[str] | None = None) -> int:
    return run_node(PzeStreamNode, args)
