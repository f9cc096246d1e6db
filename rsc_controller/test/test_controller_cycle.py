"""The controller's timing policy (ROS-free): which input drives a cycle, its stamp, the watchdog."""

from __future__ import annotations

import numpy as np
import pytest

from rsc_controller.controller import GraspModelView, InternalForceController
from rsc_controller.cycle import SLIP_STATE, TAU_BASE, WATCHDOG, ControllerCycle, SlipInput
from rsc_controller.intensity import IntensityParams
from rsc_description import JOINT_NAMES
from rsc_description.kinematics import HandKinematics
from rsc_grasp_model import fixtures as fx
from rsc_grasp_model.model import GraspModeler

KIN = HandKinematics()
TIMEOUT = 0.05
TAU_BASE_VALUE = np.where([n.endswith("_j1") for n in JOINT_NAMES], 0.3, 0.0)


class Clock:
    """A settable clock that counts how often it is read."""

    def __init__(self, t: float = 10.0) -> None:
        self.t = t
        self.reads = 0

    def __call__(self) -> float:
        self.reads += 1
        return self.t


def model_view() -> GraspModelView:
    g = fx.asymmetric_three_finger_grasp(KIN)
    r = GraspModeler(KIN).update(g.positions, g.normals, g.pads, g.q)
    return GraspModelView(
        joint_names=r.joint_names, links=r.links, G=r.G, J=r.J, V=r.V, tau_min=r.tau_min, tau_max=r.tau_max,
        graspable=r.graspable, controllable=r.controllable, reason=r.reason, version=1,
    )


def make(model: bool = True) -> tuple[ControllerCycle, Clock]:
    clock = Clock()
    ctrl = InternalForceController("internal_force", KIN.tau_min, KIN.tau_max, IntensityParams(rate=200.0))
    cyc = ControllerCycle(ctrl, clock, TIMEOUT)
    if model:
        cyc.set_model(model_view())
    return cyc, clock


def slip(ns: int, flag: bool = True) -> SlipInput:
    return SlipInput(flag, 1.0 if flag else 0.0, 0.1 if flag else 0.0, ns)


def test_slip_state_drives_the_cycle_and_tau_base_only_updates_the_base() -> None:
    cyc, clock = make()
    cyc.on_base(TAU_BASE_VALUE, 1_000_000)
    c = cyc.on_slip(slip(10_063_000))
    assert c.cause == SLIP_STATE and c.stamp_ns == 10_063_000 and c.has_base and not c.out.watchdog_active
    for k in range(20):  # 1 kHz tau_base between slip states: stored; follow() has nothing to do
        clock.t += 0.0001
        assert cyc.on_base(TAU_BASE_VALUE + 0.001 * k, 2_000_000 + k * 1_000_000) is None
        if k % 5 == 0:
            assert cyc.follow() is None  # the slip state is fresh
    np.testing.assert_allclose(cyc.tau_base, TAU_BASE_VALUE + 0.019)
    clock.t += 0.0016
    c = cyc.on_slip(slip(10_079_000))
    assert c.stamp_ns == 10_079_000 and c.out.alpha > 0.0
    # The command is built on the newest base.
    np.testing.assert_allclose(c.out.tau_cmd, np.clip(cyc.tau_base + c.out.delta_tau, KIN.tau_min, KIN.tau_max))


def test_one_clock_read_per_cycle_reused_for_all_it_produces() -> None:
    cyc, clock = make()
    cyc.on_base(TAU_BASE_VALUE, 1)
    for call in (cyc.follow, lambda: cyc.on_slip(slip(2)), cyc.on_timer):
        before = clock.reads
        clock.t += 0.001
        out = call()
        assert clock.reads == before + 1
        if out is not None:
            assert out.now == clock.t
            if out.cause == SLIP_STATE:  # the regulation advanced to the slip state's (sensor) time
                assert cyc.ctrl.regulator._t == out.stamp_ns * 1e-9
    before = clock.reads
    cyc.on_base(TAU_BASE_VALUE, 3)  # no cycle, no clock read
    assert clock.reads == before


def test_stale_slip_state_follows_the_newest_tau_base_once_per_call() -> None:
    cyc, clock = make()
    assert cyc.follow() is None  # no tau_base yet
    got = []
    for k in range(40):  # 1 kHz tau_base for 40 ms, no slip state ever; follow() every 5 ms
        clock.t += 0.001
        cyc.on_base(TAU_BASE_VALUE, k * 1_000_000)
        if k % 5 == 4:
            got.append(cyc.follow())
            assert cyc.follow() is None  # nothing new since
    assert [c.stamp_ns for c in got] == [k * 1_000_000 for k in range(4, 40, 5)]
    assert all(c.cause == TAU_BASE and c.out.watchdog_active and c.has_base for c in got)
    assert all(np.array_equal(c.out.tau_cmd, np.clip(TAU_BASE_VALUE, KIN.tau_min, KIN.tau_max)) for c in got)


def test_a_repeated_tau_base_is_followed_while_the_node_clock_stands_still() -> None:
    # A lockstep simulator parks its /clock until it gets a command and repeats the
    # newest tau_base (same stamp) meanwhile: each repeat must be answered.
    cyc, clock = make()
    t = clock.t
    for _ in range(3):
        cyc.on_base(TAU_BASE_VALUE, 7_000_000)
        c = cyc.follow()
        assert c is not None and c.stamp_ns == 7_000_000 and clock.t == t


