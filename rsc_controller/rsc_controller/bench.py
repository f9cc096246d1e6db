"""``./rsc bench grasp``: grasp-model update and profile-QP solve times, four solver stacks.

ROS-free. For 2, 3, 4, 8 and 12 contacts on the RSC gripper (pads of a curled hand,
:func:`rsc_grasp_model.fixtures.all_pads_grasp`), the joints follow a seeded random walk
(2e-4 rad per cycle, the contact set unchanged), so each cycle has a new model and a
new QP close to the previous one, as in the running controller. Per cycle:

- ``update``: :meth:`GraspModeler.update` (contacts + q -> frames, G, J, controllable V).
- ``proxsuite_warm``: :meth:`ProfileQP.solve` with the same key (update + warm start).
- ``proxsuite_cold``: the same, re-initialized every cycle.
- ``osqp``: OSQP called directly (one setup, then update of the values + warm start).
- ``cvxpy_osqp``: the paper's stack, CVXPY building the problem every cycle, OSQP.

Every QP time is the whole call from (V, J, limits) to the profile, matrices included.
The same cycles are solved by every stack; the largest profile difference to
proxsuite is reported. All in one run; medians and p99 in milliseconds.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np

SIZES = (2, 3, 4, 8, 12)


@contextlib.contextmanager
def _quiet_stdout() -> Iterator[None]:
    """Silence C-level prints on fd 1 (OSQP 1.x prints "Polishing not needed" even when
    verbose is off); Python's own stdout is flushed first."""
    sys.stdout.flush()
    saved = os.dup(1)
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, 1)
        yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)
        os.close(devnull)


def _stats(ts: list[float]) -> tuple[float, float]:
    a = np.asarray(ts) * 1e3
    return float(np.median(a)), float(np.percentile(a, 99))


def _trajectory(kin: Any, n: int, cycles: int, seed: int) -> tuple[Any, list[tuple[np.ndarray, np.ndarray, np.ndarray]]]:
    from rsc_grasp_model import fixtures as fx

    g = fx.all_pads_grasp(kin, n)
    rng = np.random.default_rng(seed + n)
    q = g.q.copy()
    out = []
    for _ in range(cycles):
        q = np.clip(q + rng.normal(scale=2e-4, size=q.size), kin.q_min, kin.q_max)
        pos, nrm, _ = kin.pad_contacts(q, g.pads)
        out.append((q.copy(), pos, nrm))
    return g, out


class OsqpDirect:
    """The profile QP with OSQP's own API: setup once, then value updates + warm start."""

    def __init__(self, k: int, n_in: int, eps: float) -> None:
        import osqp
        import scipy.sparse as sp

        self._osqp = osqp
        self.k, self.n_in, self.eps = k, n_in, eps
        self.P_pattern = sp.csc_matrix(np.triu(np.ones((k, k))))
        self.P_rows, self.P_cols = self._order(self.P_pattern)
        self.A_pattern = sp.csc_matrix(np.ones((n_in, k)))
        self.A_rows, self.A_cols = self._order(self.A_pattern)
        self.prob: Any = None

    @staticmethod
    def _order(M: Any) -> tuple[np.ndarray, np.ndarray]:
        rows = M.indices.copy()
        cols = np.repeat(np.arange(M.shape[1]), np.diff(M.indptr))
        return rows, cols

    def solve(self, H: np.ndarray, g: np.ndarray, C: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, int, str]:
        import scipy.sparse as sp

        Px = H[self.P_rows, self.P_cols]
        Ax = C[self.A_rows, self.A_cols]
        hi = np.minimum(hi, 1e30)
        if self.prob is None:
            P = sp.csc_matrix((Px, self.P_pattern.indices, self.P_pattern.indptr), shape=(self.k, self.k))
            A = sp.csc_matrix((Ax, self.A_pattern.indices, self.A_pattern.indptr), shape=(self.n_in, self.k))
            self.prob = self._osqp.OSQP()
            self.prob.setup(P, g, A, lo, hi, eps_abs=self.eps, eps_rel=self.eps, verbose=False, warm_starting=True,
                            polishing=True, max_iter=100000)
        else:
            self.prob.update(Px=Px, Ax=Ax, q=g, l=lo, u=hi)
        res = self.prob.solve(raise_error=False)
        return np.asarray(res.x), int(res.info.iter), str(res.info.status)


