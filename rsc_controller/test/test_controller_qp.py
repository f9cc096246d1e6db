"""Profile QP: paper cases, KKT residuals, warm start, equality with CVXPY + Clarabel."""

from __future__ import annotations

from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rsc_controller.qp import ProfileQP, QPStatus, profile_objective, qp_matrices
from rsc_description.kinematics import HandKinematics
from rsc_grasp_model import fixtures as fx
from rsc_grasp_model.contacts import contact_frames, grasp_matrix
from rsc_grasp_model.model import GraspModeler, GraspModelResult
from rsc_grasp_model.subspaces import null_space_basis

KIN = HandKinematics()


def hand_model(grasp: fx.HandGrasp) -> GraspModelResult:
    return GraspModeler(KIN).update(grasp.positions, grasp.normals, grasp.pads, grasp.q)


def cylinder_problem(angles=fx.PAPER_THREE_FINGER_ANGLES, seed: int = 0):
    p, nr = fx.cylinder_grasp(angles)
    R = contact_frames(nr)
    G = grasp_matrix(p, R)
    V, _ = null_space_basis(G)
    n = len(angles)
    J = fx.synthetic_jacobian(n, seed=seed)
    return R, G, V, J, -np.ones(3 * n), np.ones(3 * n)


def kkt_residuals(V, J, lo_tau, hi_tau, lam, z) -> tuple[float, float, float]:
    """(stationarity, primal violation, complementarity) of the proxsuite form."""
    H, g, C, lo, hi = qp_matrices(V, J, lo_tau, hi_tau)
    Cx = C @ lam
    stat = float(np.max(np.abs(H @ lam + g + C.T @ z)))
    prim = float(max(np.max(lo - Cx), np.max(Cx - hi), 0.0))
    # z > 0 only on active upper bounds, z < 0 only on active lower bounds.
    up = np.where(np.isfinite(hi), hi - Cx, 0.0)
    comp = float(np.max(np.abs(np.maximum(z, 0.0) * up) + np.abs(np.minimum(z, 0.0) * (Cx - lo))))
    return stat, prim, comp


def cvxpy_reference(G, J, lo_tau, hi_tau, exclude: np.ndarray | None = None) -> np.ndarray:
    """The paper's QP written over f directly (G f = 0 as a constraint), Clarabel."""
    n3 = G.shape[1]
    n = n3 // 3
    f = cp.Variable(n3)
    fn = f[0::3]
    ft = cp.hstack([f[1::3], f[2::3]])
    obj = cp.sum(fn) - cp.sum_squares(ft) - cp.sum_squares(fn - cp.sum(fn) / n) / n
    cons = [G @ f == 0, J.T @ f >= lo_tau, J.T @ f <= hi_tau, fn >= 0]
    if exclude is not None and exclude.shape[1]:
        cons.append(exclude.T @ f == 0)
    prob = cp.Problem(cp.Maximize(obj), cons)
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)
    assert prob.status == cp.OPTIMAL
    return np.asarray(f.value)


def test_antipodal_squeezes() -> None:
    r = hand_model(fx.antipodal_grasp(KIN))
    res = ProfileQP().solve(r.V, r.J, r.tau_min, r.tau_max, key=1)
    assert res.status == QPStatus.SOLVED, res.message
    f = res.f0.reshape(-1, 3)
    assert np.all(f[:, 0] > 0.0)  # both normals push into the object
    assert np.linalg.norm(res.f0) == pytest.approx(1.0)
    np.testing.assert_allclose(r.G @ res.f0, 0.0, atol=1e-12)
    # The torque box set the scale: some joint is at its limit.
    tau = r.J.T @ res.f0_raw
    assert np.max(np.maximum(tau / r.tau_max, tau / r.tau_min)) == pytest.approx(1.0, abs=1e-6)


def test_paper_asymmetric_three_finger_cylinder() -> None:
    R, G, V, J, lo, hi = cylinder_problem()
    res = ProfileQP().solve(V, J, lo, hi, key=1)
    assert res.status == QPStatus.SOLVED, res.message
    f = res.f0.reshape(3, 3)
    np.testing.assert_allclose(G @ res.f0, 0.0, atol=1e-9)
    assert np.all(f[:, 0] > 0.0)
    # Tangential effort is small: the profile is almost purely normal.
    assert np.sum(np.abs(f[:, 1:])) < 0.15 * np.sum(f[:, 0])
    # The paper's intuition: finger 2, alone on its side, balances fingers 1 and 3.
    normal_forces = f[:, 0, None] * R[:, :, 0]
    assert f[1, 0] > f[0, 0] and f[1, 0] > f[2, 0]
    balance = normal_forces[0] + normal_forces[2]
    cos = float(normal_forces[1] @ balance) / (np.linalg.norm(normal_forces[1]) * np.linalg.norm(balance))
    assert cos < -0.99
    assert np.linalg.norm(normal_forces[1]) == pytest.approx(np.linalg.norm(balance), rel=0.1)


