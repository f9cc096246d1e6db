"""Controller core: intensity regulation, torque cap, modes, watchdog, the paper's claim."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rsc_controller.controller import (
    GraspModelView,
    InternalForceController,
    min_norm_forces,
    uniform_torque,
    watchdog,
)
from rsc_controller.intensity import IntensityParams, IntensityRegulator, alpha_cap
from rsc_controller.qp import QPStatus
from rsc_description import JOINT_NAMES
from rsc_description.kinematics import HandKinematics
from rsc_grasp_model import fixtures as fx
from rsc_grasp_model.model import GraspModeler

KIN = HandKinematics()


def view(grasp: fx.HandGrasp, version: int = 1) -> GraspModelView:
    r = GraspModeler(KIN).update(grasp.positions, grasp.normals, grasp.pads, grasp.q)
    return GraspModelView(
        joint_names=r.joint_names, links=r.links, G=r.G, J=r.J, V=r.V, tau_min=r.tau_min, tau_max=r.tau_max,
        graspable=r.graspable, controllable=r.controllable, reason=r.reason, version=version,
    )


def controller(mode: str, **kw) -> InternalForceController:
    return InternalForceController(mode, KIN.tau_min, KIN.tau_max, IntensityParams(**kw))


# ---------------------------------------------------------------- alpha cap
def test_alpha_cap_exact_per_joint() -> None:
    lo, hi = np.array([-1.0, -2.0, -1.0]), np.array([1.0, 2.0, 1.0])
    tb = np.array([0.5, -1.0, 0.0])
    d = np.array([0.25, -0.5, 0.0])
    # joint 0: (1 - 0.5) / 0.25 = 2 ; joint 1: (-2 + 1) / -0.5 = 2 ; joint 2 unbounded
    assert alpha_cap(tb, d, lo, hi) == pytest.approx(2.0)
    assert alpha_cap(tb, np.array([1.0, 0.0, 0.0]), lo, hi) == pytest.approx(0.5)
    assert alpha_cap(tb, np.zeros(3), lo, hi) == math.inf
    # Base already beyond the limit along the direction: no increment.
    assert alpha_cap(np.array([1.5, 0.0, 0.0]), np.array([1.0, 0.0, 0.0]), lo, hi) == 0.0
    with pytest.raises(ValueError, match="shapes"):
        alpha_cap(tb, np.zeros(2), lo, hi)


# ---------------------------------------------------------------- intensity
def run(reg: IntensityRegulator, t0: float, t1: float, dt: float, slip: bool, conf: float = 1.0, cap: float = math.inf,
        stale: bool = False) -> float:
    t = t0
    a = reg.alpha
    while t < t1 - 1e-12:
        t += dt
        a = reg.step(t, slip, conf, 0.0, cap, stale=stale)
    return a


def test_intensity_grows_with_confidence_holds_then_decays() -> None:
    reg = IntensityRegulator(IntensityParams(rate=100.0, hold_time=0.1, decay_rate=50.0, alpha_limit=1e3))
    reg.step(0.0, False, 1.0, 0.0, math.inf)
    assert run(reg, 0.0, 0.1, 0.001, True, conf=1.0) == pytest.approx(10.0, rel=1e-6)
    assert run(reg, 0.1, 0.2, 0.001, True, conf=0.5) == pytest.approx(15.0, rel=1e-6)
    # Slip stops: held for hold_time ...
    assert run(reg, 0.2, 0.3, 0.001, False) == pytest.approx(15.0, rel=1e-6)
    # ... then decays linearly at decay_rate, down to 0 and not below.
    assert run(reg, 0.3, 0.4, 0.001, False) == pytest.approx(10.0, abs=0.06)
    assert run(reg, 0.4, 1.0, 0.001, False) == 0.0


def test_intensity_grows_faster_the_longer_slip_lasts() -> None:
    reg = IntensityRegulator(IntensityParams(rate=100.0, duration_gain=10.0, alpha_limit=1e3))
    reg.step(0.0, True, 1.0, 0.0, math.inf)
    reg.step(0.01, True, 1.0, 0.0, math.inf)
    early = reg.alpha
    a0 = reg.alpha
    reg.step(0.02, True, 1.0, 0.5, math.inf)
    assert reg.alpha - a0 == pytest.approx(100.0 * (1 + 10.0 * 0.5) * 0.01)
    assert reg.alpha - a0 > early


def test_intensity_capped_by_margin_and_limit() -> None:
    reg = IntensityRegulator(IntensityParams(rate=1000.0, alpha_limit=5.0))
    reg.step(0.0, True, 1.0, 0.0, 3.0)
    assert run(reg, 0.0, 0.05, 0.001, True, cap=3.0) == pytest.approx(3.0)
    assert run(reg, 0.05, 0.1, 0.001, True, cap=math.inf) == pytest.approx(5.0)


def test_intensity_stale_holds_then_decays_slowly_and_resumes() -> None:
    """The safe state of a broken graph: a stale input holds alpha (no growth, even with the
    flag up) for stale_hold, then decays at stale_decay_rate; fresh inputs resume from the
    alpha reached, with the normal hold counted from then."""
    reg = IntensityRegulator(IntensityParams(rate=100.0, hold_time=0.2, decay_rate=100.0, alpha_limit=1e3,
                                             stale_hold=0.5, stale_decay_rate=10.0))
    reg.step(0.0, True, 1.0, 0.0, math.inf)
    assert run(reg, 0.0, 0.1, 0.001, True) == pytest.approx(10.0)
    assert run(reg, 0.1, 0.6, 0.001, True, stale=True) == pytest.approx(10.0)  # held, no growth
    # The hold counts from the first stale cycle (0.101 s), then 10 N/s.
    held = 10.0 - 10.0 * (0.8 - 0.601)
    assert run(reg, 0.6, 0.8, 0.001, False, stale=True) == pytest.approx(held)
    # Back at 0.801 s: the normal hold (0.2 s) from the return, then the normal decay (100 N/s).
    assert run(reg, 0.8, 1.0, 0.001, False) == pytest.approx(held)
    assert run(reg, 1.0, 1.05, 0.001, False) == pytest.approx(held - 100.0 * (1.05 - 1.001))
    assert run(reg, 1.05, 2.0, 0.001, False, stale=True) == pytest.approx(0.0)  # never below 0
    # A long stale period decays to 0 in the end; it never grows.
    a = run(reg, 2.0, 2.1, 0.001, True)
    assert a == pytest.approx(10.0)
    assert run(reg, 2.1, 3.0, 0.005, True, stale=True) == pytest.approx(a - 10.0 * (3.0 - 2.105 - 0.5))
    assert run(reg, 3.0, 10.0, 0.005, True, stale=True) == 0.0


def test_a_reslip_while_alpha_decays_sets_a_floor_that_stops_the_decay() -> None:
    """The limit cycle of a sustained load (hold, decay, re-slip, squeeze): a slip that starts
    while alpha decays sets a floor reslip_margin above the alpha it started at; the decay
    stops there, and the floor itself decays at floor_decay_rate, so the grip is released
    slowly, not held for ever."""
    reg = IntensityRegulator(IntensityParams(rate=100.0, hold_time=0.1, decay_rate=50.0, alpha_limit=1e3,
                                             reslip_margin=2.0, floor_decay_rate=1.0))
    reg.step(0.0, False, 1.0, 0.0, math.inf)
    assert run(reg, 0.0, 0.1, 0.001, True) == pytest.approx(10.0)
    assert run(reg, 0.1, 0.25, 0.001, False) == pytest.approx(10.0 - 50.0 * 0.05, abs=0.06)  # held, then decays
    assert reg.floor == 0.0 and reg.reslips == 0
    at_reslip = reg.alpha
    a = run(reg, 0.25, 0.26, 0.001, True)  # the re-slip: +1 N
    assert reg.reslips == 1 and reg.floor == pytest.approx(at_reslip + 2.0)
    assert a == pytest.approx(at_reslip + 1.0)
    # Below the floor: the hold, then no decay (the floor is not a target: alpha is not lifted).
    assert run(reg, 0.26, 1.0, 0.001, False) == pytest.approx(a)
    floor_then = reg.floor
    # The floor decays at 1 N/s after the hold; once below alpha, alpha follows it down.
    assert floor_then == pytest.approx(at_reslip + 2.0 - 1.0 * (1.0 - 0.36), abs=2e-3)
    t_meet = 1.0 + (floor_then - a) / 1.0
    assert run(reg, 1.0, t_meet + 1.0, 0.001, False) == pytest.approx(a - 1.0, abs=2e-3)
    assert run(reg, t_meet + 1.0, t_meet + 20.0, 0.001, False) == 0.0 and reg.floor == 0.0


def test_no_floor_without_a_reslip_or_with_margin_zero() -> None:
    # A slip during the hold (alpha not yet decaying) is not a re-slip: alpha grows, no floor.
    reg = IntensityRegulator(IntensityParams(rate=100.0, hold_time=0.2, decay_rate=50.0, alpha_limit=1e3))
    reg.step(0.0, False, 1.0, 0.0, math.inf)
    run(reg, 0.0, 0.1, 0.001, True)
    run(reg, 0.1, 0.2, 0.001, False)
    run(reg, 0.2, 0.21, 0.001, True)
    assert reg.floor == 0.0 and reg.reslips == 0
    assert run(reg, 0.21, 2.0, 0.001, False) == 0.0
    # reslip_margin 0: the former regulation, a re-slip decays to 0 again.
    reg = IntensityRegulator(IntensityParams(rate=100.0, hold_time=0.1, decay_rate=50.0, alpha_limit=1e3,
                                             reslip_margin=0.0))
    reg.step(0.0, False, 1.0, 0.0, math.inf)
    run(reg, 0.0, 0.1, 0.001, True)
    run(reg, 0.1, 0.25, 0.001, False)
    run(reg, 0.25, 0.26, 0.001, True)
    assert reg.floor == 0.0 and run(reg, 0.26, 2.0, 0.001, False) == 0.0


def test_the_floor_never_holds_a_broken_graph_nor_passes_the_limit() -> None:
    reg = IntensityRegulator(IntensityParams(rate=100.0, hold_time=0.1, decay_rate=50.0, alpha_limit=9.0,
                                             reslip_margin=5.0, stale_hold=0.1, stale_decay_rate=10.0))
    reg.step(0.0, False, 1.0, 0.0, math.inf)
    run(reg, 0.0, 0.1, 0.001, True)
    run(reg, 0.1, 0.25, 0.001, False)
    run(reg, 0.25, 0.26, 0.001, True)
    assert reg.reslips == 1 and reg.floor == 9.0  # min(alpha + 5, alpha_limit)
    # Stale inputs: the stale decay releases alpha, and the floor follows it down.
    assert run(reg, 0.26, 2.0, 0.001, False, stale=True) == 0.0 and reg.floor == 0.0


def test_single_step_option() -> None:
    reg = IntensityRegulator(IntensityParams(single_step=True, step_size=8.0, alpha_limit=100.0, decay_rate=50.0))
    reg.step(0.0, False, 1.0, 0.0, math.inf)
    assert reg.step(0.01, True, 1.0, 0.0, math.inf) == 8.0  # onset: one step
    assert run(reg, 0.01, 0.2, 0.001, True) == 8.0  # no growth while slip lasts
    assert run(reg, 0.2, 1.0, 0.001, False) == 8.0  # held after it stops
    assert reg.step(1.001, True, 1.0, 0.0, math.inf) == 16.0  # next slip event: next step


def test_gaps_are_not_integrated() -> None:
    reg = IntensityRegulator(IntensityParams(rate=100.0, max_dt=0.05, alpha_limit=1e3))
    reg.step(0.0, True, 1.0, 0.0, math.inf)
    assert reg.step(10.0, True, 1.0, 0.0, math.inf) == pytest.approx(5.0)
    assert reg.step(9.0, True, 1.0, 0.0, math.inf) == pytest.approx(5.0)  # time going back: dt = 0


# ---------------------------------------------------------------- watchdog
def test_watchdog_pure_function() -> None:
    assert watchdog(1.0, 0.99, 0.98, 0.05) == (False, "")
    active, why = watchdog(1.0, 0.9, 0.98, 0.05)
    assert active and "slip state is 100.0 ms old" in why
    active, why = watchdog(1.0, 0.99, None, 0.05)
    assert active and "no grasp model" in why
    active, why = watchdog(1.0, None, 0.5, 0.05)
    assert active and "no slip state" in why and "grasp model is 500.0 ms old" in why


# ---------------------------------------------------------------- modes
def test_uniform_torque_selects_flexion_joints_of_contacting_fingers() -> None:
    u = uniform_torque(JOINT_NAMES, ["f1_distal", "f2_intermediate"])
    on = {JOINT_NAMES[i] for i in np.flatnonzero(u)}
    assert on == {"f1_j1", "f1_j2", "f1_j3", "f2_j1", "f2_j2"}
    with pytest.raises(ValueError, match="not a phalanx link"):
        uniform_torque(JOINT_NAMES, ["palm"])


def test_internal_force_command() -> None:
    c = controller("internal_force", rate=100.0)
    m = view(fx.asymmetric_three_finger_grasp(KIN))
    prof = c.set_model(m)
    assert prof.status == QPStatus.SOLVED
    tb = np.zeros(14)
    c.step(0.0, True, 1.0, 0.0, tb)
    out = c.step(0.01, True, 1.0, 0.01, tb)
    assert out.alpha == pytest.approx(1.0)
    np.testing.assert_allclose(out.delta_tau, out.alpha * (m.J.T @ prof.f0))
    np.testing.assert_allclose(out.tau_cmd, tb + out.delta_tau)
    assert out.qp_status == QPStatus.SOLVED and not out.watchdog_active
    # Stale (a node down): the reinforcement is held (safe state), not grown, not dropped.
    out = c.step(0.02, True, 1.0, 0.02, tb, stale=True, watchdog_reason="slip state is old")
    assert out.watchdog_active and out.alpha == pytest.approx(1.0)
    np.testing.assert_allclose(out.tau_cmd, tb + 1.0 * (m.J.T @ prof.f0))
    # After stale_hold it decays at stale_decay_rate down to tau_base.
    hold, rate = c.regulator.params.stale_hold, c.regulator.params.stale_decay_rate
    t = 0.02
    while t < 0.02 + hold + 1.0 / rate + 0.1:
        t += 0.005
        out = c.step(t, True, 1.0, 0.02, tb, stale=True)
    assert out.alpha == 0.0
    np.testing.assert_allclose(out.tau_cmd, tb)


def test_hand_limits_are_the_hands_a_model_only_tightens_them() -> None:
    """A grasp model that claims limits x1000 cannot make the command exceed the hand's
    own limits; one with tighter limits tightens them; a joint the hand lacks, or a model
    with no contacts or no joints, is refused or not controllable, never a crash."""
    c = InternalForceController("internal_force", KIN.tau_min, KIN.tau_max, IntensityParams(rate=1e4, alpha_limit=1e3),
                                joint_names=JOINT_NAMES)
    m = view(fx.asymmetric_three_finger_grasp(KIN))
    wide = replace(m, tau_min=m.tau_min * 1000.0, tau_max=m.tau_max * 1000.0)
    c.set_model(wide)
    tb = np.zeros(14)
    c.step(0.0, True, 1.0, 0.0, tb)
    out = c.step(0.05, True, 1.0, 0.05, tb)
    assert out.alpha > 0.0
    assert np.all(out.tau_cmd <= KIN.tau_max + 1e-12) and np.all(out.tau_cmd >= KIN.tau_min - 1e-12)
    assert np.any(np.isclose(np.abs(out.tau_cmd), np.maximum(KIN.tau_max, -KIN.tau_min)))  # at a hand limit
    tight = replace(m, tau_min=m.tau_min * 0.1, tau_max=m.tau_max * 0.1)
    c.set_model(tight)
    out = c.step(0.1, True, 1.0, 0.1, tb)
    assert np.all(out.tau_cmd <= 0.1 * KIN.tau_max + 1e-12) and np.all(out.tau_cmd >= 0.1 * KIN.tau_min - 1e-12)
    with pytest.raises(ValueError, match="'f9_j9' is not a joint of the hand"):
        c.set_model(replace(m, joint_names=("f9_j9", *m.joint_names[1:])))
    with pytest.raises(ValueError, match="duplicates"):
        c.set_model(replace(m, joint_names=(m.joint_names[1], *m.joint_names[1:])))
    empty = GraspModelView(joint_names=m.joint_names, links=[], G=np.zeros((6, 0)), J=np.zeros((0, 14)),
                           V=np.zeros((0, 1)), tau_min=m.tau_min, tau_max=m.tau_max, graspable=True, controllable=True)
    assert c.set_model(empty).status == QPStatus.DEGENERATE
    out = c.step(0.2, True, 1.0, 0.2, tb)
    np.testing.assert_allclose(out.tau_cmd, tb)
    no_joints = GraspModelView(joint_names=(), links=["f1_distal"], G=np.zeros((6, 3)), J=np.zeros((3, 0)),
                               V=np.ones((3, 1)), tau_min=np.zeros(0), tau_max=np.zeros(0), graspable=True,
                               controllable=True)
    assert c.set_model(no_joints).status == QPStatus.DEGENERATE
    assert c.step(0.3, True, 1.0, 0.3, np.zeros(0)).tau_cmd.shape == (0,)


def test_off_mode_passes_tau_base_through() -> None:
    c = controller("off")
    c.set_model(view(fx.antipodal_grasp(KIN)))
    tb = np.linspace(-0.5, 0.5, 14)
    out = c.step(0.0, True, 1.0, 0.0, tb)
    np.testing.assert_allclose(out.tau_cmd, tb)
    assert out.alpha == 0.0


def test_not_controllable_model_gives_no_increment() -> None:
    c = controller("internal_force", rate=1000.0)
    g = fx.antipodal_grasp(KIN)
    r = GraspModeler(KIN).update(g.positions, g.normals, g.pads, None)
    c.set_model(GraspModelView(r.joint_names, r.links, r.G, r.J, r.V, r.tau_min, r.tau_max, r.graspable,
                               r.controllable, r.reason, 3))
    c.step(0.0, True, 1.0, 0.0, np.zeros(14))
    out = c.step(0.01, True, 1.0, 0.0, np.zeros(14))
    assert out.alpha == 0.0 and out.qp_status == QPStatus.DEGENERATE and "joint positions" in out.reason


def test_paper_claim_uniform_pushes_internal_force_does_not() -> None:
    """Asymmetric grasp: the parallel-jaw reflex moves the object, internal forces do not."""
    m = view(fx.asymmetric_three_finger_grasp(KIN))
    tb = np.zeros(14)
    outs = {}
    for mode in ("internal_force", "uniform"):
        c = controller(mode, rate=100.0, alpha_limit=1e3)
        c.set_model(m)
        c.step(0.0, True, 1.0, 0.0, tb)
        outs[mode] = c.step(0.02, True, 1.0, 0.02, tb)
        assert outs[mode].alpha == pytest.approx(2.0)
    # internal_force: the commanded force increment is internal, and the torque
    # increment is exactly J^T of it.
    out = outs["internal_force"]
    df = out.alpha * out.f0
    assert np.linalg.norm(m.G @ df) < 1e-9
    np.testing.assert_allclose(m.J.T @ df, out.delta_tau, atol=1e-12)
    # uniform: the contact-force increment its torques transmit (least squares, minimum
    # norm: one contact per planar finger cannot balance three equal joint torques)
    # pushes the object.
    out_u = outs["uniform"]
    df_u = min_norm_forces(m.J, out_u.delta_tau)
    assert np.linalg.norm(df_u) == pytest.approx(2.0)  # alpha is in newtons, comparably scaled
    wrench = m.G @ df_u
    assert np.linalg.norm(wrench[:3]) > 0.1 * np.linalg.norm(df_u)  # >= 10 % of the force pushes
    # The same at force level: equal normal increments at every contact.
    df_eq = np.zeros(9)
    df_eq[0::3] = 2.0 / np.sqrt(3)
    assert np.linalg.norm((m.G @ df_eq)[:3]) > 0.1 * np.linalg.norm(df_eq)


@settings(derandomize=True, max_examples=80, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    mode=st.sampled_from(["internal_force", "uniform", "off"]),
    base_scale=st.floats(0.0, 3.0),
    rate=st.floats(0.0, 1e4),  # the whole range the controller accepts
    single=st.booleans(),
)
def test_torque_limits_never_exceeded(seed: int, mode: str, base_scale: float, rate: float, single: bool) -> None:
    rng = np.random.default_rng(seed)
    grasp = [fx.antipodal_grasp, fx.asymmetric_three_finger_grasp, fx.four_finger_grasp][seed % 3](KIN)
    c = controller(mode, rate=rate, alpha_limit=1e3, single_step=single, step_size=1e3)
    c.set_model(view(grasp))
    t = 0.0
    capped = 0
    for _ in range(20):
        t += rng.uniform(0.0, 0.02)
        # tau_base anywhere, including beyond the limits.
        tb = rng.uniform(-1.0, 1.0, 14) * KIN.tau_max * base_scale
        out = c.step(t, bool(rng.random() < 0.7), rng.uniform(0, 1), rng.uniform(0, 1), tb,
                     stale=bool(rng.random() < 0.1))
        # The final clip guarantees the limits whatever alpha is; what can fail is the cap:
        # alpha never exceeds it, and within limits the cap alone keeps the command
        # feasible (the clip changes nothing).
        assert out.alpha <= out.alpha_max
        assert np.all(out.tau_cmd <= KIN.tau_max) and np.all(out.tau_cmd >= KIN.tau_min)
        inside = np.all(tb <= KIN.tau_max) and np.all(tb >= KIN.tau_min)
        if inside:
            raw = tb + out.delta_tau
            assert np.all(raw <= KIN.tau_max + 1e-9) and np.all(raw >= KIN.tau_min - 1e-9)
            np.testing.assert_allclose(out.tau_cmd, raw, rtol=0.0, atol=1e-9)
            capped += bool(out.alpha > 0.0 and out.alpha == out.alpha_max)
    if mode != "off" and rate > 1e4 and base_scale < 1.0:
        assert capped, "the cap never bound: the property above was not exercised"


def test_intensity_survives_a_transient_cap() -> None:
    """One grasp model without a usable profile (cap 0) does not erase the reinforcement."""
    reg = IntensityRegulator(IntensityParams(rate=100.0, hold_time=0.2, alpha_limit=1e3))
    reg.step(0.0, True, 1.0, 0.0, math.inf)
    assert run(reg, 0.0, 0.05, 0.001, True) == pytest.approx(5.0)
    assert run(reg, 0.05, 0.053, 0.001, True, cap=0.0) == 0.0  # applied: nothing
    # No wind-up while capped, and the level is back as soon as the cap is.
    assert reg.step(0.054, True, 1.0, 0.0, math.inf) == pytest.approx(5.1)
    assert run(reg, 0.054, 0.06, 0.001, True, cap=5.2) == pytest.approx(5.2)
