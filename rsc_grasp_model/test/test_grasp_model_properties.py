"""Property tests over random grasps (hypothesis, derandomized)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rsc_description import JOINT_NAMES, PAD_NAMES
from rsc_description.kinematics import HandKinematics
from rsc_grasp_model.contacts import contact_frames, grasp_matrix
from rsc_grasp_model.model import GraspModeler
from rsc_grasp_model.subspaces import controllable_part, null_space_basis

KIN = HandKinematics()


def random_contacts(seed: int, n: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    p = rng.normal(scale=0.03, size=(n, 3))
    nr = rng.normal(size=(n, 3))
    return p, nr / np.linalg.norm(nr, axis=1, keepdims=True)


@settings(derandomize=True, max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 12))
def test_null_space_basis_properties(seed: int, n: int) -> None:
    p, nr = random_contacts(seed, n)
    R = contact_frames(nr)
    G = grasp_matrix(p, R)
    V, rank = null_space_basis(G)
    expected_rank = 5 if n == 2 else 6
    assert rank == expected_rank
    assert V.shape == (3 * n, 3 * n - expected_rank)
    np.testing.assert_allclose(G @ V, 0.0, atol=1e-13)
    np.testing.assert_allclose(V.T @ V, np.eye(V.shape[1]), atol=1e-12)


@settings(derandomize=True, max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 10), shift=st.tuples(*[st.floats(-0.5, 0.5)] * 3))
def test_null_space_invariant_to_reference_point(seed: int, n: int, shift: tuple[float, float, float]) -> None:
    p, nr = random_contacts(seed, n)
    R = contact_frames(nr)
    V0, _ = null_space_basis(grasp_matrix(p, R))
    V1, _ = null_space_basis(grasp_matrix(p, R, reference=p.mean(0) + np.array(shift)))
    # Same subspace: same orthogonal projector.
    np.testing.assert_allclose(V0 @ V0.T, V1 @ V1.T, atol=1e-10)


@settings(derandomize=True, max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(2, 12))
def test_controllable_part_properties(seed: int, n: int) -> None:
    rng = np.random.default_rng(seed)
    q = rng.uniform(0.5 * KIN.q_min, 0.6 * KIN.q_max)
    pads = list(rng.choice(PAD_NAMES, size=n, replace=False))
    p, nr, _ = KIN.pad_contacts(q, pads)
    r = GraspModeler(KIN).update(p, nr, pads, q)
    if not r.graspable:
        assert r.reason
        return
    assert r.joint_names == JOINT_NAMES
    np.testing.assert_allclose(r.G @ r.V, 0.0, atol=1e-12)
    np.testing.assert_allclose(r.V.T @ r.V, np.eye(r.k), atol=1e-10)
    # Kept directions are actuated, removed ones are not.
    if r.k:
        assert np.linalg.svd(r.J.T @ r.V, compute_uv=False).min() > 1e-6 * np.linalg.norm(r.J)
    P = r.V_full @ r.V_full.T - r.V @ r.V.T
    np.testing.assert_allclose(r.J.T @ P, 0.0, atol=1e-8)
    assert r.controllable == (r.k > 0)


def test_controllable_part_random_matrices() -> None:
    rng = np.random.default_rng(11)
    for _ in range(50):
        k, m = rng.integers(1, 20), rng.integers(1, 20)
        V = np.linalg.qr(rng.normal(size=(30, k)))[0]
        J = rng.normal(size=(30, m))
        Vc, _ = controllable_part(V, J)
        assert Vc.shape[1] == min(k, m)
        np.testing.assert_allclose(Vc.T @ Vc, np.eye(Vc.shape[1]), atol=1e-10)
        # span(Vc) is inside span(V).
        np.testing.assert_allclose(V @ (V.T @ Vc), Vc, atol=1e-10)


def test_controllable_basis_matches_controllable_part() -> None:
    """The fast path (row space + P J) spans what the SVD path spans, including
    ill-conditioned Jacobians that need the re-orthonormalization."""
    from rsc_grasp_model.subspaces import controllable_basis, row_space_basis

    rng = np.random.default_rng(21)
    for trial in range(40):
        n = int(rng.integers(2, 12))
        p, nr = random_contacts(int(rng.integers(0, 2**31)), n)
        G = grasp_matrix(p, contact_frames(nr))
        V, _ = null_space_basis(G)
        Q, _ = row_space_basis(G)
        m = int(rng.integers(1, 20))
        J = rng.normal(size=(3 * n, m))
        if trial % 2:
            J[:, 0] *= 1e-5  # a direction the joints barely feel: ill-conditioned but kept
        Vc, _ = controllable_basis(Q, J)
        Vp, _ = controllable_part(V, J)
        assert Vc.shape == Vp.shape
        np.testing.assert_allclose(Vc.T @ Vc, np.eye(Vc.shape[1]), atol=1e-10)
        np.testing.assert_allclose(G @ Vc, 0.0, atol=1e-12)
        np.testing.assert_allclose(Vc @ Vc.T, Vp @ Vp.T, atol=1e-8)