def test_hand_asymmetric_three_finger_grasp() -> None:
    r = hand_model(fx.asymmetric_three_finger_grasp(KIN))
    res = ProfileQP().solve(r.V, r.J, r.tau_min, r.tau_max, key=1)
    assert res.status == QPStatus.SOLVED, res.message
    np.testing.assert_allclose(r.G @ res.f0, 0.0, atol=1e-9)
    assert np.all(res.f0[0::3] > 0.0)


def test_four_finger_spatial_profile() -> None:
    r = hand_model(fx.four_finger_grasp(KIN))
    res = ProfileQP().solve(r.V, r.J, r.tau_min, r.tau_max, key=1)
    assert res.status == QPStatus.SOLVED, res.message
    np.testing.assert_allclose(r.G @ res.f0, 0.0, atol=1e-9)
    assert np.all(res.f0[0::3] > 0.0)
    tau = r.J.T @ res.f0_raw
    assert np.all(tau <= r.tau_max + 1e-7) and np.all(tau >= r.tau_min - 1e-7)


@pytest.mark.parametrize(
    "case",
    ["cylinder", "cylinder_b", "antipodal", "hand_three", "four_finger", "defective"],
)
def test_proxsuite_equals_cvxpy_clarabel(case: str) -> None:
    exclude = None
    if case.startswith("cylinder"):
        angles = fx.PAPER_THREE_FINGER_ANGLES if case == "cylinder" else (10.0, 100.0, 200.0, 290.0)
        _, G, V, J, lo, hi = cylinder_problem(angles, seed=3)
    else:
        if case == "defective":
            q = fx.joint_vector({"f2_j1": 0.3, "f2_j2": 0.4, "f2_j3": 0.3, "f4_j1": 0.3, "f4_j2": 0.4, "f4_j3": 0.3})
            grasp = fx.hand_grasp(KIN, q, ["f2_proximal", "f2_distal", "f4_intermediate", "f4_distal"])
        else:
            grasp = {"antipodal": fx.antipodal_grasp, "hand_three": fx.asymmetric_three_finger_grasp,
                     "four_finger": fx.four_finger_grasp}[case](KIN)
        r = hand_model(grasp)
        G, V, J, lo, hi = r.G, r.V, r.J, r.tau_min, r.tau_max
        # The f-formulation must also exclude the uncontrollable directions.
        P = r.V_full @ r.V_full.T - r.V @ r.V.T
        w, U = np.linalg.eigh(P)
        exclude = U[:, w > 0.5]
    res = ProfileQP().solve(V, J, lo, hi, key=1)
    assert res.status == QPStatus.SOLVED, res.message
    ref = cvxpy_reference(G, J, lo, hi, exclude)
    assert res.objective == pytest.approx(profile_objective(res.f0_raw), rel=1e-12, abs=1e-12)
    assert profile_objective(res.f0_raw) == pytest.approx(profile_objective(ref), rel=1e-6)
    np.testing.assert_allclose(res.f0_raw, ref, rtol=0, atol=1e-6 * np.linalg.norm(ref))


@settings(derandomize=True, max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 8))
def test_kkt_residuals_small(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    p = rng.normal(scale=0.03, size=(n, 3))
    # Normals roughly toward the centroid so that squeezing profiles exist.
    nr = (p.mean(0) - p) + rng.normal(scale=0.01, size=(n, 3))
    nr /= np.linalg.norm(nr, axis=1, keepdims=True)
    R = contact_frames(nr)
    V, _ = null_space_basis(grasp_matrix(p, R))
    J = fx.synthetic_jacobian(n, seed=seed % 1000)
    lo, hi = -rng.uniform(0.5, 2.0, 3 * n), rng.uniform(0.5, 2.0, 3 * n)
    res = ProfileQP().solve(V, J, lo, hi, key=0)
    assert res.status in (QPStatus.SOLVED, QPStatus.DEGENERATE), res.message
    stat, prim, comp = kkt_residuals(V, J, lo, hi, res.lam, res.z)
    scale = 1.0 + np.linalg.norm(res.lam)
    assert stat < 1e-7 * scale and prim < 1e-8 * scale and comp < 1e-7 * scale
    assert res.primal_residual < 1e-8 and res.dual_residual < 1e-8
    if res.status == QPStatus.SOLVED:
        assert np.all(res.f0[0::3] >= -1e-9)


def test_warm_start_same_answer_fewer_iterations() -> None:
    base = fx.four_finger_grasp(KIN)
    gm = GraspModeler(KIN)
    qp = ProfileQP()
    rng = np.random.default_rng(0)
    q = base.q.copy()
    warm_iters, cold_iters = [], []
    for _ in range(30):
        # The same contact set moving a little: update + warm start, never re-init.
        q = q + rng.normal(scale=2e-4, size=14)
        g = fx.hand_grasp(KIN, q, base.pads)
        r = gm.update(g.positions, g.normals, g.pads, g.q)
        warm = qp.solve(r.V, r.J, r.tau_min, r.tau_max, key=7)
        cold = ProfileQP().solve(r.V, r.J, r.tau_min, r.tau_max, key=7)
        assert warm.status == cold.status == QPStatus.SOLVED
        np.testing.assert_allclose(warm.f0, cold.f0, atol=1e-6)
        warm_iters.append(warm.iterations)
        cold_iters.append(cold.iterations)
    assert qp.inits == 1
    assert np.mean(warm_iters[1:]) < np.mean(cold_iters[1:])
    # A new contact set re-initializes.
    qp.solve(r.V, r.J, r.tau_min, r.tau_max, key=8)
    assert qp.inits == 2


def test_degenerate_cases_report_status() -> None:
    qp = ProfileQP()
    # No controllable direction.
    res = qp.solve(np.zeros((6, 0)), np.zeros((6, 14)), -np.ones(14), np.ones(14))
    assert res.status == QPStatus.DEGENERATE and "k = 0" in res.message
    # Uncontrollable directions left in V: the torque box does not bound the profile.
    r = hand_model(fx.antipodal_grasp(KIN))
    res = qp.solve(r.V, np.zeros_like(r.J), r.tau_min, r.tau_max)
    assert res.status == QPStatus.DEGENERATE and "rank deficient" in res.message
    # Normals that all point the same way: no internal force raises them all.
    p = np.array([[0.0, 0.0, 0.0], [0.05, 0.0, 0.0]])
    nr = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, 1.0]])
    R = contact_frames(nr)
    V, _ = null_space_basis(grasp_matrix(p, R))
    res = qp.solve(V, fx.synthetic_jacobian(2), -np.ones(6), np.ones(6))
    assert res.status == QPStatus.DEGENERATE and "zero profile" in res.message
    assert not np.any(res.f0)


