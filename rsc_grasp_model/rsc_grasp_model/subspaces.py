"""Subspaces of the grasp model (ROS-free): N(G) and its controllable part.

Two equivalent routes. The reference one: :func:`null_space_basis` (SVD of G) then
:func:`controllable_part` (SVD of J^T V, keep the right singular vectors with
non-negligible singular values). The one :class:`rsc_grasp_model.model.GraspModeler`
runs, cheaper: :func:`centroid_row_space` (G G^T is block diagonal about the centroid: a
3 x 3 eigenproblem gives the row space Q) then :func:`controllable_basis` (range of
(I - Q Q^T) J, an m x m eigenproblem). The tests check that both give the same subspace.
"""

from __future__ import annotations

import numpy as np

try:  # scipy is pinned in requirements.lock (cvxpy and osqp need it); numpy is the fallback.
    from scipy.linalg import lapack as _lapack
except ImportError:  # pragma: no cover
    _lapack = None

#: Smallest relative eigenvalue threshold usable on a Gram matrix (see centroid_row_space).
_GRAM_FLOOR = 1e-13
#: Below this ratio of kept eigenvalues the controllable basis is re-orthonormalized.
_CLEANUP_RATIO = 1e-4


def _eigh(S: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Eigen-decomposition of a small symmetric matrix, ascending (LAPACK dsyevd directly:
    numpy's wrapper costs more than the decomposition at these sizes)."""
    if _lapack is not None:
        w, v, info = _lapack.dsyevd(S)
        if info == 0:
            return w, v
    return np.linalg.eigh(S)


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
