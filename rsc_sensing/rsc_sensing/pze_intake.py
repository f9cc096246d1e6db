"""Raw PzE chunks (``rsc_msgs/PzeChunk``) in, feature frames (``rsc_msgs/PzeFeatures``) out.

The message side of :class:`rsc_sensing.pze_features.PzeFeatureExtractor`, without a node:
input validation, the stream's stamp order and channel names, the continuity warnings and
the feature message. ``pze_stream`` wraps it in a node that publishes the frames; the
``slip_detector`` with ``pze_input: raw`` runs it in its own process and hands each frame
to its decision path by a call (no DDS hop: issue 11, one process and ~1600 messages a
second fewer). Both therefore make the same frames from the same chunks, bit for bit.

Warnings go to ``warn(kind, text)`` (a :class:`rsc_common.warnings.ThrottledWarner`),
one kind per refused field (``invalid_<field>``) or continuity code (``continuity<code>``).
"""

from __future__ import annotations

import array
from collections.abc import Callable
from typing import Any

import numpy as np

from rsc_common.conversions import sec_to_stamp, stamp_to_sec
from rsc_common.params import config_from, specs_of
from rsc_common.validation import Reason, StampOrder, check_int, check_names, check_size, check_stamp
from rsc_msgs.msg import PzeChunk, PzeFeatures
from rsc_sensing.pze_features import (
    CONTINUITY_BRIDGED,
    CONTINUITY_GAP,
    MAX_SAMPLE_INDEX,
    FeatureConfig,
    FeatureFrame,
    PzeFeatureExtractor,
)

#: [s] default longest input gap bridged (parameter ``max_bridge_gap`` of the nodes that
#: run a stream: pze_stream, slip_detector with ``pze_input: raw``), and its description.
MAX_BRIDGE_GAP_S = 0.02
MAX_BRIDGE_GAP_DOC = (
    "Longest input gap bridged with the window and filter state kept [s]; a longer gap restarts the window."
)
#: [s] default reorder horizon (parameter ``restart_after``), and its description.
RESTART_AFTER_S = 1.0
RESTART_AFTER_DOC = (
    "A chunk whose index (or stamp) is more than this behind the expected one restarts the stream; "
    "less behind, it is a duplicate or reordered chunk and dropped [s]."
)

#: Parameters whose change rebuilds the extractor (a new layout: the stream restarts).
FEATURE_PARAMS = ("window_samples", "hop_samples", "band_edges_hz", "filter_low_hz", "filter_high_hz", "mains_notch")


#: The front-end settings a model is trained with that a feature frame does not carry (its
#: layout does: rate, channels, window, hop, bands): the band-pass and the mains notches.
FRONT_END_PARAMS = ("filter_low_hz", "filter_high_hz", "mains_notch")


def front_end_differences(config: FeatureConfig, values: dict[str, Any]) -> list[str]:
    """Which of :data:`FRONT_END_PARAMS` in ``values`` (a feature publisher's parameters)
    differ from ``config``'s (a model's), as ``"name = value (the model's: value)"``.
    Parameters absent from ``values`` are not compared."""
    out = []
    for name in FRONT_END_PARAMS:
        if name not in values:
            continue
        want, got = getattr(config, name), values[name]
        if isinstance(want, bool):
            same = isinstance(got, bool) and got == want
        else:
            same = isinstance(got, (int, float)) and abs(float(got) - want) <= 1e-6 * max(1.0, abs(want))
        if not same:
            out.append(f"{name} = {got!r} (the model's: {want!r})")
    return out


def bridge_samples_from(values: dict[str, Any]) -> int:
    """``max_bridge_gap`` [s] in samples of the configured stream rate (rounded)."""
    return round(float(values["max_bridge_gap"]) * float(values["sample_rate"]))


def reorder_samples_from(values: dict[str, Any]) -> int:
    """``restart_after`` [s] in samples of the configured stream rate (rounded)."""
    return round(float(values["restart_after"]) * float(values["sample_rate"]))


def feature_config_from(values: dict[str, Any]) -> FeatureConfig:
    """FeatureConfig of a parameter set (raises ValueError with the reason)."""
    return config_from(FeatureConfig, values)


def stream_values(config: FeatureConfig, max_bridge_gap: float, restart_after: float) -> dict[str, Any]:
    """The parameter values of a stream of ``config`` (what :class:`PzeChunkIntake` takes)."""
    names = {s.name for s in specs_of(FeatureConfig)}
    values = {k: v for k, v in config.to_dict().items() if k in names}
    return {**values, "max_bridge_gap": float(max_bridge_gap), "restart_after": float(restart_after)}


