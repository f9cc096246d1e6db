"""Decision logic shared by every slip detector: hysteresis, confidence, status, resets.

A detector turns, one feature frame at a time, the PzE band energies of C channels, the
joint efforts and the pad loads of the PzR frames (:mod:`rsc_sensing.pad_load`) into
per-channel slip probabilities (:meth:`StreamingDetector._probabilities`, implemented by
the GRU and the baseline), and this module turns those into the grasp-level decision of
``rsc_msgs/SlipState``. A pad that touches nothing cannot slip: with pad loads, its
probability is gated to 0 (contact gating, for every detector). ROS-free.
"""

from __future__ import annotations

import time
from abc import ABC, abstractmethod
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from rsc_common.config import setting, validate
from rsc_description.hand import JOINT_NAMES, PAD_NAMES
from rsc_sensing.pad_load import PadLoad
from rsc_sensing.pze_features import (
    CONTINUITY_BRIDGED,
    CONTINUITY_GAP,
    CONTINUITY_INVALID,
    CONTINUITY_REORDERED,
    CONTINUITY_RESET,
    FeatureConfig,
    FeatureFrame,
)

# Status codes, equal to the SlipState.STATUS_* constants of rsc_msgs.
STATUS_OK = 0
STATUS_WARMING_UP = 1
STATUS_INPUT_RESET = 2
STATUS_DEGRADED = 3


@dataclass(frozen=True)
class DecisionConfig:
    """Hysteresis of the grasp-level flag.

    Parameters
    ----------
    on_threshold : float
        [1] grasp probability (max over valid channels) that raises the flag.
    off_threshold : float
        [1] probability below which the flag falls; <= on_threshold.
    min_on_frames : int
        Consecutive frames at or above ``on_threshold`` needed to raise the flag.
    min_off_frames : int
        Consecutive frames below ``off_threshold`` needed to lower it.
    warmup_frames : int
        Frames after a (re)start during which the flag is held false.
    """

    on_threshold: float = setting(0.6, "Slip probability that raises the flag", unit="1", low=0.0, high=1.0)
    off_threshold: float = setting(0.4, "Slip probability below which the flag falls", unit="1", low=0.0, high=1.0)
    min_on_frames: int = setting(1, "Consecutive frames above on_threshold to raise the flag", unit="frames",
                                 low=1, high=1000)
    min_off_frames: int = setting(2, "Consecutive frames below off_threshold to lower the flag", unit="frames",
                                  low=1, high=1000)
    warmup_frames: int = setting(3, "Frames after a (re)start with the flag held false", unit="frames",
                                 low=0, high=1000)

    def __post_init__(self) -> None:
        validate(self)
        if not 0.0 <= self.off_threshold <= self.on_threshold <= 1.0:
            raise ValueError(
                f"need 0 <= off_threshold <= on_threshold <= 1, got off={self.off_threshold!r}, on={self.on_threshold!r}"
            )


@dataclass
class SlipDecision:
    """One decision (the content of a ``rsc_msgs/SlipState``).

    Attributes
    ----------
    stamp : float
        [s] sensor time of the newest PzE sample of the frame.
    last_sample_index : int
        Acquisition index of that sample.
    probability : ndarray, shape (C,), float32
        [0..1] per-channel slip probability (0 on invalid channels).
    slip : bool
        Grasp-level flag after hysteresis.
    confidence : float
        [0..1] grasp probability if ``slip`` else 1 - grasp probability.
    slip_duration : float
        [s] time since the flag rose, 0 when false.
    onset_stamp : float or None
        [s] sensor time the current flag rose (None when false).
    status : int
        One of the ``STATUS_*`` codes.
    status_message : str
    compute_time_ms : float
        [ms] wall time of this step.
    detector : str
        "gru" or "baseline".
    """

    stamp: float
    last_sample_index: int
    probability: np.ndarray
    slip: bool
    confidence: float
    slip_duration: float
    onset_stamp: float | None
    status: int
    status_message: str
    compute_time_ms: float
    detector: str


@dataclass
class Hysteresis:
    """Grasp-level flag from a probability stream (see :class:`DecisionConfig`)."""

    config: DecisionConfig = field(default_factory=DecisionConfig)
    slip: bool = False
    onset: float | None = None
    _on: int = 0
    _off: int = 0

    def reset(self) -> None:
        self.slip, self.onset, self._on, self._off = False, None, 0, 0

    def update(self, p: float, t: float) -> bool:
        c = self.config
        if not self.slip:
            self._on = self._on + 1 if p >= c.on_threshold else 0
            if self._on >= c.min_on_frames:
                self.slip, self.onset, self._off = True, t, 0
        else:
            self._off = self._off + 1 if p < c.off_threshold else 0
            if self._off >= c.min_off_frames:
                self.slip, self.onset, self._on = False, None, 0
        return self.slip


