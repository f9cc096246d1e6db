"""contact_estimator in-process: joint positions outside the hand's limits and bad stamps
are refused with a reason; hypothesis-generated PzR frames and joint states leave a node
whose next valid frame gives a finite contact set."""

from __future__ import annotations

import array

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from rsc_common.conversions import NSEC_PER_SEC, stamp_to_ns
from rsc_common.fuzz import (
    InProcess,
    PolledFeed,
    field_values,
    messages,
    mutations,
    non_finite_fields,
    reliable_overrides,
)
from rsc_common.validation import MAX_STAMP_SEC
from rsc_description import JOINT_NAMES, PAD_NAMES, default_hand
from rsc_msgs.msg import ContactSet, PzrFrame, TaxelPad
from rsc_sensing.contact_estimator_node import ContactEstimatorNode
from rsc_sensing.contact_synthetic import SyntheticContact, render_pad

PAD = default_hand().pad
Q = np.linspace(0.1, 0.6, len(JOINT_NAMES))
PARAMS = reliable_overrides(("/tactile/pzr/frames", "subscription"), ("/contacts", "publisher"))
PRESSURES = {n: render_pad(PAD, [SyntheticContact(0.001, 0.0, 2.0, 0.0015)] if n in ("f1_distal", "f3_distal") else [])
             for n in PAD_NAMES}


def frame(stamp_ns: int) -> PzrFrame:
    msg = PzrFrame(pads=[TaxelPad(pad_name=n, link=n, rows=8, cols=8, pitch=PAD.pitch,
                                  pressures=array.array("f", PRESSURES[n].ravel().tolist())) for n in PAD_NAMES])
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, NSEC_PER_SEC)
    msg.header.frame_id = "palm"
    return msg


def joints(stamp_ns: int, q: np.ndarray = Q) -> JointState:
    js = JointState(name=list(JOINT_NAMES), position=q.tolist(), velocity=[0.0] * len(q), effort=[0.0] * len(q))
    js.header.stamp.sec, js.header.stamp.nanosec = divmod(stamp_ns, NSEC_PER_SEC)
    return js


class Rig:
    def __init__(self, h: InProcess) -> None:
        self.h = h
        self.node: ContactEstimatorNode = h.node
        self.fpub = h.publisher(PzrFrame, "tactile/pzr/frames")
        self.joints = PolledFeed(h, JointState, "joint_states", "on_joints", self.node.take_joints)
        self.got: list[ContactSet] = h.collect(ContactSet, "contacts")
        self.f_handled = h.count_calls("tactile/pzr/frames")
        self.f_sent = 0
        self.t = NSEC_PER_SEC
        assert h.wait(lambda: self.fpub.get_subscription_count() > 0 and self.joints.pub.get_subscription_count() > 0
                      and self.node.pub.get_subscription_count() > 0)

    def send_frame(self, msg: PzrFrame) -> None:
        self.f_sent += 1
        self.fpub.publish(msg)
        assert self.h.wait(lambda: self.f_handled[0] >= self.f_sent), "frame never reached the node"

    def send_joints(self, msg: JointState) -> None:
        self.joints.send(msg)

    def next_stamp(self) -> int:
        last = max(self.node._frame_stamps.last_ns or 0, self.node._joint_stamps.last_ns or 0)
        self.t = max(self.t, last) + 10_000_000
        if self.t > (MAX_STAMP_SEC - 10) * NSEC_PER_SEC:
            self.t = NSEC_PER_SEC
        return self.t

    def estimate(self, msg: PzrFrame | None = None) -> ContactSet:
        t = self.next_stamp() if msg is None else stamp_to_ns(msg.header.stamp)
        msg = msg or frame(t)
        self.send_joints(joints(t))
        self.send_joints(joints(t + 1000))  # stamped after the frame: its pairing is final at once
        n0 = len(self.got)
        self.send_frame(msg)
        assert self.h.wait(lambda: any(stamp_to_ns(c.header.stamp) == t for c in self.got[n0:])), self.node.counts
        return next(c for c in self.got[n0:] if stamp_to_ns(c.header.stamp) == t)


def check_set(c: ContactSet) -> None:
    assert non_finite_fields(c) == [], non_finite_fields(c)
    assert len(c.dropped_pads) == len(c.dropped_reasons)


@pytest.fixture
def rig():
    with InProcess(ContactEstimatorNode, PARAMS) as h:
        yield Rig(h)


def test_joint_positions_outside_the_hand_limits_are_refused(rig):
    out = rig.estimate()
    assert sorted(c.pad_name for c in out.contacts) == ["f1_distal", "f3_distal"]
    for value in (1e300, -1e300, np.nan, 3.0):  # 3 rad: beyond every flexion limit + margin
        q = Q.copy()
        q[2] = value
        rig.send_joints(joints(rig.next_stamp(), q))
    c = rig.node.counts
    assert c["invalid_joint_position"] == 4
    t = rig.next_stamp()
    out = rig.estimate(frame(t))
    check_set(out)
    assert len(out.contacts) == 2 and stamp_to_ns(out.joint_state_stamp) == t


