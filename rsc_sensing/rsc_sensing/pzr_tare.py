"""Per-taxel zero offsets of the PzR pads, learned causally and taken off every frame (ROS-free).

A piezoresistive taxel reads its pressure plus an offset of its own: calibration residue,
temperature, the elastomer's creep. The RSC pads are calibrated to ~0.3 kPa rms, but a lab's
pads drift further. Untared, an offset above the contact threshold (6 kPa) is a contact on
a pad that touches nothing. It opens the slip detector's contact gate on a pad whose PzE
carries only noise. It also adds a phantom force to every loaded taxel of the load
normalisation. Measured before this module (issue 12): the shipped detector on 16 held-out
draws with offsets of 3 kPa rms gave 235 false alarms a minute of no-slip time and missed 3
of 7 slips (`rsc_slip_detector/README.md`, "Sensor conditions beyond the training").

**The estimate: a floor follower.** Per taxel, the baseline ``b`` follows the *smoothed*
reading ``s`` (first-order, ``smoothing`` time constant) down at once and up at no more than
``rise_rate``: ``b <- min(b + rise_rate * dt, s)``, clipped to ``[-max_offset_kpa,
max_offset_kpa]``, and does not rise while the taxel is loaded. The frame out is ``p`` less
the part of ``b`` beyond ``deadband_kpa`` (1 kPa, about three times the RSC pads' calibration
residue): a calibrated pad passes unchanged, as the detector was trained on it, and a drifted
one keeps at most 1 kPa of its offset (of offsets up to ``max_offset_kpa``, 7 kPa), far
below the contact thresholds.

- An unloaded taxel reads ``offset + noise``. ``b`` sits at the low edge of its smoothed
  noise, so the tared reading is within ``deadband_kpa`` of 0, a small fraction of the
  contact thresholds.
- A loaded taxel, whose smoothed reading is ``loaded_kpa`` (the contact estimator's off
  threshold, 3 kPa) or more above ``b``, keeps its baseline: a held contact is never learned
  as offset, however long it is held. Below that, ``b`` rises at ``rise_rate`` and never past
  ``max_offset_kpa``: nothing loses more than ``max_offset_kpa - deadband_kpa`` (6 kPa).
- An offset that drifts down is followed at once. One that drifts up is followed at
  ``rise_rate``.
- Start: ``b`` is the first frame, clipped, and for the first ``settle`` seconds it may rise
  at ``settle_rise_rate``, so a first frame read in a dip of the noise does not leave the
  baseline low for seconds. A pad untouched at start (the fingers open) is tared within
  ``settle``. A contact made during ``settle`` is loaded as soon as it exceeds
  ``loaded_kpa``, so it loses at most that much.
- A pad starts only at a frame with no taxel above ``max_offset_kpa + loaded_kpa`` (10 kPa,
  more than any offset it learns). A pad loaded from its first frames (a node started
  mid-grasp, a simulation that starts in contact) therefore passes untared until it lets go;
  it starts then.

A pad a frame does not carry (``known`` False) keeps its baseline. :meth:`TaxelTare.reset`
forgets everything; the next frame starts again. ``max_offset_kpa = 0`` turns the tare off
(frames pass unchanged).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["TareConfig", "TaxelTare"]


@dataclass(frozen=True)
class TareConfig:
    """Settings of :class:`TaxelTare` (units in brackets)."""

    max_offset_kpa: float = 7.0  # [kPa] the largest offset learned for a taxel (0: no tare)
    rise_rate: float = 0.5  # [kPa/s] how fast the baseline may rise
    smoothing: float = 0.05  # [s] time constant of the reading the baseline follows
    max_gap: float = 0.5  # [s] frames further apart restart the smoothing (the baseline is kept)
    settle: float = 0.2  # [s] after a pad's first frame, the baseline may rise at settle_rise_rate
    settle_rise_rate: float = 10.0  # [kPa/s]
    loaded_kpa: float = 3.0  # [kPa] a taxel this far above its baseline is loaded: its baseline does not rise
    deadband_kpa: float = 1.0  # [kPa] the part of a baseline taken off is what exceeds this (calibration tolerance)

    def __post_init__(self) -> None:
        for name in ("max_offset_kpa", "rise_rate", "smoothing", "max_gap", "settle", "settle_rise_rate", "loaded_kpa",
                     "deadband_kpa"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and v >= 0.0):
                raise ValueError(f"tare {name} must be finite and >= 0, got {v!r}")

    @property
    def enabled(self) -> bool:
        return self.max_offset_kpa > 0.0


class TaxelTare:
    """Streaming offsets of ``num_pads`` pads of ``taxels`` taxels; see the module docstring.

    Frames must come in stamp order; a stamp at or before the last one restarts the
    smoothing (the baseline is kept).
    """

    def __init__(self, num_pads: int, taxels: int, config: TareConfig | None = None) -> None:
        self.config = config or TareConfig()
        self.shape = (int(num_pads), int(taxels))
        self.reset()

    def reset(self) -> None:
        """Forget every baseline: the next frame of each pad starts it again."""
        self._t: float | None = None
        self._smooth = np.zeros(self.shape)
        self._base = np.zeros(self.shape)
        self._started = np.zeros(self.shape[0], bool)
        self._since = np.zeros(self.shape[0])  # [s] of frames since each pad's first one

    @property
    def baseline(self) -> np.ndarray:
        """(C, N) [kPa] the learned offsets (0 for a pad not yet seen)."""
        return np.where(self._started[:, None], self._base, 0.0)

    @property
    def taken_off(self) -> np.ndarray:
        """(C, N) [kPa] what is taken off each taxel now: its baseline beyond the deadband."""
        return self._beyond_deadband(self.baseline)

    def _beyond_deadband(self, base: np.ndarray) -> np.ndarray:
        d = self.config.deadband_kpa
        return np.sign(base) * np.maximum(np.abs(base) - d, 0.0)

    def update(self, stamp: float, pressures: np.ndarray, known: np.ndarray | None = None) -> np.ndarray:
        """One frame (C, N) [kPa], finite on the ``known`` pads; returns it tared (a new array).

        Rows of pads not ``known`` are returned unchanged and leave their state alone.
        """
        p = np.asarray(pressures, dtype=np.float64)
        if p.shape != self.shape:
            raise ValueError(f"pressures must have shape {self.shape}, got {p.shape}")
        cfg = self.config
        if not cfg.enabled:
            return p.copy()
        ok = np.ones(self.shape[0], bool) if known is None else np.asarray(known, dtype=bool)
        stamp = float(stamp)
        dt = None if self._t is None else stamp - self._t
        # A pad starts at its first frame with no taxel above any offset the tare learns: a pad
        # loaded from its first frames passes untared until it lets go.
        m = cfg.max_offset_kpa
        fresh = ok & ~self._started & (p.max(axis=1, initial=-np.inf) <= m + cfg.loaded_kpa)
        step = 0.0 if dt is None or dt <= 0.0 else dt
        if dt is None or not (0.0 < dt <= cfg.max_gap):
            smooth = np.where(ok[:, None], p, self._smooth)
        else:
            a = 1.0 - math.exp(-dt / cfg.smoothing) if cfg.smoothing > 0.0 else 1.0
            smooth = np.where(ok[:, None], self._smooth + a * (p - self._smooth), self._smooth)
        smooth = np.where(fresh[:, None], p, smooth)  # a pad that starts, starts its smoothing too
        running = ok & self._started
        self._since = np.where(running, self._since + step, self._since)
        rise = np.where(self._since <= cfg.settle, cfg.settle_rise_rate, cfg.rise_rate) * step
        # A loaded taxel (its smoothed reading well above the baseline) keeps its baseline: a
        # held contact is not learned as offset. It may still fall.
        rise = np.where(smooth - self._base >= cfg.loaded_kpa, 0.0, rise[:, None])
        follow = np.clip(np.minimum(self._base + rise, smooth), -m, m)
        base = np.where(fresh[:, None], np.clip(p, -m, m), follow)
        self._base = np.where((running | fresh)[:, None], base, self._base)
        self._smooth = smooth
        self._started |= fresh
        if dt is None or dt > 0.0:
            self._t = stamp
        return np.where((ok & self._started)[:, None], p - self._beyond_deadband(self._base), p)
