"""Blobs of one pad frame: candidate taxels, per-blob hysteresis, one contact per blob
(ROS-free).

Taxels at or above ``off_threshold_kpa`` form candidate blobs (8-connected components,
so two separated footprints are two contacts). A candidate blob is a contact if its peak
reaches ``on_threshold_kpa`` (making), or if it overlaps a blob that was a contact on the
same pad in the previous frame (held: a contact breaks only when all its taxels fall
below ``off_threshold_kpa``). Its location is :mod:`rsc_sensing.blob_fit`'s.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rsc_description.hand import PadGeometry
from rsc_sensing.blob_fit import EDGE_FACTOR, correct_edges, surface_points
from rsc_sensing.contact_config import ContactEstimatorConfig
from rsc_sensing.taxel_sets import TaxelGrid

#: No contact's points and normals, shape (2, 0, 3) (read-only).
NO_GEOMETRY = np.empty((2, 0, 3))
NO_GEOMETRY.flags.writeable = False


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
        self.grid = TaxelGrid(pad.rows, pad.cols)
        self.n = self.grid.n
        u, s = pad.taxel_uv()
        self._u = u.ravel()
        self._s = s.ravel()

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
        cfg, grid = self.config, self.grid
        k = P.shape[0]
        new_held = [0] * k
        cand_mask = np.greater_equal(P, cfg.off_threshold_kpa)
        active_pads = np.flatnonzero(cand_mask.any(axis=1))
        if active_pads.size == 0:
            return [], new_held, NO_GEOMETRY
        packed = np.packbits(cand_mask[active_pads], axis=1, bitorder="little")
        comps: list[int] = []
        comp_pad: list[int] = []
        cand_of: dict[int, int] = {}
        for i, row in zip(active_pads.tolist(), packed, strict=True):
            cand = int.from_bytes(row.tobytes(), "little")
            cand_of[i] = cand
            for c in grid.components(cand):
                comps.append(c)
                comp_pad.append(i)
        # Blob and its centroid region (blob + one-taxel ring, minus other candidates' taxels),
        # unpacked for every candidate in one call.
        regions = [grid.dilate(c) & ~(cand_of[i] & ~c) for c, i in zip(comps, comp_pad, strict=True)]
        nc = len(comps)
        both = grid.to_masks(comps + regions)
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
            return [], new_held, NO_GEOMETRY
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
        edge = correct_edges(W, kept, u, s, grid, self.pad.pitch, cfg)
        pitch = self.pad.pitch
        cell = pitch * pitch
        geo = surface_points(u, s, self.pad.radius)
        on, off = cfg.on_threshold_kpa, cfg.off_threshold_kpa
        amp_den = max(4.0 * on - off, 1e-12)
        out: list[PadContact] = []
        for j, c in enumerate(kept):
            n_tax = c.bit_count()
            pk = peak_l[j]
            # blob_confidence(), inlined (it is called for every contact of every frame).
            conf = min(1.0, max(0.0, (pk - off) / amp_den)) * min(1.0, n_tax / 4.0) * EDGE_FACTOR[edge[j]]
            out.append(
                PadContact(
                    names[kpad[j]], u[j], s[j], geo[0, j], geo[1, j], n_tax * cell, psum[j],
                    psum[j] * cell * 1e3, pk, n_tax, conf, edge[j], c,
                )
            )
            new_held[kpad[j]] |= c
        return out, new_held, geo