def cvxpy_osqp(V: np.ndarray, J: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, str]:
    """The paper's stack: CVXPY builds the problem (over lambda, f0 = V lambda), OSQP solves."""
    import cvxpy as cp

    n = V.shape[0] // 3
    lam = cp.Variable(V.shape[1])
    f = V @ lam
    fn = f[0::3]
    ft = cp.hstack([f[1::3], f[2::3]])
    objective = cp.sum(fn) - cp.sum_squares(ft) - cp.sum_squares(fn - cp.sum(fn) / n) / n
    tau = J.T @ f
    prob = cp.Problem(cp.Maximize(objective), [tau >= lo, tau <= hi, fn >= 0])
    prob.solve(solver=cp.OSQP)
    return (np.asarray(lam.value) if lam.value is not None else np.full(V.shape[1], np.nan)), str(prob.status)


def _normalize(f: np.ndarray) -> np.ndarray:
    nrm = float(np.linalg.norm(f))
    return f / nrm if nrm > 0 else f


def stage_profile(kin: Any, n: int, reps: int) -> dict[str, float]:
    """Median [us] of each stage of one update and one warm QP solve (12 contacts: where the time goes)."""
    from rsc_controller.qp import ProfileQP, _full_column_rank, qp_matrices, validate_problem
    from rsc_grasp_model import fixtures as fx
    from rsc_grasp_model.contacts import contact_frames, grasp_matrix, validate_contacts
    from rsc_grasp_model.model import GraspModeler
    from rsc_grasp_model.subspaces import centroid_row_space, controllable_basis

    g = fx.all_pads_grasp(kin, n)
    gm = GraspModeler(kin)
    r = gm.update(g.positions, g.normals, g.pads, g.q)
    refs = r.frames[:, :, 1].copy()
    Q, _, _ = centroid_row_space(r.G)
    H, gg, C, lo, hi = qp_matrices(r.V, r.J, r.tau_min, r.tau_max)
    qp = ProfileQP()
    qp.solve(r.V, r.J, r.tau_min, r.tau_max, key=1)
    stages = {
        "update_total": lambda: gm.update(g.positions, g.normals, g.pads, g.q),
        "update.validate": lambda: validate_contacts(g.positions, g.normals),
        "update.geometry_checks": lambda: gm.geometry_problem(g.positions),
        "update.contact_frames": lambda: contact_frames(g.normals, refs),
        "update.grasp_matrix": lambda: grasp_matrix(g.positions, r.frames),
        "update.row_space(3x3 eig)": lambda: centroid_row_space(r.G),
        "update.jacobian(pinocchio+numpy)": lambda: kin.point_jacobians(g.q, g.pads, g.positions, checked=True),
        "update.controllable_basis(14x14 eig)": lambda: controllable_basis(Q, r.J),
        "qp_total_warm": lambda: qp.solve(r.V, r.J, r.tau_min, r.tau_max, key=1),
        "qp.validate": lambda: validate_problem(r.V, r.J, r.tau_min, r.tau_max),
        "qp.matrices": lambda: qp_matrices(r.V, r.J, r.tau_min, r.tau_max),
        "qp.rank_check": lambda: _full_column_rank(C[: r.J.shape[1]], 1e-7),
    }
    pq = qp._qps[(r.V.shape[1], 0, C.shape[0])]
    x, z = np.array(pq.results.x), np.array(pq.results.z)

    def proxsuite_only() -> None:
        pq.update(H=H, g=gg, C=C, l=lo, u=hi, update_preconditioner=False)
        pq.solve(x, None, z)

    stages["qp.proxsuite_update+solve"] = proxsuite_only
    out: dict[str, float] = {}
    for name, fn in stages.items():
        ts = []
        for _ in range(reps):
            t0 = time.perf_counter()
            fn()
            ts.append(time.perf_counter() - t0)
        out[name] = float(np.median(ts) * 1e6)
    return out


def _run_osqp(
    direct: OsqpDirect,
    models: list[Any],
    ref_f0: list[np.ndarray],
    times: dict[str, list[float]],
    iters: dict[str, list[int]],
    diff: dict[str, float],
    cvxpy_solves: int,
) -> str:
    """OSQP direct, then CVXPY + OSQP, on the same cycles; "" or what went wrong."""
    from rsc_controller.qp import qp_matrices

    for i, r in enumerate(models):
        t0 = time.perf_counter()
        H, gg, C, lo, hi = qp_matrices(r.V, r.J, r.tau_min, r.tau_max)
        lam, it, status = direct.solve(H, gg, C, lo, hi)
        f0 = _normalize(r.V @ lam)
        times["osqp"].append(time.perf_counter() - t0)
        iters["osqp"].append(it)
        if status != "solved":
            return f"OSQP status {status}"
        diff["osqp"] = max(diff["osqp"], float(np.abs(f0 - ref_f0[i]).max()))
    for i, r in enumerate(models[:cvxpy_solves]):
        t0 = time.perf_counter()
        lam, status = cvxpy_osqp(r.V, r.J, r.tau_min, r.tau_max)
        f0 = _normalize(r.V @ lam)
        times["cvxpy_osqp"].append(time.perf_counter() - t0)
        if status != "optimal":
            return f"CVXPY status {status}"
        diff["cvxpy_osqp"] = max(diff["cvxpy_osqp"], float(np.abs(f0 - ref_f0[i]).max()))
    return ""