def test_bad_shapes_are_refused() -> None:
    qp = ProfileQP()
    with pytest.raises(ValueError, match="J: expected shape"):
        qp.solve(np.zeros((6, 1)), np.zeros((9, 14)), -np.ones(14), np.ones(14))
    with pytest.raises(ValueError, match="tau_min"):
        qp.solve(np.zeros((6, 1)), np.zeros((6, 14)), -np.ones(3), np.ones(14))
    with pytest.raises(ValueError, match="contain 0"):
        qp.solve(np.zeros((6, 1)), np.zeros((6, 14)), np.ones(14), 2 * np.ones(14))


# Two-contact grasp models recorded from the simulator's sym2_intermediate_20N closed loop
# (k = 1, H = 0: the profile QP is a one-variable LP). With proxsuite's default primal
# infeasibility threshold 16 of these 23 are reported PRIMAL_INFEASIBLE although
# lambda = 0 is always feasible; the controller then had no direction and the slip ran on.
TWO_CONTACT = np.load(Path(__file__).with_name("data_two_contact_profiles.npz"))


def lp_optimum(V: np.ndarray, J: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> float:
    """Closed-form optimum lambda of the one-variable profile QP (H ~ 0: nearly an LP)."""
    H, g, C, clo, chi = qp_matrices(V, J, lo, hi)
    assert H.shape == (1, 1) and 0.0 <= H[0, 0] < 1e-4
    c = C[:, 0]
    lb, ub = -np.inf, np.inf
    for ci, a, b in zip(c, clo, chi, strict=True):
        if ci != 0.0:
            x0, x1 = sorted((a / ci, b / ci))
            lb, ub = max(lb, x0), min(ub, x1)
    free = -g[0] / H[0, 0] if H[0, 0] > 0 else -np.inf * np.sign(g[0])
    return float(np.clip(free, lb, ub))


@pytest.mark.parametrize("warm", [False, True])
def test_two_contact_lp_always_solved(warm: bool) -> None:
    Vs, Js, lo, hi = TWO_CONTACT["V"], TWO_CONTACT["J"], TWO_CONTACT["tau_min"], TWO_CONTACT["tau_max"]
    qp = ProfileQP()
    for V, J in zip(Vs, Js, strict=True):
        res = qp.solve(V, J, lo, hi, key=1 if warm else None, warm=warm)
        assert res.status == QPStatus.SOLVED, res.message
        assert res.lam[0] == pytest.approx(lp_optimum(V, J, lo, hi), rel=1e-6)
        assert np.all(res.f0.reshape(-1, 3)[:, 0] > 0.0)  # a squeeze, not a pull


def test_two_contact_lp_default_proxsuite_threshold_misfires() -> None:
    """The recorded cases do exercise the failure (so the test above can fail)."""
    Vs, Js, lo, hi = TWO_CONTACT["V"], TWO_CONTACT["J"], TWO_CONTACT["tau_min"], TWO_CONTACT["tau_max"]
    statuses = [ProfileQP(eps_primal_inf=1e-4).solve(V, J, lo, hi, key=1).status for V, J in zip(Vs, Js, strict=True)]
    assert statuses.count(QPStatus.INFEASIBLE) >= len(statuses) // 2