class StreamingDetector(ABC):
    """Base of the GRU and baseline detectors: one frame in, one :class:`SlipDecision` out.

    Subclasses implement :meth:`_probabilities` and :meth:`_reset_model`.

    Parameters
    ----------
    feature_config : FeatureConfig
        The feature layout the detector expects (checked on every frame).
    decision : DecisionConfig, optional
    channel_names : sequence of str, shape (C,)
        Pad of each channel (default: rsc_description PAD_NAMES).
    joint_names : sequence of str, shape (J,)
        Joint order of the effort vectors (default: rsc_description JOINT_NAMES).
    """

    name = "detector"
    #: True if the model reads the pad loads (a missing PzR frame then degrades the decision).
    uses_load = False

    def __init__(
        self,
        feature_config: FeatureConfig,
        decision: DecisionConfig | None = None,
        channel_names: Sequence[str] = PAD_NAMES,
        joint_names: Sequence[str] = JOINT_NAMES,
    ) -> None:
        self.feature_config = feature_config
        self.channel_names = tuple(channel_names)
        self.joint_names = tuple(joint_names)
        if len(self.channel_names) != feature_config.num_channels:
            raise ValueError(
                f"{len(self.channel_names)} channel names for {feature_config.num_channels} feature channels"
            )
        self.hysteresis = Hysteresis(decision or DecisionConfig())
        self._prev_effort: np.ndarray | None = None
        self._warmup_left = self.hysteresis.config.warmup_frames

    @property
    def decision_config(self) -> DecisionConfig:
        return self.hysteresis.config

    @decision_config.setter
    def decision_config(self, cfg: DecisionConfig) -> None:
        self.hysteresis.config = cfg

    def reset(self) -> None:
        """Forget everything (hidden state, adaptive floors, hysteresis, effort history)."""
        self._reset_model()
        self.hysteresis.reset()
        self._prev_effort = None
        self._warmup_left = self.hysteresis.config.warmup_frames

    # -- what a concrete detector provides ---------------------------------------------
    @abstractmethod
    def _reset_model(self) -> None:
        """Forget the model's own state (hidden state, adaptive floors)."""

    @abstractmethod
    def _probabilities(
        self,
        log_energy: np.ndarray,
        valid: np.ndarray,
        effort: np.ndarray | None,
        d_effort: np.ndarray,
        load: PadLoad | None,
    ) -> np.ndarray:
        """Per-channel slip probability, shape (C,), from float32 features (C, B) (before gating)."""

    # -- one step ------------------------------------------------------------------------
    def step(
        self, frame: FeatureFrame, effort: np.ndarray | None = None, t: float | None = None, load: PadLoad | None = None
    ) -> SlipDecision:
        """Consume one feature frame (causally) and decide.

        Parameters
        ----------
        frame : FeatureFrame
            log_energy shape (C, B) matching ``feature_config``.
        effort : array-like, shape (J,), optional
            [N m] measured joint torques at the frame time, in ``joint_names`` order;
            None if no joint state has been received (decision marked degraded).
        t : float, optional
            [s] sensor time of the frame (default ``frame.stamp``).
        load : PadLoad, optional
            The pad loads of the PzR frame paired with this frame
            (:mod:`rsc_slip_detector.pairing`); its ``recent`` contacts gate the
            probabilities. None: no gating (marked degraded if the model reads loads).

        Raises
        ------
        ValueError
            On a frame, effort or load of the wrong shape, or non-finite log energies or
            loads (the model state is never fed a non-finite value; nothing changes then).
        """
        t0 = time.perf_counter()
        cfg = self.feature_config
        le = np.asarray(frame.log_energy, dtype=np.float32)
        if le.shape != (cfg.num_channels, cfg.num_bands):
            raise ValueError(
                f"frame log_energy has shape {le.shape}, expected ({cfg.num_channels}, {cfg.num_bands})"
            )
        if not np.isfinite(le).all():
            bad = sorted({self.channel_names[i] for i in np.nonzero(~np.isfinite(le))[0]})
            raise ValueError(f"frame log_energy is not finite on channels {bad}")
        valid = np.asarray(frame.channel_valid, dtype=bool)
        if valid.shape != (cfg.num_channels,):
            raise ValueError(f"frame channel_valid has shape {valid.shape}, expected ({cfg.num_channels},)")
        eff: np.ndarray | None = None
        if effort is not None:
            eff = np.asarray(effort, dtype=np.float32)
            if eff.shape != (len(self.joint_names),):
                raise ValueError(f"effort has shape {eff.shape}, expected ({len(self.joint_names)},)")
            if not np.all(np.isfinite(eff)):
                eff = None
        if load is not None:
            shapes = {load.force.shape, load.rate.shape, load.recent.shape}
            if shapes != {(cfg.num_channels,)}:
                raise ValueError(f"pad load arrays have shapes {sorted(shapes)}, expected ({cfg.num_channels},)")
            if not (np.isfinite(load.force).all() and np.isfinite(load.rate).all()):
                raise ValueError("pad load is not finite")
        stamp = frame.stamp if t is None else float(t)

        status, msgs = STATUS_OK, []
        if frame.continuity in (CONTINUITY_GAP, CONTINUITY_RESET):
            self.reset()
            status = STATUS_INPUT_RESET
            msgs.append(f"state reset: {frame.status_message or 'input restart'}")
        elif frame.continuity == CONTINUITY_BRIDGED:
            # A short gap: the model keeps its state, the frame says what was missing.
            status = STATUS_DEGRADED
            msgs.append(frame.status_message or "bridged input gap")
        elif frame.continuity == CONTINUITY_REORDERED:
            msgs.append(frame.status_message)

        d_eff = np.zeros(len(self.joint_names), np.float32)
        if eff is not None and self._prev_effort is not None:
            with np.errstate(over="ignore"):
                d_eff = eff - self._prev_effort
            if not np.isfinite(d_eff).all():  # float32 overflow of two huge efforts
                eff, d_eff = None, np.zeros(len(self.joint_names), np.float32)

        p = np.asarray(self._probabilities(le, valid, eff, d_eff, load), dtype=np.float32)
        self._prev_effort = eff
        p = np.where(valid, p, np.float32(0.0))
        if load is not None:
            p = np.where(load.recent, p, np.float32(0.0))  # contact gating
        p_grasp = float(p[valid].max()) if valid.any() else 0.0

        if self._warmup_left > 0:
            self._warmup_left -= 1
            self.hysteresis.reset()
            if status == STATUS_OK:
                status = STATUS_WARMING_UP
            msgs.append("warming up")
            slip = False
        else:
            slip = self.hysteresis.update(p_grasp, stamp)
        no_load = load is None and self.uses_load
        if not valid.all() or eff is None or no_load or frame.continuity == CONTINUITY_INVALID:
            if status == STATUS_OK:
                status = STATUS_DEGRADED
            if not valid.all():
                bad = [self.channel_names[i] for i in np.nonzero(~valid)[0]]
                msgs.append(f"invalid channels ignored: {', '.join(bad)}")
            if eff is None:
                msgs.append("no valid joint effort")
            if no_load:
                msgs.append("no PzR pad loads (contact gating off)")
        onset = self.hysteresis.onset if slip else None
        return SlipDecision(
            stamp=stamp,
            last_sample_index=int(frame.last_sample_index),
            probability=p,
            slip=slip,
            confidence=p_grasp if slip else 1.0 - p_grasp,
            slip_duration=(stamp - onset) if onset is not None else 0.0,
            onset_stamp=onset,
            status=status,
            status_message="; ".join(m for m in msgs if m),
            compute_time_ms=(time.perf_counter() - t0) * 1e3,
            detector=self.name,
        )

    def run(
        self,
        frames: Sequence[FeatureFrame],
        efforts: np.ndarray | None = None,
        loads: Sequence[PadLoad | None] | None = None,
    ) -> list[SlipDecision]:
        """Step through ``frames`` in order; ``efforts`` shape (F, J) or None; ``loads`` one per frame or None."""
        out = []
        for k, f in enumerate(frames):
            out.append(self.step(f, None if efforts is None else efforts[k], None, None if loads is None else loads[k]))
        return out


# The effort side of the frame/effort pairing policy lives in rsc_slip_detector.pairing.
from rsc_slip_detector.pairing import EffortBuffer  # noqa: E402,F401  (re-export)