def run(
    solves: int, seed: int, cvxpy_solves: int, eps_osqp: float, progress: bool = True, stage_reps: int = 2000
) -> dict[str, Any]:
    from rsc_controller.qp import ProfileQP, QPStatus
    from rsc_description.kinematics import HandKinematics
    from rsc_grasp_model.model import GraspModeler

    kin = HandKinematics()
    results: dict[str, Any] = {}
    warmup = 20
    for n in SIZES:
        g, traj = _trajectory(kin, n, solves + warmup, seed)
        gm = GraspModeler(kin)
        models = []
        t_upd = []
        for i, (q, pos, nrm) in enumerate(traj):
            t0 = time.perf_counter()
            r = gm.update(pos, nrm, g.pads, q)
            dt = time.perf_counter() - t0
            if i >= warmup:
                t_upd.append(dt)
                models.append(r)
        k = models[0].k
        if not all(m.controllable and m.k == k for m in models):
            raise RuntimeError(f"{n} contacts: the benchmark grasp lost controllability or changed k")
        times: dict[str, list[float]] = {s: [] for s in ("proxsuite_warm", "proxsuite_cold", "osqp", "cvxpy_osqp")}
        solver_only: dict[str, list[float]] = {"proxsuite_warm": [], "proxsuite_cold": []}
        iters: dict[str, list[int]] = {"proxsuite_warm": [], "proxsuite_cold": [], "osqp": []}
        diff: dict[str, float] = {"proxsuite_cold": 0.0, "osqp": 0.0, "cvxpy_osqp": 0.0}
        ref_f0: list[np.ndarray] = []
        warm = ProfileQP()
        for r in models:
            t0 = time.perf_counter()
            res = warm.solve(r.V, r.J, r.tau_min, r.tau_max, key=1)
            times["proxsuite_warm"].append(time.perf_counter() - t0)
            solver_only["proxsuite_warm"].append(res.solver_time_ms * 1e-3)
            if res.status != QPStatus.SOLVED:
                raise RuntimeError(f"{n} contacts: proxsuite status {res.status.name}: {res.message}")
            iters["proxsuite_warm"].append(res.iterations)
            ref_f0.append(res.f0)
        cold = ProfileQP()
        for i, r in enumerate(models):
            t0 = time.perf_counter()
            res = cold.solve(r.V, r.J, r.tau_min, r.tau_max, warm=False)
            times["proxsuite_cold"].append(time.perf_counter() - t0)
            solver_only["proxsuite_cold"].append(res.solver_time_ms * 1e-3)
            iters["proxsuite_cold"].append(res.iterations)
            diff["proxsuite_cold"] = max(diff["proxsuite_cold"], float(np.abs(res.f0 - ref_f0[i]).max()))
        direct = OsqpDirect(k, models[0].J.shape[1] + n, eps_osqp)
        with _quiet_stdout():
                problem = _run_osqp(direct, models, ref_f0, times, iters, diff, cvxpy_solves)
        if problem:
            raise RuntimeError(f"{n} contacts: {problem}")
        med = {s: _stats(v)[0] for s, v in times.items()}
        p99 = {s: _stats(v)[1] for s, v in times.items()}
        upd_med, upd_p99 = _stats(t_upd)
        results[str(n)] = {
            "n_contacts": n,
            "null_space_dim": int(models[0].null_dim),
            "controllable_dim": k,
            "update_ms_median": upd_med,
            "update_ms_p99": upd_p99,
            "qp_ms_median": med,
            "qp_ms_p99": p99,
            # The proxsuite calls alone (update + solve, or init + solve), without building H, g, C.
            "qp_solver_only_ms_median": {s: _stats(v)[0] for s, v in solver_only.items()},
            "solves": {s: len(v) for s, v in times.items()} | {"update": len(t_upd)},
            "iterations_mean": {s: float(np.mean(v)) for s, v in iters.items()},
            "max_profile_difference_to_proxsuite_warm": diff,
            "speedup_vs_cvxpy_osqp": med["cvxpy_osqp"] / med["proxsuite_warm"],
            "speedup_vs_osqp": med["osqp"] / med["proxsuite_warm"],
            "speedup_warm_vs_cold": med["proxsuite_cold"] / med["proxsuite_warm"],
        }
        if progress:
            print(f"[bench grasp] {n} contacts done", file=sys.stderr, flush=True)
    r12 = results["12"]
    targets = {
        "update_ms_median_12<=0.1": {"value": r12["update_ms_median"], "met": r12["update_ms_median"] <= 0.1},
        "proxsuite_warm_ms_median_12<=0.05": {
            "value": r12["qp_ms_median"]["proxsuite_warm"], "met": r12["qp_ms_median"]["proxsuite_warm"] <= 0.05
        },
        "speedup_vs_cvxpy_osqp_12>=50": {"value": r12["speedup_vs_cvxpy_osqp"], "met": r12["speedup_vs_cvxpy_osqp"] >= 50},
    }
    return {
        "benchmark": "grasp",
        "machine": {"platform": platform.platform(), "python": platform.python_version(), "cpus": os.cpu_count(),
                    "loadavg": list(os.getloadavg())},
        "config": {"solves": solves, "cvxpy_solves": cvxpy_solves, "seed": seed, "sizes": list(SIZES),
                   "proxsuite_eps_abs": ProfileQP().eps_abs, "osqp_eps": eps_osqp,
                   "cvxpy_osqp": "CVXPY defaults for OSQP", "joint_walk_rad": 2e-4},
        "results": results,
        "targets": targets,
        "stages_us_12_contacts": stage_profile(kin, 12, stage_reps),
    }


