"""Per-pad normal load and contact state from PzR frames, causally (ROS-free).

The slip detector fuses this with the PzE vibration features (issue 12, "hybrid fusion"):

- **Contact.** A pad touches when one of its taxels reads at or above ``on_kpa``; it stops
  touching when none reads at or above ``off_kpa`` (hysteresis, the thresholds of
  :class:`rsc_sensing.contact_config.ContactEstimatorConfig`). A pad that touches
  nothing cannot slip: the detector's probability on it is gated to 0. ``recent`` keeps a
  pad counted as touching for ``hold`` after it lets go, so a pad that slides off its
  object (losing contact while it slips) is still watched for that long.
- **Load.** The normal force of a pad is the pressure integral over the taxels at or above
  ``off_kpa`` (below that a taxel reads offset and noise, 0.3 kPa rms each on the RSC
  pads): ``sum(p) * pitch^2`` [N]. The PzE slip signature scales with it.
- **Rate.** [N/s] the force change since the previous frame over the stamp difference;
  0 for the first frame and after a gap longer than ``max_gap``.
- **Taxel offsets** are learned and taken off first (:mod:`rsc_sensing.pzr_tare`, the
  contact estimator's tare settings), so a drifted taxel is neither a contact nor load.

One :class:`PadLoadTracker` per PzR stream; :func:`track` runs one over a whole recording
(training and offline replay use it, the node feeds frames one at a time: the same values).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from rsc_sensing.contact_config import ContactEstimatorConfig
from rsc_sensing.pzr_tare import TareConfig, TaxelTare

#: The per-pad features the detector model reads, in this order (see :meth:`PadLoad.features`).
LOAD_FEATURES = ("log_force", "rate", "recent_contact")
#: The contact estimator's default taxel tare (one definition for the graph).
_TARE = ContactEstimatorConfig().tare()


@dataclass(frozen=True)
class PadLoadConfig:
    """Thresholds of :mod:`rsc_sensing.pad_load` (units in brackets)."""

    # The contact estimator's thresholds: one definition of "touching" for the whole graph.
    on_kpa: float = ContactEstimatorConfig.on_threshold_kpa  # [kPa] a taxel at or above this makes a contact
    off_kpa: float = ContactEstimatorConfig.off_threshold_kpa  # [kPa] below: no load; none at or above: no contact
    hold: float = 0.03  # [s] a pad stays "recent" this long after its contact ends
    max_gap: float = 0.05  # [s] frames further apart than this give rate 0
    rate_scale: float = 10.0  # [N/s] the model reads asinh(rate / rate_scale)
    # The contact estimator's tare too (rsc_sensing.pzr_tare).
    tare: TareConfig = _TARE

    def __post_init__(self) -> None:
        if not (0.0 < self.off_kpa <= self.on_kpa):
            raise ValueError(f"need 0 < off_kpa <= on_kpa, got off={self.off_kpa!r} on={self.on_kpa!r} kPa")
        for name in ("hold", "max_gap", "rate_scale"):
            v = getattr(self, name)
            if not (np.isfinite(v) and v >= 0.0):
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")


@dataclass(frozen=True)
class PadLoad:
    """The load state of every pad at one PzR frame.

    Attributes
    ----------
    stamp : float
        [s] the PzR frame's sensor time.
    force : ndarray (C,) float32
        [N] normal force.
    rate : ndarray (C,) float32
        [N/s] its change since the previous frame.
    contact : ndarray (C,) bool
        touching now (hysteresis).
    recent : ndarray (C,) bool
        touching now or within ``hold`` before (what the detector gates on).
    """

    stamp: float
    force: np.ndarray
    rate: np.ndarray
    contact: np.ndarray
    recent: np.ndarray

    def features(self, rate_scale: float = PadLoadConfig.rate_scale) -> np.ndarray:
        """(C, 3) float32: log(1 + force / 1 N), asinh(rate / rate_scale), recent contact."""
        return np.stack(
            [np.log1p(np.maximum(self.force, 0.0)), np.arcsinh(self.rate / rate_scale), self.recent.astype(np.float32)],
            axis=1,
        ).astype(np.float32)


def pad_force(pressures: np.ndarray, pitch: float | np.ndarray, off_kpa: float = PadLoadConfig.off_kpa) -> np.ndarray:
    """[N] normal force of each pad: pressures (C, N) [kPa] at or above ``off_kpa``, times pitch^2.

    ``pitch`` [m]: one value or one per pad.
    """
    p = np.asarray(pressures, dtype=np.float64)
    loaded = np.where(p >= off_kpa, p, 0.0).sum(axis=1)
    return (loaded * 1e3 * np.asarray(pitch, dtype=np.float64) ** 2).astype(np.float32)


class PadLoadTracker:
    """Streaming :class:`PadLoad` from PzR frames (pressures per pad), in stamp order."""

    def __init__(self, num_pads: int, config: PadLoadConfig | None = None) -> None:
        self.config = config or PadLoadConfig()
        self.num_pads = int(num_pads)
        self.reset()

    def reset(self) -> None:
        """Forget the previous frame and the contact states (a restarted PzR stream)."""
        self._t: float | None = None
        self._force = np.zeros(self.num_pads, np.float32)
        self._contact = np.zeros(self.num_pads, bool)
        self._released = np.full(self.num_pads, -np.inf)
        self._tare: TaxelTare | None = None  # made at the first frame (its taxel count)

    def update(
        self, stamp: float, pressures: np.ndarray, pitch: float | Sequence[float], known: np.ndarray | None = None
    ) -> PadLoad:
        """One frame: ``pressures`` (C, N) [kPa]; ``pitch`` [m]. Returns its PadLoad.

        ``known`` (C,) bool: the pads the frame carries valid readings of (default: all). A
        pad not known keeps its last force and contact state with rate 0, and counts as
        ``recent`` (it is not gated out: a bad reading must not blind the detector).
        Raises ValueError on a wrong shape or a non-finite pressure on a known pad (the
        state is unchanged).
        """
        stamp = float(stamp)  # a NumPy scalar would change the precision of the rate (NEP 50)
        p = np.asarray(pressures, dtype=np.float64)
        if p.ndim != 2 or p.shape[0] != self.num_pads:
            raise ValueError(f"pressures must have shape ({self.num_pads}, taxels), got {p.shape}")
        ok = np.ones(self.num_pads, bool) if known is None else np.asarray(known, dtype=bool)
        if ok.shape != (self.num_pads,):
            raise ValueError(f"known must have shape ({self.num_pads},), got {ok.shape}")
        p = np.where(ok[:, None], p, 0.0)
        if not np.isfinite(p).all():
            raise ValueError("pressures are not finite")
        cfg = self.config
        if cfg.tare.enabled:
            if self._tare is None or self._tare.shape != p.shape:
                self._tare = TaxelTare(p.shape[0], p.shape[1], cfg.tare)
            p = self._tare.update(stamp, p, ok)
        force = np.where(ok, pad_force(p, pitch, cfg.off_kpa), self._force).astype(np.float32)
        peak = p.max(axis=1) if p.shape[1] else np.zeros(self.num_pads)
        contact = np.where(ok, np.where(self._contact, peak >= cfg.off_kpa, peak >= cfg.on_kpa), self._contact)
        self._released = np.where(self._contact & ~contact, stamp, self._released)
        if self._t is not None and 0.0 < stamp - self._t <= cfg.max_gap:
            rate = np.where(ok, (force - self._force) / (stamp - self._t), 0.0).astype(np.float32)
        else:
            rate = np.zeros(self.num_pads, np.float32)
        recent = contact | (stamp - self._released <= cfg.hold) | ~ok
        self._t, self._force, self._contact = float(stamp), force, contact
        return PadLoad(float(stamp), force, rate, contact.copy(), recent)


def read_pads(pads: Sequence[Any], pad_names: Sequence[str], rows: int, cols: int, pitch: float,
              ) -> tuple[dict[str, np.ndarray], dict[str, str]]:
    """Check the pads of a PzR frame (``rsc_msgs/TaxelPad``-like objects: ``pad_name``,
    ``rows``, ``cols``, ``pitch``, ``pressures``) against the hand's pad geometry.

    Returns the accepted pressures by pad name and, for every refused pad, the reason: a
    duplicate, an unknown name, the wrong size or pitch, a non-finite pressure.
    """
    accepted: dict[str, np.ndarray] = {}
    rejected: dict[str, str] = {}
    known = set(pad_names)
    for tp in pads:
        name = tp.pad_name
        if name in accepted or name in rejected:
            rejected.setdefault(name, "duplicate pad in the frame")
            accepted.pop(name, None)
            continue
        if name not in known:
            rejected[name] = f"unknown pad name {name!r}"
        elif tp.rows != rows or tp.cols != cols or len(tp.pressures) != tp.rows * tp.cols:
            rejected[name] = (
                f"wrong size: {tp.rows}x{tp.cols} with {len(tp.pressures)} values, expected {rows}x{cols}={rows * cols}"
            )
        elif not math.isclose(tp.pitch, pitch, rel_tol=1e-3):
            rejected[name] = f"pitch {tp.pitch:.6g} m differs from the pad geometry's {pitch:.6g} m"
        else:
            values = np.asarray(tp.pressures, dtype=float)
            if not np.isfinite(values).all():
                rejected[name] = "non-finite pressure"
            else:
                accepted[name] = values
    return accepted, rejected


def track(stamps: np.ndarray, pressures: np.ndarray, pitch: float, config: PadLoadConfig | None = None) -> list[PadLoad]:
    """:class:`PadLoadTracker` over a whole recording: stamps (M,), pressures (M, C, N) [kPa]."""
    p = np.asarray(pressures)
    tracker = PadLoadTracker(p.shape[1] if p.ndim == 3 else 0, config)
    return [tracker.update(float(t), p[k], pitch) for k, t in enumerate(np.asarray(stamps, dtype=float))]