def test_a_bad_velocity_or_effort_does_not_cost_the_positions_the_node_uses(rig):
    """The contact estimator uses joint positions only: a joint state whose velocity or
    effort is not finite still gives its positions (it used to be refused whole)."""
    rig.estimate()
    q2 = Q + 0.01  # within the limits; tells its positions from the ones estimate() sends after it
    for field in ("velocity", "effort"):
        t = rig.next_stamp()
        js = joints(t, q2)
        setattr(js, field, [np.inf] * 14)
        rig.send_joints(js)
        out = rig.estimate(frame(t))  # its own joint state at t comes second: a duplicate stamp, refused
        check_set(out)
        assert len(out.contacts) == 2 and stamp_to_ns(out.joint_state_stamp) == t, field
        assert list(out.joint_names) == list(JOINT_NAMES)
        np.testing.assert_allclose(np.asarray(out.joint_positions), q2, err_msg=field)
    c = rig.node.counts
    assert c["invalid_joint_velocity"] == 0 and c["invalid_joint_effort"] == 0, dict(c)
    assert c["invalid_joint_header.stamp"] == 2, dict(c)  # estimate()'s own duplicates, as intended


def test_a_frame_waits_for_the_joint_state_of_its_stamp_whatever_the_arrival_order():
    """The contact set depends on stamps only: a frame that arrives before the joint state of
    its stamp waits for it (not the older one at hand), up to ``joint_wait``."""
    with InProcess(ContactEstimatorNode, {**PARAMS, "joint_wait": 30.0}) as h:
        rig = Rig(h)
        t = rig.next_stamp()
        rig.send_joints(joints(t - 1_000_000, Q + 0.1))  # the stream is fresh, 1 ms before the frame
        rig.send_frame(frame(t))
        assert len(rig.node.pairer) == 1 and not any(stamp_to_ns(c.header.stamp) == t for c in rig.got)
        rig.send_joints(joints(t, Q))  # the joint state of the frame's stamp, after the frame
        rig.send_joints(joints(t + 1_000_000, Q - 0.1))  # proves the pairing final
        assert h.wait(lambda: any(stamp_to_ns(c.header.stamp) == t for c in rig.got))
        out = next(c for c in rig.got if stamp_to_ns(c.header.stamp) == t)
        assert stamp_to_ns(out.joint_state_stamp) == t
        np.testing.assert_array_equal(out.joint_positions, Q)
        assert rig.node.counts["late_joint_state"] == 0
        # Past the budget, the frame is computed with what is there, counted late.
        h.node.set_parameters([Parameter("joint_wait", value=0.01)])
        t2 = rig.next_stamp()
        rig.send_joints(joints(t2, Q))
        rig.send_frame(frame(t2))
        assert h.wait(lambda: any(stamp_to_ns(c.header.stamp) == t2 for c in rig.got))
        out = next(c for c in rig.got if stamp_to_ns(c.header.stamp) == t2)
        assert stamp_to_ns(out.joint_state_stamp) == t2 and len(out.contacts) == 2
        assert rig.node.counts["late_joint_state"] == 1 and len(rig.node.pairer) == 0


def test_bad_frame_stamps_are_dropped(rig):
    t_ok = stamp_to_ns(rig.estimate().header.stamp)
    for ns in (0, t_ok, t_ok - 10**8):
        rig.send_frame(frame(ns))
    neg = frame(0)
    neg.header.stamp.sec = -100
    rig.send_frame(neg)
    c = rig.node.counts
    assert c["invalid_header.stamp"] == 3 and c["invalid_header.stamp.sec"] == 1
    check_set(rig.estimate())


def _fuzzed(rig: Rig) -> st.SearchStrategy:
    def base_frame() -> PzrFrame:
        return frame(rig.next_stamp())

    def base_joints() -> JointState:
        return joints(rig.next_stamp())

    pads = st.lists(messages(TaxelPad, names=PAD_NAMES, max_size=70, overrides={
        "pressures": st.lists(field_values("float32"), min_size=0, max_size=70).map(lambda v: array.array("f", v))}),
        max_size=14)
    return st.one_of(
        messages(PzrFrame, names=PAD_NAMES, max_size=4),
        mutations(base_frame, ["header.stamp.sec", "header.stamp.nanosec", "pads"], overrides={"pads": pads}),
        messages(JointState, names=JOINT_NAMES, max_size=16),
        mutations(base_joints, names=JOINT_NAMES, max_size=16),
        mutations(base_joints, ["position", "velocity", "effort"], overrides={
            f: st.lists(field_values("float64"), min_size=14, max_size=14) for f in ("position", "velocity", "effort")}),
    )


def test_contact_estimator_survives_generated_frames_and_joint_states(rig):
    rig.estimate()

    @settings(max_examples=150, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(data=st.data())
    def run(data: st.DataObject) -> None:
        n0 = len(rig.got)
        msg = data.draw(_fuzzed(rig))
        (rig.send_frame if isinstance(msg, PzrFrame) else rig.send_joints)(msg)
        out = rig.estimate()
        for c in rig.got[n0:]:
            check_set(c)
        assert len(out.contacts) == 2

    run()
