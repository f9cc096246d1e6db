"""grasp_model in-process: joint positions outside the hand's limits, contacts off the hand
and bad stamps are refused with a reason; hypothesis-generated contact sets (their joint
positions too) leave a node whose next valid set gives a finite, controllable model."""

from __future__ import annotations

import numpy as np
import pytest
from geometry_msgs.msg import Point, Vector3
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rsc_common.conversions import NSEC_PER_SEC, stamp_to_ns
from rsc_common.fuzz import (
    InProcess,
    field_values,
    messages,
    mutations,
    non_finite_fields,
    reliable_overrides,
)
from rsc_common.validation import MAX_STAMP_SEC
from rsc_description import JOINT_NAMES, PAD_NAMES
from rsc_description.kinematics import HandKinematics
from rsc_grasp_model import fixtures as fx
from rsc_grasp_model.grasp_model_node import GraspModelNode
from rsc_msgs.msg import Contact, ContactSet, GraspModel

PARAMS = {**reliable_overrides(("/contacts", "subscription"), ("/grasp/model", "publisher")),
          "qos_overrides./grasp/model.publisher.durability": "volatile"}
GRASP = fx.four_finger_grasp(HandKinematics())


def contact_set(stamp_ns: int, positions=GRASP.positions, normals=GRASP.normals, pads=GRASP.pads,
                q: np.ndarray = GRASP.q) -> ContactSet:
    msg = ContactSet()
    msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp_ns, NSEC_PER_SEC)
    msg.header.frame_id = "palm"
    for p, n, pad in zip(positions, normals, pads, strict=True):
        msg.contacts.append(Contact(pad_name=pad, link=pad, position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                                    normal=Vector3(x=float(n[0]), y=float(n[1]), z=float(n[2])), confidence=1.0))
    msg.joint_names = list(JOINT_NAMES)
    msg.joint_positions = np.asarray(q, float).tolist()
    return msg


class Rig:
    def __init__(self, h: InProcess) -> None:
        self.h = h
        self.node: GraspModelNode = h.node
        self.cpub = h.publisher(ContactSet, "contacts")
        self.got: list[GraspModel] = h.collect(GraspModel, "grasp/model")
        self.c_handled = h.count_calls("contacts")
        self.c_sent = 0
        self.t = NSEC_PER_SEC
        assert h.wait(lambda: self.cpub.get_subscription_count() > 0 and self.node.pub.get_subscription_count() > 0)

    def send_set(self, msg: ContactSet) -> None:
        self.c_sent += 1
        self.cpub.publish(msg)
        assert self.h.wait(lambda: self.c_handled[0] >= self.c_sent), "contact set never reached the node"

    def next_stamp(self) -> int:
        self.t = max(self.t, self.node._set_stamps.last_ns or 0) + 10_000_000
        if self.t > (MAX_STAMP_SEC - 10) * NSEC_PER_SEC:
            self.t = NSEC_PER_SEC
        return self.t

    def model(self, msg: ContactSet | None = None) -> GraspModel:
        t = self.next_stamp() if msg is None else stamp_to_ns(msg.header.stamp)
        msg = msg or contact_set(t)
        n0 = len(self.got)
        self.send_set(msg)
        assert self.h.wait(lambda: any(stamp_to_ns(m.header.stamp) == t for m in self.got[n0:])), self.node.counts
        return next(m for m in self.got[n0:] if stamp_to_ns(m.header.stamp) == t)


def check_model(m: GraspModel) -> None:
    assert non_finite_fields(m) == [], non_finite_fields(m)
    assert len(m.contact_positions) == 3 * m.num_contacts and len(m.tau_max) == m.num_joints


@pytest.fixture
def rig():
    with InProcess(GraspModelNode, PARAMS) as h:
        yield Rig(h)


def test_joint_positions_outside_the_hand_limits_are_refused(rig):
    good = rig.model()
    assert good.controllable
    for value in (1e300, np.nan, -3.0):
        q = GRASP.q.copy()
        q[1] = value
        out = rig.model(contact_set(rig.next_stamp(), q=q))
        check_model(out)
        assert not out.graspable and f"position[{JOINT_NAMES[1]!r}]" in out.reason, out.reason
    assert rig.node.counts["invalid_joint_position"] == 3
    out = rig.model()
    check_model(out)
    assert out.controllable and np.allclose(out.hand_jacobian, good.hand_jacobian)


def test_contacts_off_the_hand_and_bad_stamps(rig):
    t_ok = stamp_to_ns(rig.model().header.stamp)
    far = GRASP.positions.copy()
    far[1] = [1e300, 0.0, 0.0]
    out = rig.model(contact_set(rig.next_stamp(), positions=far))
    check_model(out)
    assert not out.graspable and "contacts[1].position" in out.reason
    for ns in (0, t_ok, t_ok - 10**8):
        rig.send_set(contact_set(ns))
    neg = contact_set(0)
    neg.header.stamp.sec = -100
    rig.send_set(neg)
    c = rig.node.counts
    assert c["invalid_header.stamp"] == 3 and c["invalid_header.stamp.sec"] == 1
    assert rig.model().controllable


def _fuzzed(rig: Rig) -> st.SearchStrategy:
    def base_set() -> ContactSet:
        return contact_set(rig.next_stamp())

    contacts = st.lists(messages(Contact, names=PAD_NAMES), max_size=6)
    return st.one_of(
        messages(ContactSet, names=PAD_NAMES + JOINT_NAMES, max_size=3),
        mutations(base_set, ["header.stamp.sec", "header.stamp.nanosec", "header.frame_id", "contacts"],
                  overrides={"contacts": contacts}, names=["palm", "world"]),
        mutations(base_set, ["joint_names", "joint_positions"], names=JOINT_NAMES, max_size=16),
        mutations(base_set, ["joint_positions"], overrides={
            "joint_positions": st.lists(field_values("float64"), min_size=14, max_size=14)}),
    )


def test_grasp_model_survives_generated_sets_and_their_joint_positions(rig):
    rig.model()

    @settings(max_examples=150, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(data=st.data())
    def run(data: st.DataObject) -> None:
        n0 = len(rig.got)
        msg = data.draw(_fuzzed(rig))
        rig.send_set(msg)
        out = rig.model()
        for m in rig.got[n0:]:
            check_model(m)
        assert out.controllable, out.reason

    run()
