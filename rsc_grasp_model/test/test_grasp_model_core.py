"""Grasp model core: frames, G, J, N(G), controllability, verdicts (no ROS)."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from rsc_description import JOINT_NAMES, default_hand
from rsc_description.kinematics import HandKinematics
from rsc_grasp_model import fixtures as fx
from rsc_grasp_model.contacts import contact_frames, grasp_matrix, validate_contacts
from rsc_grasp_model.model import GraspModeler
from rsc_grasp_model.subspaces import controllable_part, null_space_basis


@pytest.fixture(scope="module")
def kin() -> HandKinematics:
    return HandKinematics()


def palm_forces(frames: np.ndarray, f: np.ndarray) -> np.ndarray:
    return np.einsum("nij,nj->ni", frames, f.reshape(-1, 3))


def null_dim(M: np.ndarray, tol: float = 1e-9) -> int:
    s = np.linalg.svd(M, compute_uv=False)
    return M.shape[1] - int(np.count_nonzero(s > tol * s[0]))


def test_kinematics_limits_and_order(kin: HandKinematics) -> None:
    lo, hi = default_hand().torque_limits()
    assert kin.joint_names == JOINT_NAMES
    np.testing.assert_allclose(kin.tau_min, lo)
    np.testing.assert_allclose(kin.tau_max, hi)


def test_point_jacobian_matches_finite_differences(kin: HandKinematics) -> None:
    rng = np.random.default_rng(3)
    q = rng.uniform(0.0, 0.8, size=14)
    links = ["f1_distal", "f2_intermediate", "f3_proximal", "f4_distal"]
    # A point fixed on each link: its pad origin.
    pads = [f"{link}_pad" for link in links]
    pts = np.array([kin.frame_placement(q, p)[1] for p in pads])
    Jp = kin.point_jacobians(q, links, pts)
    eps = 1e-7
    for j in range(14):
        dq = np.zeros(14)
        dq[j] = eps
        plus = np.array([kin.frame_placement(q + dq, p)[1] for p in pads])
        minus = np.array([kin.frame_placement(q - dq, p)[1] for p in pads])
        np.testing.assert_allclose(Jp[:, :, j], (plus - minus) / (2 * eps), atol=1e-7)


def test_hand_jacobian_is_virtual_work(kin: HandKinematics) -> None:
    """tau = J^T f: the work of joint velocities equals the work of contact velocities."""
    g = fx.four_finger_grasp(kin)
    r = GraspModeler(kin).update(g.positions, g.normals, g.pads, g.q)
    Jp = kin.point_jacobians(g.q, g.pads, g.positions)
    qdot = np.random.default_rng(0).normal(size=14)
    f = np.random.default_rng(1).normal(size=3 * len(g.pads))
    v_palm = Jp @ qdot  # (n, 3)
    f_palm = palm_forces(r.frames, f)
    assert float(np.sum(v_palm * f_palm)) == pytest.approx(float((r.J.T @ f) @ qdot), rel=1e-12)


def test_contact_frames_orthonormal_and_continuous() -> None:
    # A normal sweeping a full circle that passes through the palm z axis (the
    # fixed reference): with the previous tangent as reference there is no flip.
    ang = np.linspace(0.0, 2 * np.pi, 2001)
    normals = np.stack([np.sin(ang), np.zeros_like(ang), np.cos(ang)], axis=1)
    prev = None
    max_jump = 0.0
    for n in normals:
        R = contact_frames(n[None], None if prev is None else prev[None])[0]
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        np.testing.assert_allclose(R[:, 0], n)
        if prev is not None:
            max_jump = max(max_jump, float(np.linalg.norm(R[:, 1] - prev)))
        prev = R[:, 1]
    step = float(np.linalg.norm(normals[1] - normals[0]))
    assert max_jump < 3 * step


def test_modeler_keeps_tangents_across_updates(kin: HandKinematics) -> None:
    gm = GraspModeler(kin)
    g = fx.antipodal_grasp(kin)
    r0 = gm.update(g.positions, g.normals, g.pads, g.q)
    # Tilt the normals a little: the tangents move a little, they do not flip.
    tilt = g.normals + np.array([[0.0, 0.0, 0.05], [0.0, 0.0, -0.05]])
    tilt /= np.linalg.norm(tilt, axis=1, keepdims=True)
    r1 = gm.update(g.positions, tilt, g.pads, g.q)
    assert np.max(np.linalg.norm(r1.frames[:, :, 1] - r0.frames[:, :, 1], axis=1)) < 0.1


def test_grasp_matrix_maps_forces_to_wrench() -> None:
    rng = np.random.default_rng(5)
    p = rng.normal(scale=0.03, size=(4, 3))
    nr = rng.normal(size=(4, 3))
    nr /= np.linalg.norm(nr, axis=1, keepdims=True)
    R = contact_frames(nr)
    f = rng.normal(size=12)
    G = grasp_matrix(p, R, reference=np.zeros(3))
    F = palm_forces(R, f)
    np.testing.assert_allclose(G @ f, np.concatenate([F.sum(0), np.cross(p, F).sum(0)]), atol=1e-14)


def test_antipodal_one_direction_along_the_line(kin: HandKinematics) -> None:
    g = fx.antipodal_grasp(kin)
    r = GraspModeler(kin).update(g.positions, g.normals, g.pads, g.q)
    assert r.graspable and r.controllable and r.reason == ""
    assert r.V_full.shape == (6, 1) and r.k == 1
    F = palm_forces(r.frames, r.V[:, 0])
    line = g.positions[1] - g.positions[0]
    line /= np.linalg.norm(line)
    for Fi in F:
        assert abs(abs(Fi @ line) - np.linalg.norm(Fi)) < 1e-12  # parallel to the line
    # The two forces are opposite: a pure squeeze (or a pure pull).
    np.testing.assert_allclose(F[0], -F[1], atol=1e-12)


def test_rank_decisions_do_not_flicker(kin: HandKinematics) -> None:
    """Two contacts on a moving hand: always rank G = 5, one internal direction."""
    gm = GraspModeler(kin)
    rng = np.random.default_rng(4)
    for n in (2, 3, 12):
        g = fx.all_pads_grasp(kin, n)
        q = g.q.copy()
        dims = set()
        for _ in range(300):
            q = q + rng.normal(scale=2e-4, size=14)
            pos, nrm, _ = kin.pad_contacts(q, g.pads)
            r = gm.update(pos, nrm, g.pads, q)
            dims.add((r.null_dim, r.k))
        assert len(dims) == 1, (n, dims)
        assert dims.pop()[0] == (1 if n == 2 else 3 * n - 6)


def test_paper_three_finger_cylinder_null_space() -> None:
    p, nr = fx.cylinder_grasp(fx.PAPER_THREE_FINGER_ANGLES)
    R = contact_frames(nr)
    G = grasp_matrix(p, R)
    V, rank = null_space_basis(G)
    assert rank == 6 and V.shape == (9, 3)
    np.testing.assert_allclose(G @ V, 0.0, atol=1e-14)
    np.testing.assert_allclose(V.T @ V, np.eye(3), atol=1e-14)


def test_four_finger_spatial_grasp(kin: HandKinematics) -> None:
    g = fx.four_finger_grasp(kin)
    r = GraspModeler(kin).update(g.positions, g.normals, g.pads, g.q)
    assert r.graspable and r.controllable
    assert r.V_full.shape == (12, 6)
    # The controllable part is exactly N(G) minus N(G) ∩ N(J^T).
    inter = null_dim(np.vstack([r.G, r.J.T]))
    assert r.uncontrollable_dim == inter
    np.testing.assert_allclose(r.G @ r.V, 0.0, atol=1e-13)
    np.testing.assert_allclose(r.V.T @ r.V, np.eye(r.k), atol=1e-12)
    assert np.linalg.matrix_rank(r.J.T @ r.V) == r.k


def test_defective_grasp_removes_unactuated_direction(kin: HandKinematics) -> None:
    """Fingers 2 and 4 only flex in the y-z plane. With two contacts on each, the forces
    along x (out of that plane) have one internal direction (4 components, 3 equilibrium
    equations Fx, My, Mz) that no joint can produce."""
    q = fx.joint_vector({"f2_j1": 0.3, "f2_j2": 0.4, "f2_j3": 0.3, "f4_j1": 0.3, "f4_j2": 0.4, "f4_j3": 0.3})
    g = fx.hand_grasp(kin, q, ["f2_proximal", "f2_distal", "f4_intermediate", "f4_distal"])
    r = GraspModeler(kin).update(g.positions, g.normals, g.pads, g.q)
    inter = null_dim(np.vstack([r.G, r.J.T]))
    assert inter == 1
    assert r.V_full.shape[1] == 6 and r.k == 5 and r.uncontrollable_dim == 1
    assert r.graspable and r.controllable
    # What was removed: N(G) directions orthogonal to the kept ones, all in N(J^T).
    P = r.V_full @ r.V_full.T - r.V @ r.V.T
    w, U = np.linalg.eigh(P)
    removed = U[:, w > 0.5]
    assert removed.shape[1] == inter
    np.testing.assert_allclose(r.J.T @ removed, 0.0, atol=1e-12)
    np.testing.assert_allclose(r.G @ removed, 0.0, atol=1e-12)
    # ... and it is the out-of-plane (palm x) internal force.
    F = palm_forces(r.frames, removed[:, 0])
    np.testing.assert_allclose(F[:, 1:], 0.0, atol=1e-10)
    # What was kept is actuated in every direction.
    assert np.linalg.svd(r.J.T @ r.V, compute_uv=False).min() > 1e-4


def test_fully_uncontrollable_grasp_is_not_controllable(kin: HandKinematics) -> None:
    V = np.linalg.qr(np.random.default_rng(0).normal(size=(6, 1)))[0]
    J = np.zeros((6, 14))
    Vc, _ = controllable_part(V, J)
    assert Vc.shape == (6, 0)
    # Through the modeler: no joint positions, J unknown.
    g = fx.antipodal_grasp(kin)
    r = GraspModeler(kin).update(g.positions, g.normals, g.pads, None)
    assert r.graspable and not r.controllable and "joint positions" in r.reason


@pytest.mark.parametrize(
    ("positions", "normals", "pads", "words"),
    [
        ([[0.02, 0.0, 0.1]], [[-1.0, 0.0, 0.0]], ["f1_distal"], "at least 2 contacts"),
        (
            [[0.02, 0.0, 0.10], [0.0, 0.0, 0.10], [-0.02, 0.0, 0.10]],
            [[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]],
            ["f1_distal", "f2_distal", "f3_distal"],
            "collinear",
        ),
        (
            [[0.02, 0.0, 0.10], [0.0203, 0.0, 0.10]],
            [[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]],
            ["f1_distal", "f3_distal"],
            "coincide",
        ),
    ],
)
def test_non_graspable_sets_are_refused_with_reason(kin, positions, normals, pads, words) -> None:
    r = GraspModeler(kin).update(np.array(positions), np.array(normals), pads, np.zeros(14))
    assert not r.graspable and not r.controllable
    assert words in r.reason


@pytest.mark.parametrize(
    ("positions", "normals", "words"),
    [
        ([[0.0, 0.0, np.nan], [0.01, 0.0, 0.0]], [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]], "contact 0 position is not finite"),
        ([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]], [[1.0, 0.0, 0.0], [np.inf, 0.0, 0.0]], "contact 1 normal is not finite"),
        ([[0.0, 0.0, 0.0], [30.0, 0.0, 0.0]], [[1.0, 0.0, 0.0], [-1.0, 0.0, 0.0]], "metres"),
        ([[0.0, 0.0, 0.0], [0.01, 0.0, 0.0]], [[2.0, 0.0, 0.0], [-1.0, 0.0, 0.0]], "unit vector"),
        ([[0.0, 0.0], [0.01, 0.0]], [[1.0, 0.0], [-1.0, 0.0]], "shape (n, 3)"),
    ],
)
def test_boundary_errors_name_the_problem(positions, normals, words) -> None:
    with pytest.raises(ValueError, match=words.replace("(", r"\(").replace(")", r"\)")):
        validate_contacts(np.array(positions), np.array(normals))


def test_modeler_rejects_bad_joint_vector_and_link(kin: HandKinematics) -> None:
    g = fx.antipodal_grasp(kin)
    gm = GraspModeler(kin)
    with pytest.raises(ValueError, match=r"expected shape \(14,\)"):
        gm.update(g.positions, g.normals, g.pads, np.zeros(3))
    with pytest.raises(ValueError, match="not in the gripper URDF"):
        gm.update(g.positions, g.normals, ["f1_distal", "no_such_link"], g.q)


def test_pinocchio_world_is_palm(kin: HandKinematics) -> None:
    R, p = kin.frame_placement(np.zeros(14), "palm")
    np.testing.assert_allclose(R, np.eye(3))
    np.testing.assert_allclose(p, 0.0)
    assert kin.model.frames[kin.model.getFrameId("palm")].type == pin.FrameType.BODY
