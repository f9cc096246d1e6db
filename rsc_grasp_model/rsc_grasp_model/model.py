"""Contact-centric grasp model (ROS-free): contact frames, G, J, N(G), controllability.

Hard-finger contacts (DESIGN.md). Contact i has the frame R_i = [n_i t1_i t2_i]
(columns, palm axes), n_i the unit normal pointing into the object. Its force
f_i = (f_n, f_t1, f_t2) is expressed in that frame; f_c in R^{3n} stacks them.

- Grasp matrix G (6 x 3n): block i = [R_i ; [p_i - p_ref]x R_i], p_ref = mean contact
  position. N(G) does not depend on p_ref.
- Hand Jacobian J (3n x m): block i = R_i^T J_point,i(q), tau = J^T f_c.
- V: orthonormal basis of the controllable part of N(G): the directions of N(G) that
  lie in N(J^T) (cannot be produced by joint torques) removed.

Two equivalent routes are implemented. The reference one: ``null_space_basis`` (SVD of
G) then ``controllable_part`` (SVD of J^T V, keep the right singular vectors with
non-negligible singular values). The one :class:`GraspModeler` runs, cheaper:
``centroid_row_space`` (G G^T is block diagonal about the centroid: a 3 x 3
eigenproblem gives the row space Q) then ``controllable_basis`` (range of (I - Q Q^T) J,
an m x m eigenproblem). The tests check that both give the same subspace.
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from rsc_description.kinematics import LEVI_CIVITA, HandKinematics, skew

try:  # scipy is pinned in requirements.lock (cvxpy and osqp need it); numpy is the fallback.
    from scipy.linalg import lapack as _lapack
except ImportError:  # pragma: no cover
    _lapack = None

#: Fixed tangent references (palm axes), used when no previous tangent is known.
_REF_PRIMARY = np.array([0.0, 0.0, 1.0])
_REF_FALLBACK = np.array([1.0, 0.0, 0.0])
#: A reference whose projection on the tangent plane is shorter than this is degenerate.
_MIN_PROJECTION = 0.3
#: [m] contact positions farther than this from the palm origin are a unit error.
MAX_CONTACT_DISTANCE = 1.0
#: Smallest relative eigenvalue threshold usable on a Gram matrix (see centroid_row_space).
_GRAM_FLOOR = 1e-13
#: Below this ratio of kept eigenvalues the controllable basis is re-orthonormalized.
_CLEANUP_RATIO = 1e-4
#: Allowed deviation of a normal's length from 1 (it is renormalized within it).
NORMAL_LENGTH_TOLERANCE = 1e-3


def _eigh(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigen-decomposition of a small symmetric matrix, ascending (LAPACK dsyevd directly:
    numpy's wrapper costs more than the decomposition at these sizes)."""
    if _lapack is not None:
        w, v, info = _lapack.dsyevd(S)
        if info == 0:
            return w, v
    return np.linalg.eigh(S)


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


# ---------------------------------------------------------------------- G, V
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


def null_space_basis(G: np.ndarray, rank_tolerance: float = 1e-9) -> tuple[np.ndarray, int]:
    """Orthonormal basis of N(G) from its SVD.

    Parameters
    ----------
    G : array-like, shape (6, 3n)
    rank_tolerance : float
        Singular values below ``rank_tolerance * max(s)`` count as zero. Because rows
        3-5 of G are in metres, the tolerance is applied to G with its moment rows
        scaled by 1 / (largest contact distance from the reference), so that it does not
        depend on the size of the grasp.

    Returns
    -------
    V : ndarray, shape (3n, k)
        V^T V = I, G V = 0.
    rank : int
        Rank of G.
    """
    G = np.asarray(G, dtype=float)
    if G.ndim != 2 or G.shape[0] != 6 or G.shape[1] % 3 != 0:
        raise ValueError(f"grasp matrix: expected shape (6, 3n), got {G.shape}")
    cols = G.shape[1]
    # Moment rows scaled to force units: the lever arm of each column is bounded by |r|.
    lever = float(np.max(np.abs(G[3:]))) if cols else 0.0
    Gs = G.copy()
    if lever > 0.0:
        Gs[3:] /= lever
    _, s, vt = np.linalg.svd(Gs, full_matrices=True)
    smax = float(s[0]) if s.size else 0.0
    rank = int(np.count_nonzero(s > rank_tolerance * smax)) if smax > 0 else 0
    return vt[rank:].T.copy(), rank


