"""Internal-force profile QP (ROS-free), solved with proxsuite.

The paper's program (DESIGN.md), over lambda in R^k with f0 = V lambda (so G f0 = 0 by
construction):

    maximize   sum_i f_n,i - sum_i ||f_t,i||^2 - (1/n) sum_i (f_n,i - mean f_n)^2
    s.t.       tau_min <= J^T f0 <= tau_max,     f_n,i >= 0.

As a proxsuite problem (minimize 1/2 x^T H x + g^T x, l <= C x <= u):

    A_n = rows 3i of V (normal parts, n x k), A_t = rows 3i+1, 3i+2 (tangential, 2n x k)
    H = 2 (A_t^T A_t + (1/n) A_n^T (I - 11^T / n) A_n),     g = -A_n^T 1
    C = [J^T V ; A_n],  l = [tau_min ; 0],  u = [tau_max ; +inf].

The objective is linear along directions with uniform normals and no tangential part,
so the torque box sets the scale; when J^T V does not have full column rank the box
does not bound lambda and the problem is reported DEGENERATE instead of being solved
(the grasp model removes those directions). The returned profile is normalized to unit
Euclidean norm, ||f0*||_2 = 1 (so alpha [N] is the 2-norm of the increment
Delta f0 = alpha f0*).

One dense ``proxsuite.proxqp.dense.QP`` per problem size (k, n_in), initialized when
the contact set (``key``) or the size changes; otherwise ``update`` + warm start from
the previous solution (primal mapped through the new basis: lambda0 = V^T f_prev,
constraint multipliers reused row by row).
"""

from __future__ import annotations

import math
import time
from collections.abc import Hashable
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np
import proxsuite

try:  # pinned in requirements.lock (cvxpy and osqp need it); numpy is the fallback.
    from scipy.linalg import lapack as _lapack
except ImportError:  # pragma: no cover
    _lapack = None

_PQ = proxsuite.proxqp
_SOLVED = (_PQ.QPSolverOutput.PROXQP_SOLVED, _PQ.QPSolverOutput.PROXQP_SOLVED_CLOSEST_PRIMAL_FEASIBLE)


class QPStatus(IntEnum):
    """Same values as the QP_* constants of rsc_msgs/ControllerStatus."""

    NOT_RUN = 0
    SOLVED = 1
    INFEASIBLE = 2
    DEGENERATE = 3
    MAX_ITER = 4


@dataclass
class ProfileResult:
    """Outcome of one profile solve.

    Attributes
    ----------
    status : QPStatus
    f0 : ndarray, shape (3n,)
        Normalized profile (||f0||_2 = 1), contact frames; zeros unless SOLVED.
    f0_raw : ndarray, shape (3n,)
        The QP optimum before normalization [N] (its scale is set by the torque box).
    lam : ndarray, shape (k,)
        Optimal coefficients (f0_raw = V lam).
    objective : float
        Value of the paper's objective (maximized) at f0_raw.
    iterations : int
    solve_time_ms : float
        [ms] wall time of the whole call (matrices, update, solve, normalization).
    solver_time_ms : float
        [ms] of that, the proxsuite calls alone (init or update, then solve).
    primal_residual, dual_residual : float
        proxsuite's KKT residuals (infinity norms, unscaled).
    message : str
        Why it is not SOLVED ("" when it is).
    """

    status: QPStatus
    f0: np.ndarray
    f0_raw: np.ndarray
    lam: np.ndarray
    objective: float = float("nan")
    iterations: int = 0
    solve_time_ms: float = 0.0
    solver_time_ms: float = 0.0
    primal_residual: float = float("nan")
    dual_residual: float = float("nan")
    message: str = ""
    z: np.ndarray = field(default_factory=lambda: np.zeros(0))


