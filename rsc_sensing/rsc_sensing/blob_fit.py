"""Where a blob touches its pad: the centroid on the curved surface, the edge fit, the
confidence (ROS-free).

- **Centroid.** The pressure-weighted centroid in *surface coordinates* (u along the
  phalanx, s arc length across it) over the blob and a one-taxel ring around it, mapped
  onto the cylinder (:func:`surface_points`): a Cartesian average of taxel centres would
  fall inside the pad, the chord being shorter than the arc.
- **Edge fit.** Along an axis where the pad border cuts the blob, the vertex of a parabola
  fitted to the log of the blob's marginal pressure profile (:func:`log_parabola_peaks`,
  :func:`correct_edges`).
"""

from __future__ import annotations

import math

import numpy as np

from rsc_sensing.contact_config import ContactEstimatorConfig
from rsc_sensing.taxel_sets import TaxelGrid

#: Confidence factor of a blob by its edge verdict.
EDGE_FACTOR = {"": 1.0, "corrected": 0.7, "uncorrected": 0.4}


def blob_confidence(peak_kpa: float, n_taxels: int, edge: str, config: ContactEstimatorConfig) -> float:
    """Confidence [0..1] of a blob: amplitude x size x edge factors.

    amplitude = clip((peak - off) / (4 on - off), 0, 1) (0 at the off threshold, 1 from
    four times the on threshold); size = min(1, n_taxels / 4) (a blob of one taxel has
    little sub-taxel information); edge = 1 interior, 0.7 corrected, 0.4 uncorrected.
    """
    on, off = config.on_threshold_kpa, config.off_threshold_kpa
    amp = min(1.0, max(0.0, (peak_kpa - off) / max(4.0 * on - off, 1e-12)))
    size = min(1.0, n_taxels / 4.0)
    return amp * size * EDGE_FACTOR[edge]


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


def correct_edges(
    W: np.ndarray, blobs: list[int], u: list[float], s: list[float], grid: TaxelGrid, pitch: float,
    config: ContactEstimatorConfig,
) -> list[str]:
    """Edge verdict of each blob; ``u`` and ``s`` [m] corrected in place where the fit holds.

    Parameters
    ----------
    W : ndarray, shape (b, rows * cols)
        [kPa] Centroid weights of each blob (its region's pressures, 0 elsewhere).
    blobs : list of int, length b
        The blobs' taxel bit sets.
    u, s : list of float, length b
        [m] Their centroids in surface coordinates.

    Returns
    -------
    list of str, length b
        ``""`` (interior or not cut), ``"corrected"`` or ``"uncorrected"``.
    """
    border_r = grid.row_first | grid.row_last
    border_c = grid.col_first | grid.col_last
    edge = [""] * len(blobs)
    touch_r = [j for j, c in enumerate(blobs) if c & border_r]
    touch_c = [j for j, c in enumerate(blobs) if c & border_c]
    rows, cols = grid.rows, grid.cols
    for touch, axis, coord, n_ax in ((touch_r, 2, u, rows), (touch_c, 1, s, cols)):
        if not touch:
            continue
        marg = W[touch].reshape(len(touch), rows, cols).sum(axis=axis)
        # Cut by the border: the border sample of the marginal profile is a sizeable
        # fraction of its peak (else the lost tail, and the centroid's bias, is small).
        cut = (np.maximum(marg[:, 0], marg[:, -1]) >= config.edge_ratio * marg.max(axis=1)).tolist()
        if config.edge_correction and any(cut):
            pos = log_parabola_peaks(marg).tolist()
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
    return edge


def surface_points(u: list[float], s: list[float], radius: float) -> np.ndarray:
    """Points and outward normals on the pad surface (pad frame) of surface coordinates.

    The surface of :meth:`PadGeometry.surface_point` / :meth:`PadGeometry.surface_normal`
    for all blobs at once: shape (2, b, 3), ``[0]`` points [m], ``[1]`` unit normals.
    """
    nk = len(u)
    geo = np.empty((2, nk, 3))
    phi = np.asarray(s) / radius
    sin, cos = np.sin(phi), np.cos(phi)
    geo[0, :, 0], geo[0, :, 1], geo[0, :, 2] = u, radius * sin, radius * cos - radius
    geo[1, :, 0], geo[1, :, 1], geo[1, :, 2] = 0.0, sin, cos
    return geo