class PzeChunkIntake:
    """Validate each chunk, feed the extractor, make the feature messages.

    Parameters
    ----------
    values : dict
        The FeatureConfig parameters and ``max_bridge_gap``, ``restart_after``
        (raises ValueError with the reason if they do not make a FeatureConfig).
    warn : callable (kind, text)
        Where refusals and continuity faults go.
    """

    def __init__(self, values: dict[str, Any], warn: Callable[[str, str], None]) -> None:
        self.values = dict(values)
        config = feature_config_from(self.values)
        self.extractor = PzeFeatureExtractor(config, bridge_samples_from(self.values), reorder_samples_from(self.values))
        self.warn = warn  # where refusals and continuity faults go
        self.channel_names: list[str] | None = None
        #: Chunks dropped by input validation or as undecodable bytes.
        self.malformed = 0
        # Stamps must increase while the index goes on; at a (re)start of the stream, sim
        # time may start at 0 (the first chunk holds sample 0 at t = 0).
        self.stamps = StampOrder("header.stamp", self.values["restart_after"])

    @property
    def config(self) -> FeatureConfig:
        return self.extractor.config

    def describe(self) -> str:
        c = self.config
        return (
            f"window {c.window_samples} samples ({c.window_s * 1e3:.1f} ms), hop {c.hop_samples} "
            f"({c.hop_s * 1e3:.1f} ms), bands {list(c.band_edges_hz)} Hz, "
            f"band-pass {c.filter_low_hz}-{c.filter_high_hz} Hz, gaps up to "
            f"{self.extractor.max_bridge_samples} samples ({self.values['max_bridge_gap'] * 1e3:.1f} ms) bridged"
        )

    def reconfigure(self, changes: dict[str, Any]) -> str | None:
        """Apply parameter changes (None), or say why they are refused (nothing changes).

        A layout change rebuilds the extractor (the stream restarts); a bridge or restart
        horizon change takes effect at the next gap, the stream goes on."""
        merged = {**self.values, **changes}
        if not any(k in FEATURE_PARAMS for k in changes):
            self.values = merged
            if "max_bridge_gap" in changes:
                self.extractor.max_bridge_samples = bridge_samples_from(merged)
            if "restart_after" in changes:
                self.extractor.max_reorder_samples = reorder_samples_from(merged)
                self.stamps.restart_after = float(merged["restart_after"])
            return None
        try:
            config = feature_config_from(merged)
        except ValueError as exc:
            return f"feature parameters refused: {exc}"
        self.values = merged
        self.extractor = PzeFeatureExtractor(config, bridge_samples_from(merged), reorder_samples_from(merged))
        return None

    def malformed_bytes(self, exc: Exception) -> None:
        """A chunk whose bytes did not decode (rsc_common.cdr.CdrError naming the field)."""
        self.malformed += 1
        self.warn("malformed_chunk", f"malformed PzE chunk skipped ({self.malformed} so far): {exc}")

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
            self.stamps.restarted = None
            why = check_stamp(msg.header.stamp, allow_zero=True)
        else:
            why = self.stamps.check(msg.header.stamp)
        return why or check_names(msg.channel_names, "channel_names")

    def take(self, msg: PzeChunk) -> list[PzeFeatures]:
        """The feature messages of the frames that end in ``msg`` (none if it is refused)."""
        out = []
        for f in self.take_frames(msg):
            try:
                out.append(self.to_msg(f, msg.header.frame_id))
            except ValueError as exc:  # a stamp past the int32 seconds of the message
                self.warn("output_stamp", f"feature frame ending at index {f.last_sample_index} not published: {exc}")
        return out

    def take_frames(self, msg: PzeChunk) -> list[FeatureFrame]:
        """The frames that end in ``msg`` (none if it is refused), before any message."""
        why = self.validate(msg)
        if why is not None:
            self.malformed += 1
            what = "malformed PzE chunk skipped" if why.field in ("data", "channel_names") else "PzE chunk dropped"
            self.warn(f"invalid_{why.field}", f"{what} ({self.malformed} so far): {why}")
            return []
        n, c = int(msg.num_samples), int(msg.num_channels)
        ex = self.extractor
        if self.stamps.restarted is not None:
            self.warn("stamp_restart", f"PzE {self.stamps.restarted}")
            ex.reset(str(self.stamps.restarted))
        names = list(msg.channel_names)
        if self.channel_names is not None and names != self.channel_names and c == ex.config.num_channels:
            self.warn("layout", f"PzE channel names changed from {self.channel_names} to {names}; stream restarted")
            ex.reset("channel names changed")
        if c == ex.config.num_channels:
            self.channel_names = names
        frames = ex.push_interleaved(msg.first_sample_index, msg.data, c, stamp_to_sec(msg.header.stamp),
                                     float(msg.sample_rate))
        if n and ex.expected_index == int(msg.first_sample_index) + n:
            self.stamps.accept(msg.header.stamp)  # the extractor took the chunk
        counters = ex.counters
        for ev in ex.pop_events():
            text = f"PzE continuity: {ev.message}"
            if ev.code == CONTINUITY_BRIDGED:
                text += f" (bridged gaps so far: {counters.bridged_gaps}, {counters.bridged_samples} samples)"
            elif ev.code == CONTINUITY_GAP:
                text += f" (max_bridge_gap {self.values['max_bridge_gap']} s; restarts so far: {counters.gaps})"
            self.warn(f"continuity{ev.code}", text)
        return frames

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