def qp_matrices(
    V: np.ndarray, J: np.ndarray, tau_min: np.ndarray, tau_max: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """The profile QP in proxsuite form.

    Parameters
    ----------
    V : ndarray, shape (3n, k)
        Basis of the (controllable) internal-force subspace, contact frames.
    J : ndarray, shape (3n, m)
        Hand Jacobian [m/rad].
    tau_min, tau_max : ndarray, shape (m,)
        [N m] torque box on J^T f0.

    Returns
    -------
    H (k, k), g (k,), C (m + n, k), l (m + n,), u (m + n,)
    """
    n3, k = V.shape
    n = n3 // 3
    Vr = V.reshape(n, 3, k)
    An = Vr[:, 0, :]
    At = Vr[:, 1:, :].reshape(2 * n, k)
    g = -An.sum(axis=0)
    Anc = An + g / n  # centred normal rows
    H = 2.0 * (At.T @ At + (Anc.T @ Anc) / n)
    m = J.shape[1]
    C = np.empty((m + n, k))
    C[:m] = J.T @ V
    C[m:] = An
    lo = np.empty(m + n)
    lo[:m] = tau_min
    lo[m:] = 0.0
    hi = np.empty(m + n)
    hi[:m] = tau_max
    hi[m:] = np.inf
    return H, g, C, lo, hi


def profile_objective(f0: np.ndarray) -> float:
    """The paper's objective (to maximize) at a force vector f0, shape (3n,)."""
    f = np.asarray(f0, dtype=float).reshape(-1, 3)
    fn = f[:, 0]
    n = fn.size
    return float(fn.sum() - np.sum(f[:, 1:] ** 2) - np.sum((fn - fn.mean()) ** 2) / n)


def validate_problem(V: np.ndarray, J: np.ndarray, tau_min: np.ndarray, tau_max: np.ndarray) -> None:
    """Raise ValueError naming the bad shape or value."""
    if V.ndim != 2 or V.shape[0] % 3 != 0 or V.shape[0] == 0:
        raise ValueError(f"V: expected shape (3n, k) with n >= 1, got {V.shape}")
    if J.ndim != 2 or J.shape[0] != V.shape[0]:
        raise ValueError(f"J: expected shape ({V.shape[0]}, m) like V's rows, got {J.shape}")
    m = J.shape[1]
    if m == 0:
        raise ValueError("J: expected at least one joint column, got shape (3n, 0)")
    if tau_min.shape != (m,) or tau_max.shape != (m,):
        raise ValueError(f"tau_min {tau_min.shape} / tau_max {tau_max.shape}: expected shape ({m},)")
    # One reduction for the common case; the details only when something is wrong.
    if not math.isfinite(V.sum() + J.sum() + tau_min.sum() + tau_max.sum()):
        for what, arr in (("V", V), ("J", J), ("tau_min", tau_min), ("tau_max", tau_max)):
            if not np.isfinite(arr).all():
                raise ValueError(f"{what} has non-finite entries")
    if tau_min.max() > 0.0 or tau_max.min() < 0.0:
        raise ValueError("torque box must contain 0 (tau_min <= 0 <= tau_max) so that f0 = 0 is feasible")


def _full_column_rank(M: np.ndarray, tol: float) -> bool:
    """Cholesky of M^T M succeeds with diag ratio above ``tol`` (LAPACK directly when scipy is there)."""
    S = M.T @ M
    if _lapack is not None:
        c, info = _lapack.dpotrf(S, lower=1)
        if info != 0:
            return False
        d = np.diagonal(c)
    else:
        try:
            d = np.diagonal(np.linalg.cholesky(S))
        except np.linalg.LinAlgError:
            return False
    return bool(d.min() > tol * d.max())


class ProfileQP:
    """Warm-started proxsuite solver of the profile QP.

    Parameters
    ----------
    eps_abs : float
        proxsuite absolute KKT tolerance.
    max_iter : int
    rank_tolerance : float
        J^T V counts as rank deficient when the ratio of the extreme diagonal entries
        of the Cholesky factor of (J^T V)^T (J^T V) is below this.
    zero_tolerance : float
        [N] a profile with ||f0_raw||_2 below this is "zero" (DEGENERATE).
    eps_primal_inf : float
        proxsuite's primal infeasibility threshold (see the note in ``_qp``).
    """

    def __init__(
        self,
        eps_abs: float = 1e-9,
        max_iter: int = 1000,
        rank_tolerance: float = 1e-7,
        zero_tolerance: float = 1e-9,
        eps_primal_inf: float = 1e-12,
    ) -> None:
        self.eps_primal_inf = float(eps_primal_inf)
        self.eps_abs = float(eps_abs)
        self.max_iter = int(max_iter)
        self.rank_tolerance = float(rank_tolerance)
        self.zero_tolerance = float(zero_tolerance)
        self._qps: dict[tuple[int, int, int], _PQ.dense.QP] = {}
        self._key: Hashable = None
        self._shape: tuple[int, int, int] | None = None
        self._f_prev: np.ndarray | None = None
        self._z_prev: np.ndarray | None = None
        self.inits = 0
        self.warm_retries = 0

    def _cold(self, qp: _PQ.dense.QP, H, g, C, lo, hi) -> None:
        qp.settings.initial_guess = _PQ.InitialGuess.NO_INITIAL_GUESS
        qp.init(H, g, None, None, C, lo, hi)
        qp.solve()
        self.inits += 1

    def reset(self) -> None:
        """Forget the warm start (next solve initializes)."""
        self._key = None
        self._shape = None
        self._f_prev = None
        self._z_prev = None

    def _qp(self, shape: tuple[int, int, int]) -> _PQ.dense.QP:
        qp = self._qps.get(shape)
        if qp is None:
            k, _, n_in = shape
            qp = _PQ.dense.QP(k, 0, n_in)
            qp.settings.eps_abs = self.eps_abs
            qp.settings.eps_rel = 0.0
            qp.settings.max_iter = self.max_iter
            # The box contains 0, so lambda = 0 is feasible by construction: a primal
            # infeasibility verdict can only be wrong. proxsuite's default threshold
            # (1e-4) gives that wrong verdict on the near-LP case (two contacts: k = 1,
            # H ~ 0) in ~1 of 13 cold solves of models recorded from the simulator; at
            # 1e-12 it never did there, and the solutions equal the closed form to 1e-6
            # (test_two_contact_lp_*).
            qp.settings.eps_primal_inf = self.eps_primal_inf
            qp.settings.verbose = False
            self._qps[shape] = qp
        return qp

    def solve(
        self,
        V: np.ndarray,
        J: np.ndarray,
        tau_min: np.ndarray,
        tau_max: np.ndarray,
        key: Hashable = None,
        warm: bool = True,
    ) -> ProfileResult:
        """Solve the profile QP.

        Parameters
        ----------
        V : array-like, shape (3n, k)
            Orthonormal basis of the controllable internal-force subspace.
        J : array-like, shape (3n, m)
            Hand Jacobian [m/rad].
        tau_min, tau_max : array-like, shape (m,)
            [N m] torque box (must contain 0).
        key : hashable
            Identity of the contact set (e.g. the grasp model's contact_set_version);
            a new key re-initializes the solver, the same key warm-starts it.
        warm : bool
            False forces a cold start (benchmarks).

        Returns
        -------
        ProfileResult
        """
        t0 = time.perf_counter()
        V = np.asarray(V, dtype=float)
        J = np.asarray(J, dtype=float)
        tau_min = np.asarray(tau_min, dtype=float)
        tau_max = np.asarray(tau_max, dtype=float)
        validate_problem(V, J, tau_min, tau_max)
        n3, k = V.shape
        n = n3 // 3
        if k == 0:
            return self._fail(QPStatus.DEGENERATE, n3, 0, t0, "no controllable internal-force direction (k = 0)")
        H, g, C, lo, hi = qp_matrices(V, J, tau_min, tau_max)
        m = J.shape[1]
        bounded = _full_column_rank(C[:m], self.rank_tolerance)
        if not bounded:
            return self._fail(
                QPStatus.DEGENERATE, n3, k, t0,
                "J^T V is rank deficient: the torque box does not bound the profile (remove N(G) ∩ N(J^T) first)",
            )
        shape = (k, 0, m + n)
        qp = self._qp(shape)
        fresh = (not warm) or key != self._key or shape != self._shape or self._f_prev is None
        t_s = time.perf_counter()
        if fresh:
            self._cold(qp, H, g, C, lo, hi)
        else:
            qp.settings.initial_guess = _PQ.InitialGuess.WARM_START
            x0 = V.T @ self._f_prev
            qp.update(H=H, g=g, C=C, l=lo, u=hi, update_preconditioner=False)
            qp.solve(x0, None, self._z_prev)
            if qp.results.info.status not in _SOLVED:
                # A warm start from the previous geometry (and its stale preconditioner)
                # can stall or mislead the solver; the problem itself is always feasible.
                self.warm_retries += 1
                self._cold(qp, H, g, C, lo, hi)
        solver_ms = (time.perf_counter() - t_s) * 1e3
        res = qp.results
        info = res.info
        st = info.status
        lam = np.array(res.x)
        if st in _SOLVED:
            status, msg = QPStatus.SOLVED, ""
        elif st == _PQ.QPSolverOutput.PROXQP_PRIMAL_INFEASIBLE:
            status, msg = QPStatus.INFEASIBLE, "proxsuite: primal infeasible"
        elif st == _PQ.QPSolverOutput.PROXQP_DUAL_INFEASIBLE:
            status, msg = QPStatus.DEGENERATE, "proxsuite: dual infeasible (objective unbounded)"
        elif st == _PQ.QPSolverOutput.PROXQP_MAX_ITER_REACHED:
            status, msg = QPStatus.MAX_ITER, f"proxsuite: {self.max_iter} iterations reached"
        else:
            status, msg = QPStatus.NOT_RUN, f"proxsuite status {st}"
        f_raw = V @ lam
        norm = float(np.sqrt(f_raw @ f_raw))
        if status == QPStatus.SOLVED and norm < self.zero_tolerance:
            status, msg = QPStatus.DEGENERATE, "zero profile: no internal force raises the normal loads"
        if status == QPStatus.SOLVED:
            self._key, self._shape = key, shape
            self._f_prev, self._z_prev = f_raw, np.array(res.z)
            f0 = f_raw / norm
        else:
            # Do not warm-start from a failed solve.
            self._key = None
            f0 = np.zeros(n3)
        return ProfileResult(
            # The paper's objective is minus the proxsuite one.
            status=status, f0=f0, f0_raw=f_raw, lam=lam, objective=-float(0.5 * lam @ H @ lam + g @ lam),
            iterations=int(info.iter), solve_time_ms=(time.perf_counter() - t0) * 1e3, solver_time_ms=solver_ms,
            primal_residual=float(info.pri_res), dual_residual=float(info.dua_res), message=msg, z=np.array(res.z),
        )

    def _fail(self, status: QPStatus, n3: int, k: int, t0: float, msg: str) -> ProfileResult:
        self._key = None
        return ProfileResult(
            status=status, f0=np.zeros(n3), f0_raw=np.zeros(n3), lam=np.zeros(k),
            solve_time_ms=(time.perf_counter() - t0) * 1e3, message=msg,
        )