def test_watchdog_trips_once_and_holds_the_reinforcement_then_decays() -> None:
    cyc, clock = make()
    view = model_view()
    cyc.on_base(TAU_BASE_VALUE, 1_000_000)
    for k in range(30):
        clock.t += 0.0016
        c = cyc.on_slip(slip(10_000_000 + k * 1_600_000))
    assert c.out.alpha > 0.0 and not c.out.watchdog_active
    alpha = cyc.ctrl.regulator.alpha
    cyc.on_base(TAU_BASE_VALUE, 50_000_000)
    clock.t += TIMEOUT / 2
    cyc.set_model(view)  # the grasp model keeps coming, the slip states do not
    assert cyc.on_timer() is None and cyc.follow() is None  # still fresh
    clock.t += TIMEOUT * 0.6
    cyc.set_model(view)
    c = cyc.on_timer()
    assert c is not None and c.cause == WATCHDOG and c.stamp_ns == 50_000_000
    # The safe state: the reinforcement built is held (a node restarting), not dropped.
    assert "slip state" in c.tripped and c.out.watchdog_active and c.out.alpha == pytest.approx(alpha)
    np.testing.assert_allclose(c.out.tau_cmd, np.clip(TAU_BASE_VALUE + alpha * c.out.direction, KIN.tau_min,
                                                      KIN.tau_max))
    assert np.any(c.out.direction)
    assert cyc.follow() is None  # that base was just carried
    # Later checks hold it for stale_hold, then decay it, without publishing; the
    # transition is reported once.
    clock.t += 0.01
    assert cyc.on_timer() is None
    assert cyc.ctrl.regulator.alpha == pytest.approx(alpha)
    clock.t += cyc.ctrl.regulator.params.stale_hold
    assert cyc.on_timer() is None
    clock.t += 0.01
    assert cyc.on_timer() is None
    assert cyc.ctrl.regulator.alpha < alpha
    cyc.on_base(TAU_BASE_VALUE, 60_000_000)
    c = cyc.follow()
    assert c is not None and c.cause == TAU_BASE and c.tripped == "" and c.stamp_ns == 60_000_000
    # A fresh slip state ends the fallback: it drives the cycle again, with its stamp.
    cyc.set_model(view)
    c = cyc.on_slip(slip(61_000_000, flag=False))
    assert c.cause == SLIP_STATE and c.stamp_ns == 61_000_000 and not c.out.watchdog_active
    cyc.on_base(TAU_BASE_VALUE, 62_000_000)
    assert cyc.follow() is None


def test_a_follow_that_sees_the_transition_first_carries_it() -> None:
    cyc, clock = make()
    cyc.on_base(TAU_BASE_VALUE, 1_000_000)
    cyc.on_slip(slip(2_000_000))
    clock.t += 2 * TIMEOUT
    cyc.on_base(TAU_BASE_VALUE, 3_000_000)
    c = cyc.follow()
    assert c is not None and c.cause == TAU_BASE and "slip state" in c.tripped
    assert cyc.on_timer() is None  # already carried: no second fallback message


def test_stale_model_with_fresh_slip_states_keeps_the_slip_stamps() -> None:
    cyc, clock = make()
    cyc.on_base(TAU_BASE_VALUE, 1_000_000)
    assert not cyc.on_slip(slip(2_000_000)).out.watchdog_active
    got = []
    for k in range(3):  # slip states keep coming, the model (received at the start) ages
        clock.t += TIMEOUT * 0.4
        got.append(cyc.on_slip(slip(3_000_000 + k)))
    c = got[-1]
    assert c.stamp_ns == 3_000_002 and c.out.watchdog_active and "grasp model is" in c.out.watchdog_reason
    # The transition is reported once, by the cycle that saw it.
    assert [bool(g.tripped) for g in got] == [False, False, True]
    # The reinforcement built is held (no growth while the model is stale).
    alpha = got[1].out.alpha
    assert alpha > 0.0 and c.out.alpha == pytest.approx(alpha)
    np.testing.assert_allclose(c.out.tau_cmd, np.clip(TAU_BASE_VALUE + alpha * c.out.direction, KIN.tau_min,
                                                      KIN.tau_max))
    cyc.on_base(TAU_BASE_VALUE, 6_000_000)
    assert cyc.follow() is None  # the slip state is fresh: no fallback command
    assert cyc.on_timer() is None


def test_status_only_before_the_first_tau_base_and_no_transition_at_start() -> None:
    cyc, _ = make(model=False)
    assert cyc.on_timer() is None  # stale from the start: nothing to fall back from
    c = cyc.on_slip(slip(1_000_000))
    assert not c.has_base and "no grasp model received" in c.out.watchdog_reason
    cyc.on_base(TAU_BASE_VALUE, 2_000_000)
    assert cyc.follow() is None  # the slip state is fresh: stored only
    c = cyc.on_slip(slip(3_000_000))
    assert c.has_base and c.stamp_ns == 3_000_000
    cyc.clear_base()
    assert not cyc.on_slip(slip(4_000_000)).has_base


def test_constructor_refuses_bad_timing() -> None:
    ctrl = InternalForceController("off", KIN.tau_min, KIN.tau_max)
    with pytest.raises(ValueError, match="watchdog_timeout"):
        ControllerCycle(ctrl, lambda: 0.0, 0.0)


def test_the_force_profile_depends_on_slip_stamps_not_on_arrival_times() -> None:
    """Two runs, same slip states (stamps), different arrival jitter: identical alpha."""
    alphas = []
    for jitter in (0.0, 0.0037):
        cyc, clock = make()
        cyc.on_base(TAU_BASE_VALUE, 1)
        seq = []
        rng = np.random.default_rng(3)
        for k in range(60):
            clock.t = 10.0 + k * 0.0016 + jitter * rng.random()
            seq.append(cyc.on_slip(slip(10_000_000_000 + k * 1_600_000, flag=20 <= k < 40)).out.alpha)
        alphas.append(seq)
    assert max(alphas[0]) > 0.0
    assert alphas[0] == alphas[1]