def controllable_part(V: np.ndarray, J: np.ndarray, tolerance: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Remove from span(V) the directions that lie in N(J^T).

    Within N(G), the complement of N(G) ∩ N(J^T) is spanned by the right singular
    vectors of M = J^T V with non-zero singular values. They are computed from the
    symmetric eigenproblem of the smaller of M M^T (m x m) and M^T M (k x k), then
    re-orthonormalized (one Cholesky-QR pass).

    Parameters
    ----------
    V : array-like, shape (3n, k)
        Orthonormal basis of N(G).
    J : array-like, shape (3n, m)
        Hand Jacobian [m/rad].
    tolerance : float
        A direction is kept when its singular value of J^T V exceeds
        ``tolerance * ||J||_F`` (relative: a force direction the joints can hardly
        feel would otherwise demand huge forces for tiny torques).

    Returns
    -------
    Vc : ndarray, shape (3n, kc)
        Orthonormal basis of the controllable part, kc <= min(k, m), strongest first.
    sigma : ndarray, shape (min(k, m),)
        Singular values of J^T V [m], descending (diagnostics).
    """
    V = np.asarray(V, dtype=float)
    J = np.asarray(J, dtype=float)
    if V.ndim != 2 or J.ndim != 2 or J.shape[0] != V.shape[0]:
        raise ValueError(f"V {V.shape} and J {J.shape} must have the same number of rows (3n)")
    k = V.shape[1]
    m = J.shape[1]
    if k == 0 or m == 0:
        return V[:, :0].copy(), np.zeros(0)
    M = J.T @ V
    thr = (tolerance * float(np.sqrt(np.sum(J * J)))) ** 2
    if m <= k:
        w, U = np.linalg.eigh(M @ M.T)
        w, U = w[::-1], U[:, ::-1]
        keep = int(np.count_nonzero(w > thr)) if thr > 0 else 0
        W = (M.T @ U[:, :keep]) / np.sqrt(w[:keep])
    else:
        w, W = np.linalg.eigh(M.T @ M)
        w, W = w[::-1], W[:, ::-1]
        keep = int(np.count_nonzero(w > thr)) if thr > 0 else 0
        W = W[:, :keep]
    sigma = np.sqrt(np.maximum(w, 0.0))
    Vc = V @ W
    if keep:
        L = np.linalg.cholesky(Vc.T @ Vc)
        Vc = np.linalg.solve(L, Vc.T).T
    return Vc, sigma


def row_space_basis(G: np.ndarray, rank_tolerance: float = 1e-9) -> tuple[np.ndarray, int]:
    """Orthonormal basis Q, shape (3n, r), of the row space of G (thin SVD), and r = rank G.

    N(G) is the orthogonal complement of span(Q): P_N(G) = I - Q Q^T. The rank uses the
    same scaled tolerance as :func:`null_space_basis`.
    """
    G = np.asarray(G, dtype=float)
    if G.ndim != 2 or G.shape[0] != 6 or G.shape[1] % 3 != 0:
        raise ValueError(f"grasp matrix: expected shape (6, 3n), got {G.shape}")
    if G.shape[1] == 0:
        return np.zeros((0, 0)), 0
    lever = float(np.abs(G[3:]).max())
    Gs = G.copy()
    if lever > 0.0:
        Gs[3:] /= lever
    _, s, vt = np.linalg.svd(Gs, full_matrices=False)
    rank = int(np.count_nonzero(s > rank_tolerance * s[0])) if s[0] > 0 else 0
    return vt[:rank].T, rank


def centroid_row_space(G: np.ndarray, rank_tolerance: float = 1e-9) -> tuple[np.ndarray, int, float]:
    """Row space of a grasp matrix built about the contact centroid, from its structure.

    With the reference at the centroid, G G^T = blockdiag(n I_3, M) exactly, where
    M = sum_i [r_i]x [r_i]x^T is the (unit-mass) inertia tensor of the contact points
    about their centroid: the force rows are orthogonal to the moment rows and the
    normals do not matter. So a 3 x 3 eigenproblem replaces the SVD of G:
    Q = [G_f^T / sqrt(n), G_m^T U_M diag(w)^(-1/2)] over the non-negligible
    eigenvalues w of M. For any unit axis a through the centroid, a^T M a is the sum of
    squared distances of the contacts to that axis; its minimum tells how far the
    contacts are from collinear.

    Parameters
    ----------
    G : ndarray, shape (6, 3n)
        Grasp matrix with reference = mean contact position (as :func:`grasp_matrix`
        builds it by default).
    rank_tolerance : float
        Relative tolerance on the singular values of G with its moment rows scaled by
        1 / (largest lever arm), as in :func:`null_space_basis`; effectively at least
        ~3e-7 here (see the note on the Gram floor in the code).

    Returns
    -------
    Q : ndarray, shape (3n, r)
        Orthonormal basis of the row space.
    rank : int
    rms_line_distance : float
        [m] root-mean-square distance of the contacts to their best-fit line.
    """
    n = G.shape[1] // 3
    Gf, Gm = G[:3], G[3:]
    w, U = _eigh(Gm @ Gm.T)
    lever2 = float(np.max(np.einsum("ij,ij->j", Gm, Gm))) if n else 0.0
    # Scaled singular values: sqrt(n) for the force block, sqrt(w / lever^2) for the moments.
    smax = max(float(np.sqrt(n)), float(np.sqrt(max(w[-1], 0.0) / lever2)) if lever2 > 0 else 0.0)
    # Eigenvalues of a Gram matrix carry an absolute error ~ eps * w_max: the relative
    # threshold on them cannot go below ~1e-13 (singular values: ~3e-7) without
    # counting rounding noise as rank (two contacts would flicker between rank 5 and 6).
    rel = max(rank_tolerance**2, _GRAM_FLOOR)
    keep = w > rel * smax**2 * lever2 if lever2 > 0 else np.zeros(3, dtype=bool)
    Q = np.empty((3 * n, 3 + int(keep.sum())))
    Q[:, :3] = Gf.T / np.sqrt(n)
    Q[:, 3:] = (Gm.T @ U[:, keep]) / np.sqrt(w[keep])
    rms = float(np.sqrt(max(w[0], 0.0) / n)) if n else 0.0
    return Q, Q.shape[1], rms


def controllable_basis(Q: np.ndarray, J: np.ndarray, tolerance: float = 1e-6) -> tuple[np.ndarray, np.ndarray]:
    """Controllable part of N(G) from the row-space basis Q of G, without forming N(G).

    Within N(G), the complement of N(G) ∩ N(J^T) is the range of P J, P = I - Q Q^T the
    projector onto N(G) (x in N(G) is orthogonal to P J exactly when J^T x = 0). Its
    singular values are those of J^T V for any orthonormal basis V of N(G), so the
    tolerance means the same as in :func:`controllable_part`.

    Parameters
    ----------
    Q : ndarray, shape (3n, r)
        Orthonormal basis of the row space of G.
    J : ndarray, shape (3n, m)
    tolerance : float
        Keep directions whose singular value exceeds ``tolerance * ||J||_F``.

    Returns
    -------
    Vc : ndarray, shape (3n, kc), orthonormal, G Vc = 0
    sigma : ndarray, descending singular values of P J [m]
    """
    n3, m = J.shape
    A = J - Q @ (Q.T @ J)
    thr = max(tolerance**2, _GRAM_FLOOR) * float(np.einsum("ij,ij->", J, J))
    small = n3 <= m
    w, U = _eigh(A @ A.T if small else A.T @ A)  # ascending
    keep = int(np.count_nonzero(w > thr)) if thr > 0 else 0
    sel = U[:, w.size - keep:][:, ::-1]  # strongest first
    wk = w[w.size - keep:][::-1]
    sigma = np.sqrt(np.maximum(w[::-1][: min(n3, m)], 0.0))
    Vc = sel if small else (A @ sel) / np.sqrt(wk)
    # Rounding: orthonormality and G Vc = 0 hold to ~eps * w_max / w_min_kept. Clean up
    # (project out the row space, one Cholesky-QR pass) only when that ratio is large.
    if keep and wk[-1] < _CLEANUP_RATIO * wk[0]:
        Vc = Vc - Q @ (Q.T @ Vc)
        L = np.linalg.cholesky(Vc.T @ Vc)
        Vc = np.linalg.solve(L, Vc.T).T
    return Vc, sigma


# ---------------------------------------------------------------------- result
@dataclass
class GraspModelResult:
    """Everything one update produces (palm frame, SI units).

    Attributes
    ----------
    positions : ndarray, shape (n, 3)   [m]
    frames : ndarray, shape (n, 3, 3)   contact frames, columns n, t1, t2
    G : ndarray, shape (6, 3n)          reference = mean contact position
    J : ndarray, shape (3n, m)          [m/rad], tau = J^T f_c (zeros when no joints)
    null_dim : int                      k = dim N(G) = 3n - rank G
    V : ndarray, shape (3n, kc)         basis of the controllable part of N(G)
    V_full : ndarray, shape (3n, k)     basis of N(G) (computed on first access)
    uncontrollable_dim : int            k - kc
    graspable, controllable : bool
    reason : str                        why not graspable / controllable, "" otherwise
    compute_time_ms : float             [ms] wall time of the update
    """

    pads: list[str]
    links: list[str]
    joint_names: tuple[str, ...]
    positions: np.ndarray
    frames: np.ndarray
    G: np.ndarray
    J: np.ndarray
    null_dim: int
    V: np.ndarray
    tau_min: np.ndarray
    tau_max: np.ndarray
    graspable: bool
    controllable: bool
    reason: str
    compute_time_ms: float = 0.0
    jacobian_singular_values: np.ndarray = field(default_factory=lambda: np.zeros(0))
    rank_tolerance: float = 1e-9
    _v_full: np.ndarray | None = field(default=None, repr=False)

    @property
    def V_full(self) -> np.ndarray:
        """Orthonormal basis of N(G), shape (3n, null_dim) (diagnostics; not used by the update)."""
        if self._v_full is None:
            self._v_full = null_space_basis(self.G, self.rank_tolerance)[0] if self.G.shape[1] else np.zeros((0, 0))
        return self._v_full

    @property
    def n(self) -> int:
        return len(self.pads)

    @property
    def k(self) -> int:
        return int(self.V.shape[1])

    @property
    def uncontrollable_dim(self) -> int:
        return int(self.null_dim - self.V.shape[1])


def degenerate_result(
    reason: str,
    joint_names: Sequence[str],
    tau_min: np.ndarray,
    tau_max: np.ndarray,
    pads: Sequence[str] = (),
    links: Sequence[str] = (),
) -> GraspModelResult:
    """A model that cannot be used (graspable = controllable = False) with its reason."""
    m = len(joint_names)
    return GraspModelResult(
        pads=list(pads), links=list(links), joint_names=tuple(joint_names),
        positions=np.zeros((0, 3)), frames=np.zeros((0, 3, 3)), G=np.zeros((6, 0)), J=np.zeros((0, m)),
        null_dim=0, V=np.zeros((0, 0)), tau_min=np.asarray(tau_min, float), tau_max=np.asarray(tau_max, float),
        graspable=False, controllable=False, reason=reason,
    )


# ---------------------------------------------------------------------- modeler
class GraspModeler:
    """Stateful grasp-model update: keeps each pad's last tangent so frames stay continuous.

    Parameters
    ----------
    kinematics : HandKinematics, optional
        Default: the gripper URDF of ``rsc_description``.
    rank_tolerance : float
        Relative singular-value threshold for rank(G) (see :func:`null_space_basis`).
    actuation_tolerance : float
        Relative threshold for the controllable part (see :func:`controllable_part`).
    min_separation : float
        [m] two contacts closer than this are the same point (refused).
    collinear_tolerance : float
        [m] three or more contacts whose RMS distance to their best-fit line is below
        this are collinear (refused: the moment about that line cannot be produced, no
        stable grasp). Two contacts are always on a line: the bidigital grasp of the
        paper, accepted (rank G = 5, the rotation about the contact line is left to
        torsional friction, which the hard-finger model ignores).
    """

    def __init__(
        self,
        kinematics: HandKinematics | None = None,
        rank_tolerance: float = 1e-9,
        actuation_tolerance: float = 1e-6,
        min_separation: float = 1e-3,
        collinear_tolerance: float = 1e-4,
    ) -> None:
        self.kin = kinematics if kinematics is not None else HandKinematics()
        self.rank_tolerance = float(rank_tolerance)
        self.actuation_tolerance = float(actuation_tolerance)
        self.min_separation = float(min_separation)
        self.collinear_tolerance = float(collinear_tolerance)
        self._last_t1: dict[str, np.ndarray] = {}
        self._last_key: tuple[str, ...] | None = None
        self._last_refs = np.zeros((0, 3))
        self._checked_links: tuple[str, ...] | None = None

    @property
    def joint_names(self) -> tuple[str, ...]:
        return self.kin.joint_names

    def reset(self) -> None:
        """Forget the tangents of previous updates."""
        self._last_t1.clear()
        self._last_key = None

    def refuse(self, reason: str, pads: Sequence[str] = (), links: Sequence[str] = ()) -> GraspModelResult:
        return degenerate_result(reason, self.kin.joint_names, self.kin.tau_min, self.kin.tau_max, pads, links)

    def geometry_problem(self, positions: np.ndarray) -> str:
        """Why these contact positions cannot be a grasp, or "" (positions validated)."""
        n = positions.shape[0]
        if n < 2:
            return f"{n} contact(s): a grasp needs at least 2 contacts"
        diff = positions[:, None, :] - positions[None, :, :]
        d2 = np.einsum("ijk,ijk->ij", diff, diff)
        np.fill_diagonal(d2, np.inf)
        flat = int(np.argmin(d2))
        if d2.flat[flat] < self.min_separation**2:
            a, b = divmod(flat, n)
            return (
                f"contacts {a} and {b} coincide ({np.sqrt(d2[a, b]) * 1e3:.3g} mm apart "
                f"< {self.min_separation * 1e3:.3g} mm)"
            )
        return ""

    def update(
        self,
        positions: np.ndarray,
        normals: np.ndarray,
        links: Sequence[str],
        q: np.ndarray | None,
        pads: Sequence[str] | None = None,
    ) -> GraspModelResult:
        """Grasp model of one contact set.

        Parameters
        ----------
        positions : array-like, shape (n, 3)
            [m] contact points, palm frame.
        normals : array-like, shape (n, 3)
            Unit normals into the object, palm frame.
        links : sequence of str, length n
            URDF link carrying each contact (e.g. ``"f1_distal"``).
        q : array-like, shape (m,), or None
            [rad] joint positions in ``joint_names`` order; None when unknown (then J is
            zero and the model is not controllable).
        pads : sequence of str, optional
            Pad names (keys of the tangent memory); default ``links``.

        Returns
        -------
        GraspModelResult
            A degenerate geometry (fewer than 2 contacts, coincident or collinear
            contacts, trivial N(G)) gives graspable = False and the reason.

        Raises
        ------
        ValueError
            Bad shapes, non-finite values, unit errors, unknown links.
        """
        t0 = time.perf_counter()
        p, nr = validate_contacts(positions, normals)
        n = p.shape[0]
        links = list(links)
        pads = list(pads) if pads is not None else links
        if len(links) != n or len(pads) != n:
            raise ValueError(f"{n} contacts but {len(links)} links and {len(pads)} pad names")
        if q is not None:
            q = np.asarray(q, dtype=float)
            if q.shape != (self.kin.m,):
                raise ValueError(f"joint positions: expected shape ({self.kin.m},), got {q.shape}")
            if not math.isfinite(q.sum()):
                raise ValueError(f"joint positions are not finite: {q.tolist()}")
        links_key = tuple(links)
        if links_key != self._checked_links:
            for link in links:
                self.kin.link_joint(link)  # ValueError for an unknown link
            self._checked_links = links_key
        problem = self.geometry_problem(p)
        if problem:
            out = self.refuse(problem, pads, links)
            out.compute_time_ms = (time.perf_counter() - t0) * 1e3
            return out

        key = tuple(pads)
        if key == self._last_key:
            refs = self._last_refs
        else:
            # The contact set changed: file the tangents of the previous one by pad, then
            # gather this set's references (NaN for pads never seen).
            if self._last_key is not None:
                self._last_t1.update(zip(self._last_key, self._last_refs, strict=True))
            nan3 = np.full(3, np.nan)
            refs = np.array([self._last_t1.get(pad, nan3) for pad in pads]).reshape(n, 3)
        R = contact_frames(nr, refs)
        self._last_key, self._last_refs = key, R[:, :, 1].copy()
        G = grasp_matrix(p, R)
        Q, rank, rms_line = centroid_row_space(G, self.rank_tolerance)
        if n >= 3 and rms_line < self.collinear_tolerance:
            out = self.refuse(
                f"the {n} contacts are collinear (RMS distance to one line {rms_line * 1e3:.3g} mm < "
                f"{self.collinear_tolerance * 1e3:.3g} mm): the moment about that line cannot be produced",
                pads, links,
            )
            out.compute_time_ms = (time.perf_counter() - t0) * 1e3
            return out
        null_dim = 3 * n - rank
        m = self.kin.m
        if q is not None:
            Jp = self.kin.point_jacobians(q, links, p, checked=True)  # (n, 3, m), palm axes
            J = np.matmul(R.transpose(0, 2, 1), Jp).reshape(3 * n, m)
        else:
            J = np.zeros((3 * n, m))
        reason = ""
        sigma = np.zeros(0)
        if null_dim == 0:
            graspable = False
            reason = "N(G) is trivial: no internal force exists for these contacts"
            V = np.zeros((3 * n, 0))
        else:
            graspable = True
            if q is None:
                V = np.zeros((3 * n, 0))
                reason = "no joint positions yet: J unknown, no internal force is controllable"
            else:
                V, sigma = controllable_basis(Q, J, self.actuation_tolerance)
                if V.shape[1] == 0:
                    reason = (
                        f"all {null_dim} internal-force directions lie in N(J^T): "
                        "none can be produced by the joints (regrasp)"
                    )
        controllable = graspable and V.shape[1] > 0
        return GraspModelResult(
            pads=pads, links=links, joint_names=self.kin.joint_names, positions=p, frames=R, G=G, J=J,
            null_dim=null_dim, V=V, tau_min=self.kin.tau_min, tau_max=self.kin.tau_max,
            graspable=graspable, controllable=controllable, reason=reason,
            compute_time_ms=(time.perf_counter() - t0) * 1e3, jacobian_singular_values=sigma,
            rank_tolerance=self.rank_tolerance,
        )
