"""Contacts of a grasp (ROS-free): validated positions and normals, contact frames, and
the grasp matrix G.

Hard-finger contacts (DESIGN.md). Contact i has the frame R_i = [n_i t1_i t2_i]
(columns, palm axes), n_i the unit normal pointing into the object. Its force
f_i = (f_n, f_t1, f_t2) is expressed in that frame; f_c in R^{3n} stacks them. The grasp
matrix G (6 x 3n): block i = [R_i ; [p_i - p_ref]x R_i], p_ref = mean contact position.
N(G) does not depend on p_ref.
"""

from __future__ import annotations

import math

import numpy as np

from rsc_description.kinematics import LEVI_CIVITA, skew

#: Fixed tangent references (palm axes), used when no previous tangent is known.
_REF_PRIMARY = np.array([0.0, 0.0, 1.0])
_REF_FALLBACK = np.array([1.0, 0.0, 0.0])
#: A reference whose projection on the tangent plane is shorter than this is degenerate.
_MIN_PROJECTION = 0.3
#: [m] contact positions farther than this from the palm origin are a unit error.
MAX_CONTACT_DISTANCE = 1.0
#: Allowed deviation of a normal's length from 1 (it is renormalized within it).
NORMAL_LENGTH_TOLERANCE = 1e-3


# ---------------------------------------------------------------------- validation
def validate_contacts(positions: np.ndarray, normals: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Check contact arrays; return (positions, unit normals) as float arrays.

    Parameters
    ----------
    positions : array-like, shape (n, 3)
        [m] contact points, palm frame.
    normals : array-like, shape (n, 3)
        Unit normals into the object, palm frame (length 1 within 1e-3).

    Raises
    ------
    ValueError
        Wrong shape, non-finite value, a position beyond 1 m (a unit error, e.g. mm),
        or a normal that is not of unit length; the message names the contact.
    """
    p = np.asarray(positions, dtype=float)
    nr = np.asarray(normals, dtype=float)
    if p.ndim != 2 or p.shape[1] != 3:
        raise ValueError(f"contact positions: expected shape (n, 3), got {p.shape}")
    if nr.shape != p.shape:
        raise ValueError(f"contact normals: expected shape {p.shape} like the positions, got {nr.shape}")
    if not math.isfinite(p.sum() + nr.sum()):
        for what, arr in (("position", p), ("normal", nr)):
            bad = ~np.all(np.isfinite(arr), axis=1)
            if np.any(bad):
                i = int(np.argmax(bad))
                raise ValueError(f"contact {i} {what} is not finite: {arr[i].tolist()}")
    d2 = np.einsum("ij,ij->i", p, p)
    if d2.max(initial=0.0) > MAX_CONTACT_DISTANCE**2:
        dist = np.sqrt(d2)
        i = int(np.argmax(dist))
        raise ValueError(
            f"contact {i} position {p[i].tolist()} is {dist[i]:.3g} m from the palm origin "
            f"(> {MAX_CONTACT_DISTANCE} m): positions must be in metres"
        )
    length = np.sqrt(np.einsum("ij,ij->i", nr, nr))
    off = np.abs(length - 1.0)
    if off.size and off.max() > NORMAL_LENGTH_TOLERANCE:
        i = int(np.argmax(off))
        raise ValueError(f"contact {i} normal {nr[i].tolist()} has length {length[i]:.6g}, expected a unit vector")
    return p, nr / length[:, None]


# ---------------------------------------------------------------------- frames
def contact_frames(normals: np.ndarray, references: np.ndarray | None = None) -> np.ndarray:
    """Contact frames R_i = [n_i t1_i t2_i] (columns), continuous in n_i.

    t1_i is the projection of ``references[i]`` on the plane orthogonal to n_i
    (normalized); t2_i = n_i x t1_i. Pass the previous t1 of the same contact as its
    reference to get frames that never flip when the normal moves a little. Where the
    reference is missing (NaN row) or nearly parallel to n_i, the palm z axis is used,
    and the palm x axis when z is nearly parallel too.

    Parameters
    ----------
    normals : array-like, shape (n, 3)
        Unit normals (palm frame).
    references : array-like, shape (n, 3), optional
        Tangent references; default: the fixed palm axes.

    Returns
    -------
    ndarray, shape (n, 3, 3)
        R[i] has columns n_i, t1_i, t2_i.
    """
    nr = np.asarray(normals, dtype=float)
    n = nr.shape[0]
    ref = np.broadcast_to(_REF_PRIMARY, (n, 3)).copy() if references is None else np.array(references, dtype=float)
    if ref.shape != (n, 3):
        raise ValueError(f"tangent references: expected shape ({n}, 3), got {ref.shape}")
    if not np.isfinite(ref).all():
        ref[~np.all(np.isfinite(ref), axis=1)] = _REF_PRIMARY
    t1 = ref - np.einsum("ij,ij->i", ref, nr)[:, None] * nr
    norm = np.sqrt(np.einsum("ij,ij->i", t1, t1))
    # Weak: the reference is (nearly) parallel to the normal, or zero.
    weak = norm < np.maximum(_MIN_PROJECTION * np.sqrt(np.einsum("ij,ij->i", ref, ref)), 1e-12)
    if weak.any():
        for alt in (_REF_PRIMARY, _REF_FALLBACK):
            cand = alt - (nr[weak] @ alt)[:, None] * nr[weak]
            cn = np.linalg.norm(cand, axis=1)
            ok = cn >= _MIN_PROJECTION
            idx = np.flatnonzero(weak)[ok]
            t1[idx] = cand[ok]
            norm[idx] = cn[ok]
            weak[idx] = False
            if not weak.any():
                break
    t1 /= norm[:, None]
    t2 = np.einsum("abd,ib,id->ia", LEVI_CIVITA, nr, t1)  # n x t1
    R = np.empty((n, 3, 3))
    R[:, :, 0] = nr
    R[:, :, 1] = t1
    R[:, :, 2] = t2
    return R


# ---------------------------------------------------------------------- G
def grasp_matrix(positions: np.ndarray, frames: np.ndarray, reference: np.ndarray | None = None) -> np.ndarray:
    """Grasp matrix G, shape (6, 3n): w_obj = G f_c (hard-finger contacts).

    Parameters
    ----------
    positions : array-like, shape (n, 3)
        [m] contact points.
    frames : array-like, shape (n, 3, 3)
        Contact frames (columns n, t1, t2).
    reference : array-like, shape (3,), optional
        [m] moment reference point; default the mean contact position.

    Returns
    -------
    ndarray, shape (6, 3n)
        Rows 0-2 force [N per N], rows 3-5 moment about ``reference`` [N m per N].
    """
    p = np.asarray(positions, dtype=float)
    R = np.asarray(frames, dtype=float)
    n = p.shape[0]
    if R.shape != (n, 3, 3):
        raise ValueError(f"contact frames: expected shape ({n}, 3, 3), got {R.shape}")
    ref = p.mean(axis=0) if reference is None else np.asarray(reference, dtype=float)
    if ref.shape != (3,):
        raise ValueError(f"reference point: expected shape (3,), got {ref.shape}")
    # Block i: (R_i ; [r_i]x R_i), laid out as (row, contact, column).
    G = np.empty((6, n, 3))
    G[:3] = R.transpose(1, 0, 2)
    G[3:] = (skew(p - ref) @ R).transpose(1, 0, 2)
    return G.reshape(6, 3 * n)
