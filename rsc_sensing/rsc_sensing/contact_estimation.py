"""Contact estimation from 8 x 8 piezoresistive (PzR) pads and forward kinematics (ROS-free).

Per pad and per frame:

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

Bit sets: a pad's taxel set is a Python ``int`` whose bit ``r * cols + c`` is taxel
(r, c); connected components and dilations are then a handful of integer shifts, which
keeps 12 pads well inside a fraction of a millisecond.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from rsc_description.hand import PAD_NAMES, HandSpec, PadGeometry, default_hand

#: Frame of every position and normal the estimator returns (the URDF root).
PALM_FRAME = "palm"
_EDGE_FACTOR = {"": 1.0, "corrected": 0.7, "uncorrected": 0.4}
_NO_GEOMETRY = np.empty((2, 0, 3))
_NO_GEOMETRY.flags.writeable = False


@dataclass(frozen=True)
class ContactEstimatorConfig:
    """Thresholds and options of the contact estimator.

    Parameters
    ----------
    on_threshold_kpa : float
        [kPa] Peak taxel pressure that makes a new contact.
    off_threshold_kpa : float
        [kPa] Taxels at or above it belong to a blob; a held contact breaks when all its
        taxels fall below it. ``0 < off <= on``.
    min_taxels : int
        Smallest blob (active taxels) reported as a contact.
    reset_after : float
        [s] A gap between two frames longer than this (or time going backwards) forgets
        the hysteresis state: old contacts must be made again.
    edge_correction : bool
        Use the log-parabola location along axes where the border cuts the blob.
    response_time : float
        [s] Time constant of the taxels' first-order response (0: no compensation). When
        > 0, each pad frame is deconvolved with the previous one of the same pad,
        ``p = (y_k - b y_(k-1)) / (1 - b)``, ``b = exp(-dt / response_time)`` (the exact
        inverse of a first-order sensor sampled at the frame times), so a contact that
        breaks is seen in the first frame after it broke rather than after the reading
        decays; white noise grows by ``sqrt(1 + b^2) / (1 - b)`` (1.17 at 5 ms and 100 Hz).
    edge_ratio : float
        A blob that reaches a border row / column counts as cut by it along that axis when
        the border sample of its marginal pressure profile is at least this fraction of the
        profile's maximum (below, the lost tail and the centroid's bias are small).
    """

    on_threshold_kpa: float = 6.0
    off_threshold_kpa: float = 3.0
    min_taxels: int = 1
    reset_after: float = 0.5
    edge_correction: bool = True
    edge_ratio: float = 0.2
    response_time: float = 0.0

    def __post_init__(self) -> None:
        on, off = self.on_threshold_kpa, self.off_threshold_kpa
        if not (math.isfinite(on) and math.isfinite(off)):
            raise ValueError(f"thresholds must be finite, got on={on!r} off={off!r} kPa")
        if not 0.0 < off <= on:
            raise ValueError(f"need 0 < off_threshold_kpa <= on_threshold_kpa, got off={off!r} on={on!r} kPa")
        if self.min_taxels < 1:
            raise ValueError(f"min_taxels must be >= 1, got {self.min_taxels!r}")
        if not 0.0 <= self.edge_ratio <= 1.0:
            raise ValueError(f"edge_ratio must be in [0, 1], got {self.edge_ratio!r}")
        if not (math.isfinite(self.response_time) and self.response_time >= 0.0):
            raise ValueError(f"response_time must be finite and >= 0 s, got {self.response_time!r}")
        if not self.reset_after > 0.0:
            raise ValueError(f"reset_after must be > 0 s, got {self.reset_after!r}")


@dataclass(slots=True)
class PadContact:
    """One contact (blob) on one pad, in the pad's own terms.

    Attributes
    ----------
    pad_name : str
    u, s : float
        [m] Surface coordinates of the contact point (along the phalanx, arc across).
    position_pad : ndarray, shape (3,)
        [m] Contact point on the curved surface, pad frame ``<pad>_pad``.
    normal_pad : ndarray, shape (3,)
        Outward unit surface normal there (into the object), pad frame.
    area : float
        [m^2] Active taxels x pitch^2.
    pressure_sum : float
        [kPa] Sum of the active taxels' pressures.
    force_estimate : float
        [N] ``pressure_sum * pitch**2 * 1e3``.
    peak_kpa : float
        [kPa] Highest taxel pressure of the blob.
    n_taxels : int
        Active taxels (>= off threshold).
    confidence : float
        [0..1] See :func:`blob_confidence`.
    edge : str
        ``""`` (interior), ``"corrected"`` (touches the border, log-parabola location) or
        ``"uncorrected"`` (touches the border, centroid kept: biased toward the centre).
    taxels : int
        Bit set of the active taxels (bit ``r * cols + c``).
    """

    pad_name: str
    u: float
    s: float
    position_pad: np.ndarray
    normal_pad: np.ndarray
    area: float
    pressure_sum: float
    force_estimate: float
    peak_kpa: float
    n_taxels: int
    confidence: float
    edge: str
    taxels: int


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


def blob_confidence(peak_kpa: float, n_taxels: int, edge: str, config: ContactEstimatorConfig) -> float:
    """Confidence [0..1] of a blob: amplitude x size x edge factors.

    amplitude = clip((peak - off) / (4 on - off), 0, 1) (0 at the off threshold, 1 from
    four times the on threshold); size = min(1, n_taxels / 4) (a blob of one taxel has
    little sub-taxel information); edge = 1 interior, 0.7 corrected, 0.4 uncorrected.
    """
    on, off = config.on_threshold_kpa, config.off_threshold_kpa
    amp = min(1.0, max(0.0, (peak_kpa - off) / max(4.0 * on - off, 1e-12)))
    size = min(1.0, n_taxels / 4.0)
    return amp * size * _EDGE_FACTOR[edge]


class PadBlobFinder:
    """Blob detection with per-blob hysteresis and sub-taxel location on one pad geometry.

    Stateless: the caller keeps each pad's held taxel set (see :meth:`find`).

    Parameters
    ----------
    pad : PadGeometry
    config : ContactEstimatorConfig
    """

    def __init__(self, pad: PadGeometry, config: ContactEstimatorConfig) -> None:
        if pad.rows < 3 or pad.cols < 3:
            raise ValueError(f"pads need at least 3 x 3 taxels, got {pad.rows} x {pad.cols}")
        self.pad = pad
        self.config = config
        rows, cols = pad.rows, pad.cols
        self.n = rows * cols
        self._full = (1 << self.n) - 1
        col0 = sum(1 << (r * cols) for r in range(rows))
        self._not_col0 = self._full & ~col0
        self._not_col_last = self._full & ~(col0 << (cols - 1))
        self._row_first = (1 << cols) - 1
        self._row_last = self._row_first << ((rows - 1) * cols)
        self._col_first = col0
        self._col_last = col0 << (cols - 1)
        u, s = pad.taxel_uv()
        self._u = u.ravel()
        self._s = s.ravel()
        self._nbytes = (self.n + 7) // 8

    # -- bit sets -------------------------------------------------------------------------
    def dilate(self, b: int) -> int:
        """8-neighbourhood dilation of a taxel bit set."""
        h = b | ((b << 1) & self._not_col0) | ((b >> 1) & self._not_col_last)
        return (h | (h << self.pad.cols) | (h >> self.pad.cols)) & self._full

    def components(self, m: int) -> list[int]:
        """8-connected components of bit set ``m``, lowest taxel first."""
        out: list[int] = []
        while m:
            f = m & -m
            while True:
                g = self.dilate(f) & m
                if g == f:
                    break
                f = g
            out.append(f)
            m &= ~f
        return out

    def to_bits(self, mask: np.ndarray) -> int:
        """Bit set of a boolean array of shape (rows, cols) or (rows * cols,)."""
        return int.from_bytes(np.packbits(mask.ravel(), bitorder="little").tobytes(), "little")

    def to_mask(self, b: int) -> np.ndarray:
        """Boolean array, shape (rows * cols,), of bit set ``b``."""
        raw = np.frombuffer(b.to_bytes(self._nbytes, "little"), dtype=np.uint8)
        return np.unpackbits(raw, bitorder="little", count=self.n).astype(bool)

    def to_masks(self, bits: list[int]) -> np.ndarray:
        """Boolean array, shape (len(bits), rows * cols), of several bit sets at once."""
        raw = b"".join(b.to_bytes(self._nbytes, "little") for b in bits)
        arr = np.frombuffer(raw, dtype=np.uint8).reshape(len(bits), self._nbytes)
        return np.unpackbits(arr, axis=1, bitorder="little", count=self.n).astype(bool)

    # -- detection ------------------------------------------------------------------------
    def find(self, p: np.ndarray, held: int, pad_name: str = "") -> tuple[list[PadContact], int]:
        """Contacts on one pad frame (see :meth:`find_all`).

        Parameters
        ----------
        p : ndarray, shape (rows, cols) or (rows * cols,)
            [kPa] Finite taxel pressures, row-major.
        held : int
            Bit set of the taxels of this pad's contacts in the previous frame.
        pad_name : str
            Copied into the results.

        Returns
        -------
        contacts : list of PadContact
        held : int
            The new held bit set.
        """
        contacts, new_held = self.find_all(np.asarray(p, dtype=float).reshape(1, self.n), [held], [pad_name])
        return contacts, new_held[0]

    def find_all(
        self, P: np.ndarray, held: list[int], names: list[str]
    ) -> tuple[list[PadContact], list[int]]:
        """Contacts on several pads of this geometry, vectorized over the blobs.

        Parameters
        ----------
        P : ndarray, shape (k, rows * cols)
            [kPa] Finite taxel pressures of k pads, row-major.
        held : list of int, length k
            Each pad's held bit set from the previous frame (0: no contact).
        names : list of str, length k
            Pad names, copied into the results.

        Returns
        -------
        contacts : list of PadContact
            Pad order, then lowest taxel first.
        held : list of int, length k
            The new held bit sets (union of each pad's contacts' active taxels).
        """
        contacts, new_held, _ = self._find_all(P, held, names)
        return contacts, new_held

    def _find_all(
        self, P: np.ndarray, held: list[int], names: list[str]
    ) -> tuple[list[PadContact], list[int], np.ndarray]:
        """:meth:`find_all`, plus the contacts' points and normals, shape (2, n_contacts, 3)."""
        cfg = self.config
        k = P.shape[0]
        new_held = [0] * k
        cand_mask = np.greater_equal(P, cfg.off_threshold_kpa)
        active_pads = np.flatnonzero(cand_mask.any(axis=1))
        if active_pads.size == 0:
            return [], new_held, _NO_GEOMETRY
        packed = np.packbits(cand_mask[active_pads], axis=1, bitorder="little")
        comps: list[int] = []
        comp_pad: list[int] = []
        cand_of: dict[int, int] = {}
        for i, row in zip(active_pads.tolist(), packed, strict=True):
            cand = int.from_bytes(row.tobytes(), "little")
            cand_of[i] = cand
            for c in self.components(cand):
                comps.append(c)
                comp_pad.append(i)
        # Blob and its centroid region (blob + one-taxel ring, minus other candidates' taxels),
        # unpacked for every candidate in one call.
        regions = [self.dilate(c) & ~(cand_of[i] & ~c) for c, i in zip(comps, comp_pad, strict=True)]
        nc = len(comps)
        both = self.to_masks(comps + regions)
        Pc = P[comp_pad]
        # Pressures on a blob are >= off > 0, so a product with the mask keeps the maximum.
        peaks_l = (both[:nc] * Pc).max(axis=1).tolist()
        on = cfg.on_threshold_kpa
        keep = [
            j
            for j, (c, i) in enumerate(zip(comps, comp_pad, strict=True))
            if (peaks_l[j] >= on or c & held[i]) and c.bit_count() >= cfg.min_taxels
        ]
        if not keep:
            return [], new_held, _NO_GEOMETRY
        kept = [comps[j] for j in keep]
        kpad = [comp_pad[j] for j in keep]
        Pk = Pc[keep]
        M = both[keep]
        W = both[[nc + j for j in keep]] * np.maximum(Pk, 0.0)
        wsum = W.sum(axis=1)
        u = ((W @ self._u) / wsum).tolist()
        s = ((W @ self._s) / wsum).tolist()
        psum = (M * Pk).sum(axis=1).tolist()
        peak_l = [peaks_l[j] for j in keep]
        border_r = self._row_first | self._row_last
        border_c = self._col_first | self._col_last
        edge = [""] * len(kept)
        touch_r = [j for j, c in enumerate(kept) if c & border_r]
        touch_c = [j for j, c in enumerate(kept) if c & border_c]
        rows, cols, pitch = self.pad.rows, self.pad.cols, self.pad.pitch
        for touch, axis, coord, n_ax in ((touch_r, 2, u, rows), (touch_c, 1, s, cols)):
            if not touch:
                continue
            marg = W[touch].reshape(len(touch), rows, cols).sum(axis=axis)
            # Cut by the border: the border sample of the marginal profile is a sizeable
            # fraction of its peak (else the lost tail, and the centroid's bias, is small).
            cut = (np.maximum(marg[:, 0], marg[:, -1]) >= cfg.edge_ratio * marg.max(axis=1)).tolist()
            if cfg.edge_correction and any(cut):
                pos = self.log_parabola_peaks(marg).tolist()
            else:
                pos = [math.nan] * len(touch)
            for j, x, is_cut in zip(touch, pos, cut, strict=True):
                if not is_cut:
                    continue
                if math.isnan(x):
                    edge[j] = "uncorrected"
                else:
                    coord[j] = (x - (n_ax - 1) / 2) * pitch
                    if not edge[j]:
                        edge[j] = "corrected"
        radius = self.pad.radius
        cell = pitch * pitch
        # The pad surface of PadGeometry.surface_point / surface_normal, for all blobs at once.
        nk = len(kept)
        geo = np.empty((2, nk, 3))
        phi = np.asarray(s) / radius
        sin, cos = np.sin(phi), np.cos(phi)
        geo[0, :, 0], geo[0, :, 1], geo[0, :, 2] = u, radius * sin, radius * cos - radius
        geo[1, :, 0], geo[1, :, 1], geo[1, :, 2] = 0.0, sin, cos
        on, off = cfg.on_threshold_kpa, cfg.off_threshold_kpa
        amp_den = max(4.0 * on - off, 1e-12)
        out: list[PadContact] = []
        for j, c in enumerate(kept):
            n_tax = c.bit_count()
            pk = peak_l[j]
            # blob_confidence(), inlined (it is called for every contact of every frame).
            conf = min(1.0, max(0.0, (pk - off) / amp_den)) * min(1.0, n_tax / 4.0) * _EDGE_FACTOR[edge[j]]
            out.append(
                PadContact(
                    names[kpad[j]], u[j], s[j], geo[0, j], geo[1, j], n_tax * cell, psum[j],
                    psum[j] * cell * 1e3, pk, n_tax, conf, edge[j], c,
                )
            )
            new_held[kpad[j]] |= c
        return out, new_held, geo

    @staticmethod
    def log_parabola_peaks(m: np.ndarray) -> np.ndarray:
        """Sub-taxel peak indices of marginal profiles; NaN where no fit is possible.

        Parameters
        ----------
        m : ndarray, shape (b, n)
            Non-negative profiles (pressure summed across the other axis), n >= 3.

        Returns
        -------
        ndarray, shape (b,)
            Vertex of the parabola through the logs of three consecutive samples around
            each profile's maximum (the three border-most if the maximum is on the
            border), clamped to the pad's extent [-0.5, n - 0.5] in taxel index units.
            NaN if a sample of the three is ~0 or the log-profile is not concave.
        """
        n = m.shape[1]
        out: list[float] = []
        # Plain Python: b is a handful of blobs, numpy's per-call cost would dominate.
        for row in m.tolist():
            k = min(max(row.index(max(row)), 1), n - 2)
            a, c, e = row[k - 1], row[k], row[k + 1]
            if min(a, c, e) <= 1e-9 * max(a, c, e):
                out.append(math.nan)
                continue
            la, lc, le = math.log(a), math.log(c), math.log(e)
            curv = la - 2.0 * lc + le
            if curv >= -1e-12:
                out.append(math.nan)
                continue
            out.append(min(max(k + 0.5 * (la - le) / curv, -0.5), n - 0.5))
        return np.asarray(out, dtype=float)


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
        self._last_t: float | None = None
        #: Pads left out of the last :meth:`update` result, with the reason.
        self.dropped: dict[str, str] = {}
        #: Pad-frame contacts of the last update (also when the kinematics was unusable).
        self.pad_contacts: list[PadContact] = []

    def set_config(self, config: ContactEstimatorConfig) -> None:
        """Change thresholds at run time (keeps the hysteresis state)."""
        self.config = config
        self.finder.config = config

    def reset(self) -> None:
        """Forget every pad's hysteresis state."""
        for st in self._state.values():
            st.held = 0
            st.prev = None
        self._last_t = None

    def _forget(self, name: str) -> None:
        st = self._state[name]
        st.held = 0
        st.prev = None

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
        geo = _NO_GEOMETRY
        if names and P is not None:
            finite = np.isfinite(P).all(axis=1)
            if not finite.all():
                for i in np.flatnonzero(~finite).tolist():
                    dropped[names[i]] = self.check_pad(names[i], P[i])[1]
                    self._forget(names[i])
                names = [nm for nm, ok in zip(names, finite.tolist(), strict=True) if ok]
                P = P[finite]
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


__all__ = [
    "PALM_FRAME",
    "ContactEstimate",
    "ContactEstimator",
    "ContactEstimatorConfig",
    "PadBlobFinder",
    "PadContact",
    "blob_confidence",
]
