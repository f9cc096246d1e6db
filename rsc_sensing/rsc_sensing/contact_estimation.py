"""Contact estimation from 8 x 8 piezoresistive (PzR) pads and forward kinematics (ROS-free).

Per pad and per frame:

00. **Taxel offsets.** Each taxel's zero offset, learned from the frames so far, is taken
   off (:mod:`rsc_sensing.pzr_tare`, ``tare_max_kpa``; 0 turns it off): an offset above
   the contact threshold would otherwise be a contact on a pad that touches nothing.
0. **Taxel response (optional).** With ``response_time`` > 0 the frame is deconvolved
   with the pad's previous frame (exact inverse of a first-order sensor), so breaking
   contacts are not held by the decaying reading.
1. **Blobs.** Taxels at or above ``off_threshold_kpa`` form candidate blobs
   (8-connected components, so two separated footprints are two contacts).
2. **Hysteresis, per blob.** A candidate blob is a contact if its peak reaches
   ``on_threshold_kpa`` (making), or if it overlaps a blob that was a contact on the same
   pad in the previous frame (held: a contact breaks only when all its taxels fall below
   ``off_threshold_kpa``).
3. **Sub-taxel location on the curved surface.** The pressure-weighted centroid is taken
   in *surface coordinates* (u along the phalanx, s arc length across it) over the blob
   and a one-taxel ring around it (the footprint's tails, below the off threshold,
   carry location information too; taxels of other blobs are excluded). Then (u, s) is
   mapped onto the cylinder with :meth:`PadGeometry.surface_point`: a Cartesian average
   of taxel centres would fall inside the pad, the chord being shorter than the arc.
4. **Edge blobs.** A footprint cut by the pad border biases the centroid inward. Along
   each axis where the border cuts the blob (it reaches the border row / column and the
   border sample of its marginal profile is at least ``edge_ratio`` of the profile's
   maximum), the location is taken instead from the vertex of a parabola fitted to the
   log of the blob's marginal pressure profile at three consecutive taxels around its
   peak (exact for a Gaussian footprint, and it extrapolates a peak that lies on the
   border taxel), clamped to the pad's physical extent. If that fit is impossible (fewer than three taxels with
   pressure along the axis, or a profile that is not log-concave) the plain centroid is
   kept and the contact is flagged ``edge="uncorrected"`` with a lower confidence.
5. **Normal, area, force.** The outward pad normal at (u, s) is the contact normal into
   the object. Area = active taxels x pitch^2; pressure sum over active taxels [kPa];
   force estimate [N] = pressure sum x pitch^2 x 1e3.
6. **Kinematics.** One const Pinocchio model of the gripper URDF and one preallocated
   data (:class:`rsc_description.kinematics.HandKinematics`, shared with the grasp
   model): the pad frame ``<pad>_pad`` placement in the palm frame (URDF root) maps the
   point and the normal to the palm frame.

Where each step lives: this module is the orchestration (:class:`ContactEstimator`:
validation, response compensation, hysteresis state, kinematics); the thresholds are
:mod:`rsc_sensing.contact_config`; steps 1-2 and 5 are :mod:`rsc_sensing.pad_blobs`
(on the bit sets of :mod:`rsc_sensing.taxel_sets`); steps 3-4 and the confidence are
:mod:`rsc_sensing.blob_fit`; step 6 is :class:`rsc_description.kinematics.HandKinematics`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rsc_description.hand import PAD_NAMES, HandSpec, default_hand
from rsc_sensing.contact_config import ContactEstimatorConfig
from rsc_sensing.pad_blobs import NO_GEOMETRY, PadBlobFinder, PadContact
from rsc_sensing.pzr_tare import TaxelTare

#: Frame of every position and normal the estimator returns (the URDF root).
PALM_FRAME = "palm"


@dataclass(slots=True)
class ContactEstimate:
    """One contact in the palm frame (what ``rsc_msgs/Contact`` carries).

    Attributes
    ----------
    pad_name, link : str
        Pad and the URDF link carrying it (the same name on this gripper).
    position : ndarray, shape (3,)
        [m] Contact point, palm frame.
    normal : ndarray, shape (3,)
        Unit contact normal into the object, palm frame.
    pad_position : ndarray, shape (3,)
        [m] The same point in the frame of ``link`` (the phalanx link).
    pad : PadContact
        The pad-frame estimate it comes from (u, s, area, pressure, confidence, ...).
    """

    pad_name: str
    link: str
    position: np.ndarray
    normal: np.ndarray
    pad_position: np.ndarray
    pad: PadContact

    @property
    def area(self) -> float:
        return self.pad.area

    @property
    def pressure_sum(self) -> float:
        return self.pad.pressure_sum

    @property
    def force_estimate(self) -> float:
        return self.pad.force_estimate

    @property
    def confidence(self) -> float:
        return self.pad.confidence


@dataclass
class _PadState:
    held: int = 0
    prev: np.ndarray | None = None  # last raw frame (rows * cols,), for response_time


class ContactEstimator:
    """Contact set of the whole hand from one PzR frame and the joint positions.

    Parameters
    ----------
    hand : HandSpec, optional
        Gripper geometry (pad taxel layout); :func:`rsc_description.default_hand`.
    config : ContactEstimatorConfig, optional
    urdf : str or Path, optional
        URDF for the kinematics; :func:`rsc_description.urdf_path` by default.

    Notes
    -----
    Keeps the hysteresis state of each pad between calls of :meth:`update`. A pad that is
    dropped (bad data) forgets its state; stale or missing joint positions drop every pad
    from the result but the detection state still advances (it needs no kinematics).
    """

    def __init__(
        self,
        hand: HandSpec | None = None,
        config: ContactEstimatorConfig | None = None,
        urdf: str | Path | None = None,
    ) -> None:
        self.hand = hand or default_hand()
        self.config = config or ContactEstimatorConfig()
        self.finder = PadBlobFinder(self.hand.pad, self.config)
        # Imported here: the blob finder and the config do not need Pinocchio.
        from rsc_description.kinematics import HandKinematics

        self.kin = HandKinematics(urdf)
        for pad in PAD_NAMES:
            self.kin.pad_frame(pad)  # ValueError now for a URDF without a pad's frames
        self.pad_names: tuple[str, ...] = PAD_NAMES
        self._state: dict[str, _PadState] = {p: _PadState() for p in self.pad_names}
        self._pad_index = {p: i for i, p in enumerate(self.pad_names)}
        self._tare = TaxelTare(len(self.pad_names), self.finder.n, self.config.tare())
        self._last_t: float | None = None
        #: Pads left out of the last :meth:`update` result, with the reason.
        self.dropped: dict[str, str] = {}
        #: Pad-frame contacts of the last update (also when the kinematics was unusable).
        self.pad_contacts: list[PadContact] = []

    def set_config(self, config: ContactEstimatorConfig) -> None:
        """Change thresholds at run time (keeps the hysteresis state)."""
        self.config = config
        self.finder.config = config
        self._tare.config = config.tare()

    def reset(self) -> None:
        """Forget every pad's hysteresis state and learned taxel offsets."""
        for st in self._state.values():
            st.held = 0
            st.prev = None
        self._tare.reset()
        self._last_t = None

    def _forget(self, name: str) -> None:
        st = self._state[name]
        st.held = 0
        st.prev = None

    def _taken_off(self, P: np.ndarray, names: list[str], t: float) -> np.ndarray:
        """The pads' frames with their learned taxel offsets taken off (rsc_sensing.pzr_tare)."""
        idx = [self._pad_index[nm] for nm in names]
        full = np.zeros(self._tare.shape)
        full[idx] = P
        known = np.zeros(len(self.pad_names), bool)
        known[idx] = True
        return self._tare.update(t, full, known)[idx]

    def _compensate(self, P: np.ndarray, names: list[str], dt: float | None) -> np.ndarray:
        """Undo the first-order taxel response (see ``ContactEstimatorConfig.response_time``)."""
        states = [self._state[nm] for nm in names]
        rows = [i for i, st in enumerate(states) if st.prev is not None]
        out = P
        if rows and dt is not None and dt > 0.0:
            b = math.exp(-dt / self.config.response_time)
            prev = np.stack([states[i].prev for i in rows])
            out = P.copy()
            out[rows] = (P[rows] - b * prev) / (1.0 - b)
        for i, st in enumerate(states):
            st.prev = P[i]
        return out

    def _validate_one_by_one(
        self, names: list[str], pads: Mapping[str, object], dropped: dict[str, str]
    ) -> tuple[list[str], np.ndarray | None]:
        """Pads of a mixed or bad layout: keep those of a valid size, stacked (k, rows*cols)."""
        ok: list[str] = []
        rows: list[np.ndarray] = []
        for name in names:
            arr, why = self.check_pad(name, pads[name], check_finite=False)
            if arr is None:
                dropped[name] = why
                self._forget(name)
            else:
                ok.append(name)
                rows.append(arr)
        return ok, (np.stack(rows) if rows else None)

    def check_pad(self, name: str, pressures: object, check_finite: bool = True) -> tuple[np.ndarray | None, str]:
        """Validate one pad's data: (flat pressures (rows*cols,) [kPa], "") or (None, reason)."""
        pad = self.hand.pad
        if name not in self._state:
            return None, f"unknown pad name {name!r}"
        try:
            arr = np.asarray(pressures, dtype=float)
        except (TypeError, ValueError) as exc:
            return None, f"not an array of numbers: {exc}"
        if arr.shape not in ((pad.rows, pad.cols), (pad.rows * pad.cols,)):
            return None, f"wrong size: expected {pad.rows}x{pad.cols}={pad.rows * pad.cols} taxels, got shape {arr.shape}"
        arr = arr.ravel()
        bad = ~np.isfinite(arr)
        if check_finite and bad.any():
            return None, f"{int(bad.sum())} non-finite taxel(s), first at index {int(np.argmax(bad))}"
        return arr, ""

    def update(
        self,
        pads: Mapping[str, object],
        q: np.ndarray | None,
        t: float,
        q_problem: str = "no joint state",
    ) -> list[ContactEstimate]:
        """Estimate the contacts of one PzR frame.

        Parameters
        ----------
        pads : mapping str -> array-like, shape (rows, cols) or (rows * cols,)
            [kPa] Taxel pressures of each pad, by pad name. Pads of :data:`PAD_NAMES`
            that are absent are dropped ("missing"); unknown names, wrong sizes and
            non-finite taxels drop that pad.
        q : array-like, shape (14,), or None
            [rad] Joint positions in JOINT_NAMES order, at the frame's time. None (or a
            bad vector) drops every pad with reason ``q_problem`` (or the vector's defect).
        t : float
            [s] Frame time; used to forget the hysteresis state after a gap.
        q_problem : str
            Why q is None (e.g. "stale joint state: ...").

        Returns
        -------
        list of ContactEstimate
            In PAD_NAMES order, then blob order. ``self.dropped`` gives the pads left out
            and why; ``self.pad_contacts`` the pad-frame estimates.
        """
        t = float(t)
        if not math.isfinite(t):
            raise ValueError(f"frame time must be finite, got {t!r}")
        if self._last_t is not None and (t < self._last_t or t - self._last_t > self.config.reset_after):
            self.reset()
        dt = None if self._last_t is None else t - self._last_t
        self._last_t = t
        dropped: dict[str, str] = {}
        for name in pads:
            if name not in self._state:
                dropped[str(name)] = f"unknown pad name {name!r}"
        n = self.finder.n
        names = []
        for name in self.pad_names:
            if name in pads:
                names.append(name)
            else:
                dropped[name] = "missing from the frame"
                self._forget(name)
        P: np.ndarray | None = None
        if names:
            # Fast path: every pad of the same valid layout, converted in one call.
            try:
                P = np.array([pads[nm] for nm in names], dtype=float)
            except (TypeError, ValueError):
                P = None
            if P is not None and P.shape[1:] not in ((self.hand.pad.rows, self.hand.pad.cols), (n,)):
                P = None
            if P is None:
                names, P = self._validate_one_by_one(names, pads, dropped)
            else:
                P = P.reshape(len(names), n)
        found: list[PadContact] = []
        geo = NO_GEOMETRY
        if names and P is not None:
            finite = np.isfinite(P).all(axis=1)
            if not finite.all():
                for i in np.flatnonzero(~finite).tolist():
                    dropped[names[i]] = self.check_pad(names[i], P[i])[1]
                    self._forget(names[i])
                names = [nm for nm, ok in zip(names, finite.tolist(), strict=True) if ok]
                P = P[finite]
            if names and self._tare.config.enabled:
                P = self._taken_off(P, names, t)
            if names and self.config.response_time > 0.0:
                P = self._compensate(P, names, dt)
            if names:
                found, held, geo = self.finder._find_all(P, [self._state[nm].held for nm in names], names)
                for nm, h in zip(names, held, strict=True):
                    self._state[nm].held = h
        self.pad_contacts = found
        qa: np.ndarray | None = None
        if q is not None:
            try:
                qa = self.kin.check_q(q)
            except ValueError as exc:
                q_problem = f"bad joint positions: {exc}"
        if qa is None:
            # Every pad whose data was usable is dropped for want of kinematics.
            for name in self.pad_names:
                dropped.setdefault(name, q_problem)
            self.dropped = dropped
            return []
        self.dropped = dropped
        if not found:
            return []
        names_k = [c.pad_name for c in found]
        pos, nrm, link_pos = self.kin.pad_points_to_palm(qa, names_k, geo[0], geo[1])
        return [
            ContactEstimate(c.pad_name, c.pad_name, pos[j], nrm[j], link_pos[j], c) for j, c in enumerate(found)
        ]


# ContactEstimatorConfig is defined in rsc_sensing.contact_config; it is named here too
# because this module is the documented entry point (README: Core API).
__all__ = [
    "PALM_FRAME",
    "ContactEstimate",
    "ContactEstimator",
    "ContactEstimatorConfig",
]
