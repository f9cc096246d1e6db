"""internal_force_controller in-process: grasp models, slip states and tau_base from across
every field's range (the crash cases of the robustness issue among them) never crash it,
never make it command beyond the hand's own (URDF) limits or a non-finite value, and the
next valid inputs give a valid command."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rsc_common.conversions import NSEC_PER_SEC, stamp_to_ns
from rsc_common.fuzz import InProcess, messages, mutations, non_finite_fields
from rsc_controller.internal_force_controller_node import InternalForceControllerNode
from rsc_description import JOINT_NAMES, default_hand
from rsc_description.kinematics import HandKinematics
from rsc_grasp_model import fixtures as fx
from rsc_grasp_model.grasp_model_node import model_message
from rsc_grasp_model.model import GraspModeler
from rsc_msgs.msg import ControllerStatus, GraspModel, SlipState, TorqueCommand

KIN = HandKinematics()
GRASP = fx.asymmetric_three_finger_grasp(KIN)
RESULT = GraspModeler(KIN).update(GRASP.positions, GRASP.normals, GRASP.pads, GRASP.q)
TAU_MIN, TAU_MAX = default_hand().torque_limits()
TAU_BASE = np.where([n.endswith("_j1") for n in JOINT_NAMES], 0.3, 0.0)
# A slow wall clock must not make the inputs stale between two messages of a cycle.
PARAMS = {"watchdog_timeout": 10.0, "alpha_rate": 1000.0, "model_wait": 0.0,
          # Bursts of test messages must all reach the node (its defaults keep the newest 10 / 1).
          "qos_overrides./slip/state.subscription.depth": 1000,
          "qos_overrides./grasp/model.subscription.depth": 100,
          "qos_overrides./hand/torque_base.subscription.depth": 100}
LATCHED_DEEP = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE,
                          durability=DurabilityPolicy.TRANSIENT_LOCAL)


def _stamp(msg, ns: int):
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, NSEC_PER_SEC)
    return msg


def model(ns: int) -> GraspModel:
    from std_msgs.msg import Header

    return _stamp(model_message(RESULT, Header(frame_id="palm"), 1), ns)


def slip(ns: int, flag: bool = True) -> SlipState:
    return _stamp(SlipState(detector="gru", slip=flag, confidence=1.0, slip_duration=0.01 if flag else 0.0), ns)


def base(ns: int) -> TorqueCommand:
    return _stamp(TorqueCommand(joint_names=list(JOINT_NAMES), effort=TAU_BASE.tolist(), source="upstream"), ns)


class Rig:
    def __init__(self, h: InProcess) -> None:
        self.h = h
        self.node: InternalForceControllerNode = h.node
        self.mpub = h.publisher(GraspModel, "grasp/model", LATCHED_DEEP)
        self.spub = h.publisher(SlipState, "slip/state")
        self.bpub = h.publisher(TorqueCommand, "hand/torque_base")
        self.cmds: list[TorqueCommand] = h.collect(TorqueCommand, "hand/torque_command")
        self.status: list[ControllerStatus] = h.collect(ControllerStatus, "controller/status")
        self.t = NSEC_PER_SEC
        assert h.wait(lambda: all(p.get_subscription_count() > 0 for p in (self.mpub, self.spub, self.bpub))
                      and self.node.cmd_pub.get_subscription_count() > 0)

    def stamp(self) -> int:
        self.t += 40_000_000
        return self.t

    def valid_cycle(self) -> TorqueCommand:
        """A valid model, tau_base and slip states until a command answers one of them."""
        t = self.stamp()
        self.mpub.publish(model(t))
        self.bpub.publish(base(t))
        sent: set[int] = set()

        def answered() -> list[TorqueCommand]:
            return [c for c in self.cmds[-100:] if stamp_to_ns(c.header.stamp) in sent]

        for k in range(20):
            ts = t + 30_000_000 + k * 100_000
            sent.add(ts)
            self.spub.publish(slip(ts))
            if self.h.wait(lambda: bool(answered()), timeout=1.0):
                self.t = ts
                return answered()[-1]
        raise AssertionError(f"no command answered a valid cycle; counts {dict(self.node.counts)}")


def check_commands(cmds: list[TorqueCommand]) -> None:
    for c in cmds:
        assert non_finite_fields(c) == [], non_finite_fields(c)
        order = [list(c.joint_names).index(n) for n in JOINT_NAMES]
        e = np.asarray(c.effort)[order]
        assert np.all(e <= TAU_MAX + 1e-12) and np.all(e >= TAU_MIN - 1e-12), "command beyond the hand's limits"


@pytest.fixture
def rig():
    with InProcess(InternalForceControllerNode, PARAMS) as h:
        yield Rig(h)


def test_the_crash_cases_are_refused_and_the_hands_limits_hold(rig):
    first = rig.valid_cycle()
    check_commands([first])
    # A model with 0 contacts and null-space dimension 1, one with 0 joints (both crashed
    # the QP), and one claiming limits x1000 (the controller clamped to them).
    empty = model(rig.stamp())
    empty.num_contacts, empty.contact_links, empty.grasp_matrix, empty.hand_jacobian = 0, [], [], []
    empty.controllable_dim, empty.controllable_basis = 1, []
    no_joints = model(rig.stamp())
    no_joints.num_joints, no_joints.joint_names, no_joints.tau_min, no_joints.tau_max = 0, [], [], []
    no_joints.hand_jacobian, no_joints.controllable_dim, no_joints.controllable_basis = [], 1, [0.0] * (3 * RESULT.n)
    for m in (empty, no_joints):
        n0 = rig.node.counts["models"]
        rig.mpub.publish(m)
        assert rig.h.wait(lambda n0=n0: rig.node.counts["models"] > n0), "a model was not taken"
    wide = model(rig.stamp())
    wide.tau_min = (np.asarray(wide.tau_min) * 1000).tolist()
    wide.tau_max = (np.asarray(wide.tau_max) * 1000).tolist()
    rig.mpub.publish(wide)
    rig.bpub.publish(base(rig.t))
    # Slip states flagged for a long time: alpha grows to its limit; commands stay within
    # the hand's limits whatever the model claimed.
    for k in range(40):
        rig.spub.publish(slip(rig.t + 30_000_000 + k * 2_000_000))
    rig.t += 30_000_000 + 40 * 2_000_000
    assert rig.h.wait(lambda: rig.node.counts["slip_states"] >= 41, timeout=20.0), dict(rig.node.counts)
    # Bad slip states: NaN confidence, out-of-range confidence, negative stamp, duplicate stamp.
    bad = [slip(rig.stamp()), slip(rig.stamp()), slip(rig.stamp()), slip(rig.t)]
    bad[0].confidence, bad[1].confidence = float("nan"), 7.0
    bad[2].header.stamp.sec = -100
    n_bad = sum(rig.node.counts[k] for k in rig.node.counts if k.startswith("bad_slip_state"))
    for m in bad:
        rig.spub.publish(m)
    rig.bpub.publish(_stamp(base(rig.t), 0))
    neg = base(rig.t)
    neg.header.stamp.sec = -1
    rig.bpub.publish(neg)
    last = rig.valid_cycle()
    c = rig.node.counts
    assert sum(c[k] for k in c if k.startswith("bad_slip_state")) - n_bad == 3  # the duplicate is the 4th
    assert c["bad_torque_base_header.stamp.sec"] >= 1
    check_commands(rig.cmds)
    # The model claiming x1000 reached the controller and was clamped to the hand's own.
    wide_ns = stamp_to_ns(wide.header.stamp)
    assert any(stamp_to_ns(s.grasp_model_stamp) == wide_ns for s in rig.status)
    assert rig.node.ctrl.model is not None and np.all(rig.node.ctrl.model.tau_max <= TAU_MAX + 1e-12)
    check_commands([last])


def _inputs(rig: Rig) -> st.SearchStrategy:
    fields_model = ["num_contacts", "num_joints", "controllable_dim", "grasp_matrix", "hand_jacobian",
                    "controllable_basis", "tau_min", "tau_max", "joint_names", "contact_links", "header.stamp.sec",
                    "header.stamp.nanosec", "contact_set_version", "graspable", "controllable"]
    return st.one_of(
        st.tuples(st.just("model"), mutations(lambda: model(rig.stamp()), fields_model, max_fields=3,
                                              names=list(JOINT_NAMES) + list(RESULT.links), max_size=8)),
        st.tuples(st.just("slip"), messages(SlipState)),
        st.tuples(st.just("slip"), mutations(lambda: slip(rig.stamp()), max_fields=2)),
        st.tuples(st.just("base"), mutations(lambda: base(rig.t), ["effort", "joint_names", "delta_effort",
                                                                    "header.stamp.sec"], names=list(JOINT_NAMES))),
    )


def test_controller_survives_generated_inputs(rig):
    rig.valid_cycle()

    @settings(max_examples=60, deadline=None, derandomize=True,
              suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])
    @given(batch=st.lists(_inputs(rig), min_size=1, max_size=4))
    def run(batch):
        for kind, msg in batch:
            {"model": rig.mpub, "slip": rig.spub, "base": rig.bpub}[kind].publish(msg)
        rig.h.settle(50)
        check_commands(rig.valid_cycle() and rig.cmds[-20:])

    run()
    check_commands(rig.cmds)


def test_a_repeated_or_reordered_tau_base_is_no_new_input(rig):
    """While no slip state is fresh the controller follows tau_base, one command per new
    stamp: a parked simulator's repeats of the newest add none, an older one is refused and
    does not replace it."""
    t = rig.stamp()

    def follows() -> list[int]:
        return [stamp_to_ns(c.header.stamp) for c in rig.cmds if c.stamp_source == TorqueCommand.STAMP_TORQUE_BASE]

    rig.bpub.publish(base(t))
    assert rig.h.wait(lambda: t in follows()), dict(rig.node.counts)
    taken = rig.node.counts["torque_base"]
    rig.bpub.publish(base(t))
    rig.bpub.publish(base(t))
    rig.bpub.publish(base(t - 5_000_000))
    assert rig.h.wait(lambda: rig.node.counts["torque_base"] == taken + 3), dict(rig.node.counts)
    rig.bpub.publish(base(t + 1_000_000))
    assert rig.h.wait(lambda: t + 1_000_000 in follows()), dict(rig.node.counts)
    assert follows().count(t) == 1 and t - 5_000_000 not in follows(), follows()
    assert rig.node.counts["torque_base_repeats"] == 2 and rig.node.counts["reordered_torque_base"] == 1


def test_a_repeat_of_the_newest_tau_base_is_a_repeat_while_a_cycle_holds_an_older_one(rig):
    """A slip cycle uses the tau_base stamped at or before its slip state, which may be older
    than the newest stored; a parked simulator's repeat of the newest is then still a repeat,
    not a reordered message (whose warning is a stall in a callback)."""
    ts = stamp_to_ns(rig.valid_cycle().header.stamp)
    newest = ts + 1_000_000

    def commanded(stamp: int) -> bool:
        return any(stamp_to_ns(c.header.stamp) == stamp for c in rig.cmds)

    rig.bpub.publish(base(newest))
    rig.spub.publish(slip(ts + 500_000))  # before the newest tau_base: its cycle takes the older one
    assert rig.h.wait(lambda: commanded(ts + 500_000)), dict(rig.node.counts)
    assert rig.node.cycle.tau_base_stamp_ns < newest
    repeats = rig.node.counts["torque_base_repeats"]
    rig.bpub.publish(base(newest))
    rig.spub.publish(slip(ts + 700_000))
    assert rig.h.wait(lambda: commanded(ts + 700_000)), dict(rig.node.counts)
    assert rig.node.counts["torque_base_repeats"] == repeats + 1, dict(rig.node.counts)
    assert rig.node.counts["reordered_torque_base"] == 0, dict(rig.node.counts)


def test_status_period_thins_the_statuses_never_the_commands():
    """status_period 10 ms: every slip state still gets its command; the statuses of the
    slip-driven cycles come at most every 10 ms of sensor time, plus one at once when the
    slip flag changes."""
    with InProcess(InternalForceControllerNode, {**PARAMS, "status_period": 0.01}) as h:
        rig = Rig(h)
        rig.valid_cycle()
        t0 = rig.t + 1_000_000
        stamps = [t0 + k * 1_600_000 for k in range(50)]  # 80 ms of slip states, one per feature hop
        flags = [True] * 26 + [False] * 24
        for ts, flag in zip(stamps, flags, strict=True):
            rig.spub.publish(slip(ts, flag))
        sent = set(stamps)
        assert h.wait(lambda: sent <= {stamp_to_ns(c.header.stamp) for c in rig.cmds}), dict(rig.node.counts)
        got = [m for m in rig.status if stamp_to_ns(m.header.stamp) in sent]
        st = [stamp_to_ns(m.header.stamp) for m in got]
        assert st == sorted(st) and len(st) < 15, st  # not one per cycle (50)
        change = stamps[26]  # the first slip state with the flag down
        assert change in st and not got[st.index(change)].slip
        for a, b in itertools.pairwise(st):
            assert b - a >= 10_000_000 or b == change, (a, b)
        assert rig.node.counts["statuses_thinned"] == 50 - len(st)
        check_commands(rig.cmds)
