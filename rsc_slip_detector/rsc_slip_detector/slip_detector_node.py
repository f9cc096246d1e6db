"""Node ``slip_detector``: PzE feature frames + joint efforts + PzR pad loads in, slip state out.

Thin wrapper of the streaming detectors (:mod:`rsc_slip_detector.gru`,
:mod:`rsc_slip_detector.baseline`): one ``rsc_msgs/SlipState`` per ``PzeFeatures``
frame, stamped with the frame's sensor stamp. Frames and joint states are paired by stamp
(:mod:`rsc_slip_detector.pairing`, the policy the model was trained with): the effort of a
frame is the newest joint state stamped at or before it, and a frame waits (at most
``effort_wait`` of wall time) until a later joint state proves that pairing final, so a
decision never depends on which stream DDS delivered first. A frame decided without that
proof says so in its status. Joint states come at 1 kHz and have no callback: each feature
frame first takes those that arrived, and while a frame waits a 1 ms steady timer takes
them (it is cancelled when none waits). PzR frames (``tactile/pzr/frames``) give each pad's contact
state and normal load (:mod:`rsc_sensing.pad_load`); a frame reads those of the newest PzR
frame stamped at or before ``t - PZR_LAG``: pads that touch nothing are gated out, and the
GRU reads the loads. A missing, corrupt or mismatched model file stops the node at start
(exit code 2, reason on stderr).

The feature layout a frame carries (rate, channels, window, hop, bands) is checked against
the model's on every frame; the front end it does not carry (band-pass, mains notches:
:data:`rsc_sensing.pze_intake.FRONT_END_PARAMS`) is asked of each node that publishes the
feature topic, over its parameter service, once (:mod:`rsc_common.peer_params`). One that
differs from the model's is logged as an error and reported ERROR on ``/diagnostics`` while
it publishes; frames are still decided (the reflex is not switched off by a setting).

A model that holds its training's PzE noise-level ranges (metadata ``input_ranges``) gets
each frame's band energies checked against them (:mod:`rsc_slip_detector.input_range`): a
pad whose noise level stays far outside what the training saw (an amplifier ten times
noisier, a dead channel) is a WARN on ``/diagnostics`` that names the pad and the band; the
decisions are unchanged.

``pze_input: raw`` (read-only; default ``features``): the node takes the raw PzE chunks
(``tactile/pze/raw``) itself and makes the feature frames in its own process with the
``pze_stream`` core (:class:`rsc_sensing.pze_intake.PzeChunkIntake`, the model's feature
layout, ``max_bridge_gap``), handing each to the same decision path by a call: the same
frames and decisions as the two nodes, without the feature topic's DDS hop and one process
fewer (issue 11: the product's CPU per message). No ``pze_stream`` node then runs; the
frames are published on ``tactile/pze/features`` only with ``publish_features: true``.

Input validation (rsc_common.validation), at the top of each callback. A feature frame is
dropped, with a throttled warning per field that names the field and the value, when its
array lengths disagree with num_channels / num_bands, its stamp is invalid (nanosec >=
10^9, zero, negative, beyond the far-future bound) or not after the previous frame's
(a stamp more than ``restart_after`` earlier restarts the stream: the detector resets),
its continuity code is unknown, a log energy is non-finite or outside
[LOG_ENERGY_MIN, LOG_ENERGY_MAX], or a channel name is unknown or duplicated (channels
are mapped by name to the detector's pads, whatever their order in the message). A joint
state is skipped when its stamp is invalid, a configured joint is missing or duplicated,
or an effort is non-finite or beyond ``EFFORT_BOUND_FACTOR`` times the joint's torque
limit. A PzR frame is dropped when its stamp is invalid or not after the previous one's; a
pad in it with an unknown or duplicated name, the wrong size or pitch or a non-finite
pressure is ignored (that pad keeps its last load and is not gated out). The model state is
never fed a non-finite value.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from sensor_msgs.msg import JointState

from rsc_common.cdr import JOINT_STATE, PZE_CHUNK
from rsc_common.conversions import sec_to_stamp, stamp_to_sec
from rsc_common.diagnostics import attach as attach_diagnostics
from rsc_common.health import ERROR, WARN
from rsc_common.node_runtime import run_node
from rsc_common.params import ParameterRefused, ParamSpec, config_from, declare_parameters, specs_of
from rsc_common.peer_params import PublisherParameters
from rsc_common.qos import RELIABLE, SENSOR, SENSOR_STREAM, fresh, overridable
from rsc_common.subscriptions import POLL_PERIOD, Polled, decoding, run_timer_while, take_pending
from rsc_common.validation import (
    DEFAULT_RESTART_AFTER,
    JointStateCheck,
    NameMap,
    Reason,
    StampOrder,
    check_choice,
    check_names,
    check_range,
    check_size,
    check_stamp,
)
from rsc_common.warnings import ThrottledWarner
from rsc_description.hand import JOINT_NAMES, PAD_NAMES, default_hand
from rsc_msgs.msg import PzeChunk, PzeFeatures, PzrFrame, SlipState
from rsc_sensing.pze_features import (
    CONTINUITY_CODES,
    CONTINUITY_GAP,
    CONTINUITY_RESET,
    ENERGY_FLOOR,
    FeatureConfig,
    FeatureFrame,
)
from rsc_sensing.pze_intake import (
    FRONT_END_PARAMS,
    MAX_BRIDGE_GAP_DOC,
    MAX_BRIDGE_GAP_S,
    PzeChunkIntake,
    front_end_differences,
    stream_values,
)
from rsc_slip_detector.baseline import BaselineParams, BaselineSlipDetector, default_baseline_path, load_baseline
from rsc_slip_detector.detector import (
    STATUS_DEGRADED,
    STATUS_INPUT_RESET,
    STATUS_OK,
    DecisionConfig,
    SlipDecision,
    StreamingDetector,
)
from rsc_slip_detector.gru import GruSlipDetector, ModelError, default_model_path
from rsc_slip_detector.input_range import FloorMonitor, FloorRanges
from rsc_slip_detector.pairing import EffortBuffer, EffortPairer, PadLoadStream, Paired

PARAMS = (
    ParamSpec("detector", "gru", "Which detector decides.", choices=("gru", "baseline"), read_only=True),
    ParamSpec("model_path", "", "GRU model file; empty = the model shipped in the package share folder.", read_only=True),
    *specs_of(DecisionConfig),
    ParamSpec(
        "use_model_thresholds",
        True,
        "Start from the decision thresholds stored in the model (GRU) or baseline file instead of the parameters above.",
        read_only=True,
    ),
    ParamSpec("effort_max_age", 0.1, "Joint states older than this before a frame count as missing [s].", low=0.0, high=10.0),
    ParamSpec(
        "effort_wait",
        0.01,
        "Longest wall time a feature frame waits for the joint state that makes its effort pairing final; "
        "past it the frame is decided with the efforts present and its status says so [s].",
        low=0.0,
        high=60.0,
    ),
    ParamSpec(
        "baseline_path",
        "",
        "Tuned baseline file (JSON); empty = the one shipped in the package share folder, else built-in defaults.",
        read_only=True,
    ),
    ParamSpec(
        "restart_after",
        DEFAULT_RESTART_AFTER,
        "A feature frame stamped more than this before the newest one restarts the stream (detector reset); "
        "less before, it is a duplicate or reordered frame and dropped [s].",
        low=0.0,
        high=3600.0,
    ),
    ParamSpec("log_interval", 2.0, "Minimum time between two identical warnings [s].", low=0.0, high=3600.0),
    ParamSpec(
        "pze_input",
        "features",
        "What PzE input the node takes: 'features' (frames from pze_stream) or 'raw' (the raw chunks, featurized "
        "in this process with the pze_stream core and the model's feature layout: no pze_stream node runs).",
        choices=("features", "raw"),
        read_only=True,
    ),
    ParamSpec("max_bridge_gap", MAX_BRIDGE_GAP_S, f"With pze_input 'raw': {MAX_BRIDGE_GAP_DOC}", low=0.0, high=0.2),
    ParamSpec(
        "publish_features",
        False,
        "With pze_input 'raw': publish the frames made here on tactile/pze/features too (recording, viewers).",
        read_only=True,
    ),
)

#: [log10(V^2)] accepted log band energies: pze_stream's floor is log10(ENERGY_FLOOR) = -14
#: and float32 samples cannot give more than ~80.
LOG_ENERGY_MIN = float(np.log10(ENERGY_FLOOR)) - 1.0
LOG_ENERGY_MAX = 100.0
#: A measured joint torque beyond this multiple of the joint's torque limit is refused.
EFFORT_BOUND_FACTOR = 10.0

_DECISION_PARAMS = tuple(s.name for s in specs_of(DecisionConfig))
#: Prefix of the warning kinds of the PzE stream run here (``pze_input: raw``).
PZE_KIND = "pze_"
#: [s] how often the feature publishers are looked up (each new one is asked its front end once).
FRONT_END_POLL_S = 1.0


class ModelRefused(ParameterRefused):
    """The model file named by ``model_path`` cannot be used (node refuses to start)."""


def frame_from_msg(msg: PzeFeatures) -> tuple[FeatureFrame, dict[str, Any]]:
    """The core frame and its layout fields (FeatureConfig keywords) from a message.

    Raises ValueError if the message's array lengths are inconsistent.
    """
    c, b = int(msg.num_channels), int(msg.num_bands)
    if len(msg.log_energy) != c * b or len(msg.channel_valid) != c or len(msg.band_low_hz) != b or len(msg.band_high_hz) != b:
        raise ValueError(
            f"inconsistent feature frame: {c} channels x {b} bands but len(log_energy)={len(msg.log_energy)}, "
            f"len(channel_valid)={len(msg.channel_valid)}, {len(msg.band_low_hz)}/{len(msg.band_high_hz)} band edges"
        )
    edges = [float(v) for v in msg.band_low_hz] + ([float(msg.band_high_hz[-1])] if b else [])
    cfg_fields = layout_fields(msg.sample_rate, c, msg.window_samples, msg.hop_samples, edges)
    frame = FeatureFrame(
        last_sample_index=int(msg.last_sample_index),
        stamp=stamp_to_sec(msg.header.stamp),
        log_energy=np.asarray(msg.log_energy, dtype=np.float32).reshape(c, b),
        channel_valid=np.asarray(msg.channel_valid, dtype=bool),
        continuity=int(msg.continuity),
        status_message=msg.status_message,
    )
    return frame, cfg_fields


def layout_fields(sample_rate: float, num_channels: int, window_samples: int, hop_samples: int,
                  band_edges_hz: Any) -> dict[str, Any]:
    """A frame's layout fields (FeatureConfig keywords), as :func:`layout_matches` compares them."""
    return {"sample_rate": float(sample_rate), "num_channels": int(num_channels), "window_samples": int(window_samples),
            "hop_samples": int(hop_samples), "band_edges_hz": tuple(float(e) for e in band_edges_hz)}


