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

import array
from collections import Counter
from typing import Any

import numpy as np
from rclpy.node import Node

from rsc_common.cdr import PZE_CHUNK
from rsc_common.conversions import sec_to_stamp, stamp_to_sec
from rsc_common.diagnostics import attach as attach_diagnostics
from rsc_common.node_runtime import run_node
from rsc_common.params import ParameterRefused, ParamSpec, config_from, declare_parameters, specs_of
from rsc_common.qos import SENSOR, SENSOR_STREAM, fresh, overridable
from rsc_common.subscriptions import decoding
from rsc_common.validation import Reason, StampOrder, check_int, check_names, check_size, check_stamp
from rsc_common.warnings import ThrottledWarner
from rsc_msgs.msg import PzeChunk, PzeFeatures
from rsc_sensing.pze_features import (
    CONTINUITY_BRIDGED,
    CONTINUITY_GAP,
    MAX_SAMPLE_INDEX,
    FeatureConfig,
    FeatureFrame,
    PzeFeatureExtractor,
)

PARAMS = (
    *specs_of(FeatureConfig),
    ParamSpec(
        "max_bridge_gap",
        0.02,
        "Longest input gap bridged with the window and filter state kept [s]; a longer gap restarts the window.",
        low=0.0,
        high=0.2,
    ),
    ParamSpec(
        "restart_after",
        1.0,
        "A chunk whose index (or stamp) is more than this behind the expected one restarts the stream; "
        "less behind, it is a duplicate or reordered chunk and dropped [s].",
        low=0.0,
        high=3600.0,
    ),
    ParamSpec("log_interval", 2.0, "Minimum time between two identical continuity warnings [s].", low=0.0, high=3600.0),
)

_FEATURE_PARAMS = ("window_samples", "hop_samples", "band_edges_hz", "filter_low_hz", "filter_high_hz")


def bridge_samples_from(values: dict[str, Any]) -> int:
    """``max_bridge_gap`` [s] in samples of the configured stream rate (rounded)."""
    return round(float(values["max_bridge_gap"]) * float(values["sample_rate"]))


def reorder_samples_from(values: dict[str, Any]) -> int:
    """``restart_after`` [s] in samples of the configured stream rate (rounded)."""
    return round(float(values["restart_after"]) * float(values["sample_rate"]))


def feature_config_from(values: dict[str, Any]) -> FeatureConfig:
    """FeatureConfig of a parameter set (raises ValueError with the reason)."""
    return config_from(FeatureConfig, values)


class PzeStreamNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("pze_stream", **kwargs)
        self.params = declare_parameters(self, PARAMS, on_change=self._on_change)
        try:
            config = feature_config_from(self.params)
        except ValueError as exc:
            raise ParameterRefused(f"feature parameters: {exc}") from exc
        self.extractor = PzeFeatureExtractor(config, bridge_samples_from(self.params), reorder_samples_from(self.params))
        self.channel_names: list[str] | None = None
        self.malformed = 0
        #: Chunks dropped by input validation, and each warning kind (for tests and status).
        self.counts: Counter[str] = Counter()
        # Stamps must increase while the index goes on; at a (re)start of the stream, sim
        # time may start at 0 (the first chunk holds sample 0 at t = 0).
        self._stamps = StampOrder("header.stamp", self.params["restart_after"])
        self._warn = ThrottledWarner(
            self, lambda: self.params["log_interval"], self.counts, with_count=False,
            now=lambda: self.get_clock().now().nanoseconds * 1e-9,
        )
        self.pub = self.create_publisher(
            PzeFeatures, "tactile/pze/features", fresh(SENSOR), qos_overriding_options=overridable()
        )
        # Taken as bytes and decoded straight into a float32 array (rsc_common.cdr).
        self.sub = self.create_subscription(
            PzeChunk, "tactile/pze/raw", decoding(PZE_CHUNK, self.on_chunk, self._malformed_chunk), fresh(SENSOR_STREAM),
            qos_overriding_options=overridable(), raw=True,
        )
        self.get_logger().info(
            f"window {config.window_samples} samples ({config.window_s * 1e3:.1f} ms), hop {config.hop_samples} "
            f"({config.hop_s * 1e3:.1f} ms), bands {list(config.band_edges_hz)} Hz, "
            f"band-pass {config.filter_low_hz}-{config.filter_high_hz} Hz, gaps up to "
            f"{self.extractor.max_bridge_samples} samples ({self.params['max_bridge_gap'] * 1e3:.1f} ms) bridged"
        )
        self.diag = attach_diagnostics(self, ["tactile/pze/raw"], self._warn)

    def _on_change(self, changes: dict[str, Any]) -> str | None:
        if not any(k in _FEATURE_PARAMS for k in changes):
            self.params.update(changes)
            if "max_bridge_gap" in changes:
                # Takes effect at the next gap; the stream goes on.
                self.extractor.max_bridge_samples = bridge_samples_from(self.params)
            if "restart_after" in changes:
                self.extractor.max_reorder_samples = reorder_samples_from(self.params)
                self._stamps.restart_after = float(self.params["restart_after"])
            return None
        merged = {**self.params, **changes}
        try:
            config = feature_config_from(merged)
        except ValueError as exc:
            return f"feature parameters refused: {exc}"
        self.params = merged
        self.extractor = PzeFeatureExtractor(config, bridge_samples_from(merged), reorder_samples_from(merged))
        self.get_logger().info(f"feature layout changed to {config.to_dict()}; stream restarted")
        return None

    def _malformed_chunk(self, exc: Exception) -> None:
        self.malformed += 1
        self._warn("malformed_chunk", f"malformed PzE chunk skipped ({self.malformed} so far): {exc}")

    def validate(self, msg: PzeChunk) -> Reason | None:
        """Why ``msg`` must be dropped (None: process it). Checks only, no state change."""
        n, c = int(msg.num_samples), int(msg.num_channels)
        why = check_size(msg.data, "data", n * c, f"num_samples x num_channels = {n} x {c}") or check_size(
            msg.channel_names, "channel_names", c, "num_channels"
        )
        if why is not None:
            return why
        if (why := check_int(msg.first_sample_index, "first_sample_index", 0, MAX_SAMPLE_INDEX - n)) is not None:
            return why
        expected = self.extractor.expected_index
        if expected is None or msg.first_sample_index < expected:
            # A new stream (start, or after a reset: sim time may start again at 0), or
            # behind the expected index, where the extractor decides (a duplicate is
            # dropped and flagged, an index restart restarts): only the stamp's range.
            self._stamps.restarted = None
            why = check_stamp(msg.header.stamp, allow_zero=True)
        else:
            why = self._stamps.check(msg.header.stamp)
        return why or check_names(msg.channel_names, "channel_names")

    def on_chunk(self, msg: PzeChunk) -> None:
        self.diag.health.received("tactile/pze/raw", stamp_to_sec(msg.header.stamp))
        why = self.validate(msg)
        if why is not None:
            self.malformed += 1
            what = "malformed PzE chunk skipped" if why.field in ("data", "channel_names") else "PzE chunk dropped"
            self._warn(f"invalid_{why.field}", f"{what} ({self.malformed} so far): {why}")
            return
        n, c = int(msg.num_samples), int(msg.num_channels)
        if self._stamps.restarted is not None:
            self._warn("stamp_restart", f"PzE {self._stamps.restarted}")
            self.extractor.reset(str(self._stamps.restarted))
        names = list(msg.channel_names)
        if self.channel_names is not None and names != self.channel_names and c == self.extractor.config.num_channels:
            self._warn("layout", f"PzE channel names changed from {self.channel_names} to {names}; stream restarted")
            self.extractor.reset("channel names changed")
        if c == self.extractor.config.num_channels:
            self.channel_names = names
        frames = self.extractor.push_interleaved(
            msg.first_sample_index, msg.data, c, stamp_to_sec(msg.header.stamp), float(msg.sample_rate)
        )
        if n and self.extractor.expected_index == int(msg.first_sample_index) + n:
            self._stamps.accept(msg.header.stamp)  # the extractor took the chunk
        counters = self.extractor.counters
        for ev in self.extractor.pop_events():
            text = f"PzE continuity: {ev.message}"
            if ev.code == CONTINUITY_BRIDGED:
                text += f" (bridged gaps so far: {counters.bridged_gaps}, {counters.bridged_samples} samples)"
            elif ev.code == CONTINUITY_GAP:
                text += f" (max_bridge_gap {self.params['max_bridge_gap']} s; restarts so far: {counters.gaps})"
            self._warn(f"continuity{ev.code}", text)
        for f in frames:
            try:
                out = self.to_msg(f, msg.header.frame_id)
            except ValueError as exc:  # a stamp past the int32 seconds of the message
                self._warn("output_stamp", f"feature frame ending at index {f.last_sample_index} not published: {exc}")
                continue
            self.pub.publish(out)

    def to_msg(self, f: FeatureFrame, frame_id: str) -> PzeFeatures:
        """The message of a frame (ValueError if its stamp cannot be a message stamp)."""
        cfg = self.extractor.config
        out = PzeFeatures()
        out.header.stamp = sec_to_stamp(f.stamp)
        out.header.frame_id = frame_id
        out.last_sample_index = int(f.last_sample_index)
        out.window_samples = cfg.window_samples
        out.hop_samples = cfg.hop_samples
        out.sample_rate = cfg.sample_rate
        out.num_channels = cfg.num_channels
        out.num_bands = cfg.num_bands
        out.channel_names = list(self.channel_names or [])
        # float32[] fields are array.array('f'): filled from the arrays' bytes, no
        # per-element conversion (the message setter takes an array.array as it is).
        out.band_low_hz = _f32(cfg.band_low_hz)
        out.band_high_hz = _f32(cfg.band_high_hz)
        out.log_energy = _f32(f.log_energy)
        out.channel_valid = f.channel_valid.tolist()
        out.continuity = int(f.continuity)
        out.status_message = f.status_message
        return out


def _f32(values: Any) -> array.array:
    out = array.array("f")
    out.frombytes(np.ascontiguousarray(values, dtype=np.float32).tobytes())
    return out


def main(args: list[str] | None = None) -> int:
    return run_node(PzeStreamNode, args)