def table(report: dict[str, Any]) -> str:
    rows = [
        f"{'n':>3} {'k':>3} {'update ms':>16} {'prox warm':>16} {'prox cold':>16} {'osqp':>16} {'cvxpy+osqp':>16} "
        f"{'x cvxpy':>8} {'x osqp':>7}",
        f"{'':>7} {'median / p99':>16} {'median / p99':>16} {'median / p99':>16} {'median / p99':>16} {'median / p99':>16}",
    ]
    for n, r in report["results"].items():
        cells = [f"{r['update_ms_median']:.4f}/{r['update_ms_p99']:.4f}"]
        for s in ("proxsuite_warm", "proxsuite_cold", "osqp", "cvxpy_osqp"):
            cells.append(f"{r['qp_ms_median'][s]:.4f}/{r['qp_ms_p99'][s]:.3f}")
        rows.append(
            f"{n:>3} {r['controllable_dim']:>3} " + " ".join(f"{c:>16}" for c in cells)
            + f" {r['speedup_vs_cvxpy_osqp']:>8.0f} {r['speedup_vs_osqp']:>7.1f}"
        )
    rows.append("targets (12 contacts): " + ", ".join(
        f"{k}: {v['value']:.4g} {'met' if v['met'] else 'MISSED'}" for k, v in report["targets"].items()))
    rows.append("where the time goes at 12 contacts [us, median]: " + ", ".join(
        f"{k} {v:.1f}" for k, v in report["stages_us_12_contacts"].items()))
    return "\n".join(rows)


def main(argv: list[str] | None = None) -> int:
    """Grasp-model update and internal-force QP times: proxsuite warm/cold, OSQP, CVXPY+OSQP."""
    ap = argparse.ArgumentParser(prog="rsc bench grasp", description=main.__doc__)
    ap.add_argument("--json", type=Path, help="write the report here")
    ap.add_argument("--solves", type=int, default=2000, help="cycles per size for update/proxsuite/OSQP (>= 1000)")
    ap.add_argument("--cvxpy-solves", type=int, default=1000, help="cycles per size for CVXPY+OSQP (>= 1000)")
    ap.add_argument("--osqp-eps", type=float, default=1e-6, help="OSQP eps_abs = eps_rel for the direct call")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)
    if args.solves < 1000 or args.cvxpy_solves < 1000:
        print("rsc bench grasp: --solves and --cvxpy-solves must be >= 1000", file=sys.stderr)
        return 2
    if args.cvxpy_solves > args.solves:
        print("rsc bench grasp: --cvxpy-solves cannot exceed --solves", file=sys.stderr)
        return 2
    report = run(args.solves, args.seed, args.cvxpy_solves, args.osqp_eps)
    print(table(report))
    if args.json is not None:
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(report, indent=2) + "\n")
        print(f"wrote {args.json}")
    return 0