def layout_matches(cfg: FeatureConfig, fields: dict) -> bool:
    """True if a frame's layout fields are ``cfg``'s (band edges within 1e-3 Hz)."""
    return _layout_matches(cfg, tuple(fields.items()))


@functools.lru_cache(maxsize=64)  # every frame of a stream has the same layout
def _layout_matches(cfg: FeatureConfig, items: tuple) -> bool:
    fields = dict(items)
    return (
        cfg.num_channels == fields["num_channels"]
        and cfg.window_samples == fields["window_samples"]
        and cfg.hop_samples == fields["hop_samples"]
        and abs(cfg.sample_rate - fields["sample_rate"]) <= 1e-6 * cfg.sample_rate
        and len(cfg.band_edges_hz) == len(fields["band_edges_hz"])
        and np.allclose(cfg.band_edges_hz, fields["band_edges_hz"], rtol=1e-5, atol=1e-3)
    )


def decision_to_msg(d: SlipDecision, stamp: Time, frame_id: str, channel_names: list[str]) -> SlipState:
    """The SlipState of a decision (ValueError if its onset cannot be a message stamp:
    never for an onset of a validated frame)."""
    out = SlipState()
    out.header.stamp = stamp
    out.header.frame_id = frame_id
    out.detector = d.detector
    out.channel_names = list(channel_names)
    out.probability = d.probability.astype(float).tolist()
    out.slip = bool(d.slip)
    out.confidence = float(d.confidence)
    out.slip_duration = float(d.slip_duration)
    out.onset_stamp = sec_to_stamp(d.onset_stamp) if d.onset_stamp is not None else Time()
    out.compute_time_ms = float(d.compute_time_ms)
    out.status = int(d.status)
    out.status_message = d.status_message
    return out


class SlipDetectorNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("slip_detector", **kwargs)
        self.params = declare_parameters(self, PARAMS, on_change=self._on_change)
        self.detector: StreamingDetector | None = None
        self.model_path = ""
        #: The PzE noise levels against the model's training ranges (None: the model has none).
        self.level_monitor: FloorMonitor | None = None
        try:
            own_decision = self._decision(self.params)
        except ValueError as exc:
            # The hysteresis parameters themselves, not the model file, are at fault.
            raise ParameterRefused(
                f"parameters 'on_threshold' ({self.params['on_threshold']}) and 'off_threshold' "
                f"({self.params['off_threshold']}): {exc}"
            ) from exc
        if self.params["detector"] == "gru":
            path = self.params["model_path"] or str(default_model_path())
            try:
                decision = None if self.params["use_model_thresholds"] else own_decision
                self.detector = GruSlipDetector.load(
                    path, decision=decision, expect_channels=PAD_NAMES, expect_joints=JOINT_NAMES
                )
            except (ModelError, ValueError) as exc:
                raise ModelRefused(f"parameter 'model_path' ({path!r}): {exc}") from exc
            self.model_path = path
            self.get_logger().info(
                f"GRU model {path}: features {self.detector.feature_config.to_dict()}, "
                f"decision {self.detector.decision_config}"
            )
            ranges = (self.detector.metadata.get("input_ranges") or {}).get("noise_level")
            if ranges is not None:  # checked by GruSlipDetector.load (a bad one is a ModelError above)
                self.level_monitor = FloorMonitor(FloorRanges.from_dict(ranges), self.detector.feature_config.hop_s)
        else:
            path = self.params["baseline_path"] or str(default_baseline_path())
            try:
                if self.params["baseline_path"] or Path(path).is_file():
                    self.baseline_params, tuned = load_baseline(path)
                    self.baseline_path = path
                else:
                    self.baseline_params, tuned = BaselineParams(), own_decision
                    self.baseline_path = ""
            except ValueError as exc:
                raise ModelRefused(f"parameter 'baseline_path' ({path!r}): {exc}") from exc
            self.baseline_decision = tuned if self.params["use_model_thresholds"] else own_decision
            self.get_logger().info(
                f"baseline {self.baseline_path or '(built-in defaults)'}: {self.baseline_params}, {self.baseline_decision}"
            )
        self.efforts = EffortBuffer(JOINT_NAMES, self.params["effort_max_age"])
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.pairer = EffortPairer(
            self.efforts, self.params["effort_wait"], lambda: steady.now().nanoseconds * 1e-9
        )
        self.counters = {"frames": 0, "skipped_frames": 0, "skipped_joint_states": 0, "resets": 0, "late_efforts": 0,
                         "pzr_frames": 0, "skipped_pzr_frames": 0, "late_pzr": 0}
        hand = default_hand()
        self.pad_loads = PadLoadStream(PAD_NAMES, hand.pad.rows, hand.pad.cols, hand.pad.pitch)
        self._pzr_stamps = StampOrder("header.stamp", self.params["restart_after"])
        #: Each warning kind (one per refused field, "invalid_<field>"), for tests and status.
        self.counts: Counter[str] = Counter()
        self._frame_stamps = StampOrder("header.stamp", self.params["restart_after"])
        self._channels: NameMap | None = None
        limits = hand.joint_limits()
        self._joint_check = JointStateCheck(
            JOINT_NAMES, effort_bound=[EFFORT_BOUND_FACTOR * limits[n][2] for n in JOINT_NAMES], need=("effort",)
        )
        self._warn = ThrottledWarner(
            self, lambda: self.params["log_interval"], self.counts, with_count=False,
            now=lambda: self.get_clock().now().nanoseconds * 1e-9,
        )
        self.pub = self.create_publisher(SlipState, "slip/state", fresh(RELIABLE), qos_overriding_options=overridable())
        # Taken as bytes and decoded straight into arrays (rsc_common.cdr): ~40 us less per message.
        # No callback (Polled): the 1 kHz joint states wait in the middleware's history and are
        # taken when a feature frame comes (625/s), and by the poll timer while a frame waits.
        self._js_sub = self.create_subscription(
            JointState, "joint_states", decoding(JOINT_STATE, self.on_joints, self._malformed_joints),
            fresh(SENSOR_STREAM), qos_overriding_options=overridable(), raw=True, callback_group=Polled(),
        )
        self.intake: PzeChunkIntake | None = None
        #: Feature publishers whose front end differs from the model's (fqn -> what differs).
        self.front_end_mismatch: dict[str, str] = {}
        self._raw_fields: dict[str, Any] | None = None  # the layout of the frames made here
        self.features_pub = None
        if self.params["pze_input"] == "raw":
            # pze_stream's core in this process: its frames go to the pairing by a call. Its
            # refusals and continuity faults are this node's warnings, as "pze_<kind>" (so
            # /diagnostics lists them too).
            cfg = self.detector.feature_config if self.detector is not None else FeatureConfig()
            try:
                self.intake = PzeChunkIntake(
                    stream_values(cfg, self.params["max_bridge_gap"], self.params["restart_after"]),
                    lambda kind, text: self._warn(f"{PZE_KIND}{kind}", text))
            except ValueError as exc:
                raise ParameterRefused(f"parameter 'pze_input' (raw): the feature layout {cfg.to_dict()}: {exc}") from exc
            if self.params["publish_features"]:
                self.features_pub = self.create_publisher(
                    PzeFeatures, "tactile/pze/features", fresh(SENSOR), qos_overriding_options=overridable())
            # Taken as bytes and decoded straight into a float32 array (rsc_common.cdr).
            self.create_subscription(
                PzeChunk, "tactile/pze/raw", decoding(PZE_CHUNK, self.on_chunk, self.intake.malformed_bytes),
                fresh(SENSOR_STREAM), qos_overriding_options=overridable(), raw=True,
            )
            # The layout fields of every frame made here (frame_from_msg's for a message).
            self._raw_fields = layout_fields(cfg.sample_rate, cfg.num_channels, cfg.window_samples, cfg.hop_samples,
                                             cfg.band_edges_hz)
            self.get_logger().info(f"PzE input raw, featurized here: {self.intake.describe()}")
        else:
            features_sub = self.create_subscription(
                PzeFeatures, "tactile/pze/features", self.on_features, fresh(SENSOR_STREAM),
                qos_overriding_options=overridable()
            )
            if self.detector is not None and self.params["detector"] == "gru":
                # The band-pass and mains notches the model was trained with are not in a
                # frame: ask the publishers (pze_stream) for theirs, once each.
                self._front_end = PublisherParameters(
                    self, features_sub.topic_name, FRONT_END_PARAMS, self._front_end_answer,
                    on_gone=lambda fqn: self.front_end_mismatch.pop(fqn, None))
                self.create_timer(FRONT_END_POLL_S, self._front_end.poll, clock=steady)
        self.create_subscription(
            PzrFrame, "tactile/pzr/frames", self.on_pzr, fresh(SENSOR_STREAM), qos_overriding_options=overridable()
        )
        # Frames held for their effort are released by the joint state that makes their
        # pairing final, or once they waited effort_wait (steady wall time): this timer takes
        # the joint states while a frame waits, and is cancelled when none does.
        self._joint_poll = self.create_timer(POLL_PERIOD, self._poll_joints, clock=steady)
        self._joint_poll.cancel()
        inputs = ["tactile/pze/features", "joint_states", "tactile/pzr/frames"]
        if self.intake is not None:
            inputs.insert(0, "tactile/pze/raw")
        self.diag = attach_diagnostics(self, inputs, self._warn, self._findings)

    @staticmethod
    def _decision(values: dict[str, Any]) -> DecisionConfig:
        return config_from(DecisionConfig, values)

    def _on_change(self, changes: dict[str, Any]) -> str | None:
        merged = {**self.params, **changes}
        if any(k in _DECISION_PARAMS for k in changes):
            try:
                dec = self._decision(merged)
            except ValueError as exc:
                return str(exc)
            if self.detector is not None:
                self.detector.decision_config = dec
            if self.params["detector"] == "baseline":
                self.baseline_decision = dec
        self.params = merged
        self.efforts.max_age = float(merged["effort_max_age"])
        self.pairer.budget = float(merged["effort_wait"])
        self._frame_stamps.restart_after = float(merged["restart_after"])
        self._pzr_stamps.restart_after = float(merged["restart_after"])
        if self.intake is not None:
            self.intake.reconfigure({k: merged[k] for k in ("max_bridge_gap", "restart_after") if k in changes})
        return None

    def _front_end_answer(self, fqn: str, values: dict[str, Any]) -> None:
        diffs = front_end_differences(self.detector.feature_config, values)
        if diffs:
            self.front_end_mismatch[fqn] = ", ".join(diffs)
            self.get_logger().error(
                f"feature publisher {fqn} runs {self.front_end_mismatch[fqn]}: the model {self.model_path} was "
                "trained on features made otherwise, so its decisions are not the trained ones; set that node's "
                "parameters to the model's (or run this node with pze_input: raw)")
        else:
            self.front_end_mismatch.pop(fqn, None)

    def _findings(self) -> tuple[list[tuple[int, str]], dict[str, Any]]:
        """The decision counters for /diagnostics (the frames decided without a final
        effort or PzR pairing are those whose decision may differ from offline), and an
        error while a feature publisher's front end differs from the model's."""
        found = [(ERROR, f"feature front end of {fqn} is not the model's: {what}")
                 for fqn, what in sorted(self.front_end_mismatch.items())]
        if self.level_monitor is not None and self.level_monitor.outside:
            edges = self.detector.feature_config.band_edges_hz
            bands = [f"{a:g}-{b:g} Hz" for a, b in itertools.pairwise(edges)]
            found += [(WARN, line) for line in self.level_monitor.findings(list(self.detector.channel_names), bands)]
        c = self.counters
        values = {"frames decided": c["frames"], "late efforts": c["late_efforts"], "late PzR": c["late_pzr"],
                  "state resets": c["resets"], "skipped frames": c["skipped_frames"],
                  "skipped joint states": c["skipped_joint_states"], "skipped PzR frames": c["skipped_pzr_frames"]}
        values["PzE noise-level check"] = (
            "the model's training ranges" if self.level_monitor is not None else "off (the model holds no ranges)")
        if self.intake is not None:  # the PzE stream run here (pze_input: raw)
            k = self.intake.extractor.counters
            values.update({"PzE chunks": k.chunks, "PzE chunks refused": self.intake.malformed,
                           "PzE gaps bridged": k.bridged_gaps, "PzE gaps restarted": k.gaps})
        return found, values

    def _malformed_joints(self, exc: Exception) -> None:
        self.counters["skipped_joint_states"] += 1
        self._warn("malformed_joint_state", f"joint state skipped ({self.counters['skipped_joint_states']} so far): {exc}")

    def on_joints(self, msg: JointState) -> None:
        self.diag.health.received("joint_states", stamp_to_sec(msg.header.stamp))
        why = check_stamp(msg.header.stamp)
        checked = None
        if why is None:
            checked, why = self._joint_check.check(msg.name, effort=msg.effort)
        if why is not None:
            self.counters["skipped_joint_states"] += 1
            self._warn(f"invalid_joint_{why.field}",
                       f"joint state skipped ({self.counters['skipped_joint_states']} so far): {why}")
            return
        assert checked is not None
        ok, ready = self.pairer.add_joint_state(JOINT_NAMES, checked["effort"], stamp_to_sec(msg.header.stamp))
        if not ok:
            self.counters["skipped_joint_states"] += 1
            self._warn(
                "joints",
                f"joint state skipped ({self.counters['skipped_joint_states']} so far): {self.efforts.last_refusal}",
            )
        for p in ready:
            self._decide(p)

    def on_pzr(self, msg: PzrFrame) -> None:
        """A PzR frame: the pad loads at its stamp (pads in PAD_NAMES order)."""
        t = stamp_to_sec(msg.header.stamp)
        self.diag.health.received("tactile/pzr/frames", t)
        why = self._pzr_stamps.check(msg.header.stamp)
        if why is not None:
            self.counters["skipped_pzr_frames"] += 1
            self._warn(f"invalid_pzr_{why.field}", f"PzR frame skipped ({self.counters['skipped_pzr_frames']} so far): {why}")
            return
        self._pzr_stamps.accept(msg.header.stamp)
        if self._pzr_stamps.restarted is not None:
            self._warn("pzr_stamp_restart", f"PzR {self._pzr_stamps.restarted}; pad loads restart")
            self.pad_loads.reset()
        rejected = self.pad_loads.add(t, msg.pads)
        if rejected:
            name = next(iter(rejected))
            self._warn("pzr_pads", f"{len(rejected)} PzR pad(s) ignored, e.g. {name}: {rejected[name]}")
        self.counters["pzr_frames"] += 1

    def take_joints(self) -> None:
        """Handle the joint states that arrived (polled subscription), deciding the frames they make final."""
        take_pending(self._js_sub)

    def _poll_joints(self) -> None:
        """While frames wait: take the joint states that arrived (deciding the frames they make
        final), then decide those past effort_wait."""
        self.take_joints()
        for p in self.pairer.release():
            self._decide(p)
        self._poll_while_waiting()

    def _poll_while_waiting(self) -> None:
        run_timer_while(self._joint_poll, len(self.pairer) > 0)

    def on_chunk(self, msg: PzeChunk) -> None:
        """A raw PzE chunk (``pze_input: raw``): its frames, made here, decided as pze_stream's
        would be, without the message in between: each frame gets the stamp its message would
        carry (ns), and the checks of a feature message that its construction does not
        already guarantee (stamp order, energy range)."""
        intake = self.intake
        assert intake is not None
        self.diag.health.received("tactile/pze/raw", stamp_to_sec(msg.header.stamp))
        for f in intake.take_frames(msg):
            try:
                stamp = sec_to_stamp(f.stamp)
            except ValueError as exc:  # a stamp past the int32 seconds of a message
                intake.warn("output_stamp", f"feature frame ending at index {f.last_sample_index} not decided: {exc}")
                continue
            t = stamp_to_sec(stamp)
            if self.features_pub is not None:
                self.features_pub.publish(intake.to_msg(f, msg.header.frame_id))
            self.diag.health.received("tactile/pze/features", t)
            why = self._frame_stamps.check(stamp) or check_range(
                f.log_energy, "log_energy", LOG_ENERGY_MIN, LOG_ENERGY_MAX, unit="log10(V^2)")
            if why is not None:
                self._skip_frame(why)
                continue
            self._take_frame(dataclasses.replace(f, stamp=t), self._raw_fields, stamp, msg.header.frame_id,
                             intake.channel_names or [])

    @property
    def pze_counts(self) -> Counter[str]:
        """The PzE stream's warnings by pze_stream's kind (``pze_input: raw``; else empty)."""
        return Counter({k[len(PZE_KIND):]: v for k, v in self.counts.items() if k.startswith(PZE_KIND)})

    def _skip_frame(self, why: Reason) -> None:
        self.counters["skipped_frames"] += 1
        self._warn(f"invalid_{why.field}", f"feature frame skipped ({self.counters['skipped_frames']} so far): {why}")

    def validate_features(self, msg: PzeFeatures) -> Reason | None:
        """Why a frame must be dropped (None: use it). Checks only; the stamp is accepted later."""
        c, b = int(msg.num_channels), int(msg.num_bands)
        why = (
            check_size(msg.log_energy, "log_energy", c * b, f"num_channels x num_bands = {c} x {b}")
            or check_size(msg.channel_valid, "channel_valid", c, "num_channels")
            or check_size(msg.channel_names, "channel_names", c, "num_channels")
            or check_size(msg.band_low_hz, "band_low_hz", b, "num_bands")
            or check_size(msg.band_high_hz, "band_high_hz", b, "num_bands")
            or self._frame_stamps.check(msg.header.stamp)
            or check_choice(msg.continuity, "continuity", CONTINUITY_CODES)
            or check_range(msg.log_energy, "log_energy", LOG_ENERGY_MIN, LOG_ENERGY_MAX, unit="log10(V^2)")
        )
        if why is None and self._channels is None:
            why = check_names(msg.channel_names, "channel_names")
        return why

    def _channel_order(self, channel_names: Any) -> tuple[np.ndarray | None, Reason | None]:
        """Index of the detector's pads in the frame's channels (by name)."""
        assert self.detector is not None
        if self._channels is None or self._channels.configured != tuple(self.detector.channel_names):
            self._channels = NameMap(self.detector.channel_names, "channel_names")
        return self._channels.index(channel_names)

    def on_features(self, msg: PzeFeatures) -> None:
        self.diag.health.received("tactile/pze/features", stamp_to_sec(msg.header.stamp))
        why = self.validate_features(msg)
        if why is not None:
            self._skip_frame(why)
            return
        frame, fields = frame_from_msg(msg)  # lengths checked above: cannot raise
        self._take_frame(frame, fields, msg.header.stamp, msg.header.frame_id, msg.channel_names)

    def _take_frame(self, frame: FeatureFrame, fields: dict[str, Any], stamp: Time, frame_id: str,
                    channel_names: Any) -> None:
        """A checked frame (its ``stamp`` as a message stamp, ``fields`` its layout) into the pairing."""
        if self.detector is None or (
            self.params["detector"] == "baseline" and not layout_matches(self.detector.feature_config, fields)
        ):
            try:
                cfg = FeatureConfig(**fields)
                # The configured pads when the layout has one channel per pad; else the
                # names of the first frame (checked: no duplicates).
                names = list(PAD_NAMES) if cfg.num_channels == len(PAD_NAMES) else list(channel_names)
                self.detector = BaselineSlipDetector(
                    cfg, self.baseline_params, self.baseline_decision, channel_names=names
                )
            except ValueError as exc:
                self.counters["skipped_frames"] += 1
                self._warn("layout", f"feature frame skipped: cannot build the baseline for it ({exc})")
                return
            self.get_logger().info(f"baseline detector on features {cfg.to_dict()}")
        elif not layout_matches(self.detector.feature_config, fields):
            self.counters["skipped_frames"] += 1
            self._warn(
                "layout",
                f"feature frame skipped ({self.counters['skipped_frames']} so far): layout {fields} differs from "
                f"the model's {self.detector.feature_config.to_dict()} (fix pze_stream's parameters or the model)",
            )
            return
        order, why = self._channel_order(channel_names)
        if why is not None:
            self._skip_frame(why)
            return
        assert order is not None
        if not np.array_equal(order, np.arange(order.size)):
            frame = dataclasses.replace(frame, log_energy=frame.log_energy[order], channel_valid=frame.channel_valid[order])
        self._frame_stamps.accept(stamp)
        if self._frame_stamps.restarted is not None and frame.continuity not in (CONTINUITY_GAP, CONTINUITY_RESET):
            # A new stream that pze_stream did not flag (its stamps went back): reset too.
            note = str(self._frame_stamps.restarted)
            self._warn("stamp_restart", f"feature {note}; detector reset")
            frame = dataclasses.replace(frame, continuity=CONTINUITY_RESET,
                                        status_message="; ".join(m for m in (note, frame.status_message) if m))
        # Joint states already delivered first: a lagging node must not make a frame wait
        # for efforts that are queued behind it.
        self.take_joints()
        for p in self.pairer.add_frame((frame, stamp, frame_id), frame.stamp):
            self._decide(p)
        self._poll_while_waiting()

    def _decide(self, paired: Paired) -> None:
        frame, stamp, frame_id = paired.frame
        assert self.detector is not None
        load = self.pad_loads.at(frame.stamp)
        pzr_late = load is not None and not self.pad_loads.covers(frame.stamp)
        try:
            decision = self.detector.step(frame, paired.effort, frame.stamp, load)
            out = decision_to_msg(decision, stamp, frame_id, list(self.detector.channel_names))
        except ValueError as exc:  # validated input never gets here; a callback must not raise
            self.counters["skipped_frames"] += 1
            self._warn("step", f"feature frame at {frame.stamp:.6f} s not decided: {exc}")
            return
        self.counters["frames"] += 1
        if self.level_monitor is not None:
            if decision.status == STATUS_INPUT_RESET:
                self.level_monitor.reset()
            if frame.channel_valid.all():
                self.level_monitor.update(frame.log_energy)
        if paired.late:
            self.counters["late_efforts"] += 1
            note = (
                f"effort late: decided after {paired.waited * 1e3:.1f} ms without a joint state stamped after "
                "the frame (pairing may differ from offline)"
            )
            if decision.status == STATUS_OK:
                decision.status = STATUS_DEGRADED
            decision.status_message = "; ".join(m for m in (decision.status_message, note) if m)
            self._warn("late", f"{self.counters['late_efforts']} frames so far decided without a final effort: {note}")
        if pzr_late:
            # Decided before the PzR frame that would make its pad-load pairing final.
            self.counters["late_pzr"] += 1
        if decision.status == STATUS_INPUT_RESET:
            self.counters["resets"] += 1
            text = f"slip detector state reset ({self.counters['resets']} so far): {decision.status_message}"
            if frame.continuity == CONTINUITY_GAP:
                self._warn("reset", text)
            else:
                self.get_logger().info(text)
        out.status, out.status_message = int(decision.status), decision.status_message
        self.pub.publish(out)


def main(args: list[str] | None = None) -> int:
    return run_node(SlipDetectorNode, args)
