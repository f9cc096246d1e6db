"""The grasp_model executable as its own process: contact sets (with their joint positions) in, models out."""

from __future__ import annotations

import math

import numpy as np
import rclpy
from geometry_msgs.msg import Point, Vector3
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from rsc_common.conversions import matrix_from, sec_to_stamp, stamp_to_ns
from rsc_common.processes import start_node, stop_process, wait_for
from rsc_common.qos import LATCHED, RELIABLE
from rsc_description import JOINT_NAMES
from rsc_description.kinematics import HandKinematics
from rsc_grasp_model import fixtures as fx
from rsc_grasp_model.model import GraspModeler
from rsc_msgs.msg import Contact, ContactSet, GraspModel


def contact_set(t: float, positions, normals, pads, frame: str = "palm", q: np.ndarray | None = None) -> ContactSet:
    msg = ContactSet()
    msg.header.stamp = sec_to_stamp(t)
    msg.header.frame_id = frame
    for p, n, pad in zip(positions, normals, pads, strict=True):
        msg.contacts.append(
            Contact(pad_name=pad, link=pad, position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                    normal=Vector3(x=float(n[0]), y=float(n[1]), z=float(n[2])), confidence=1.0)
        )
    if q is not None:
        msg.joint_names = list(JOINT_NAMES)
        msg.joint_positions = [float(v) for v in q]
    return msg


def test_grasp_model_node_publishes_models_and_survives_bad_sets(tmp_path) -> None:
    log_path = tmp_path / "grasp_model.log"
    proc = start_node("rsc_grasp_model", "grasp_model", ["-p", "publish_rate:=20.0"], log_path=log_path)
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node("grasp_model_test", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    got: dict[int, GraspModel] = {}
    node.create_subscription(GraspModel, "grasp/model", lambda m: got.__setitem__(stamp_to_ns(m.header.stamp), m), LATCHED)
    pub_c = node.create_publisher(ContactSet, "contacts", RELIABLE)
    kin = HandKinematics()
    grasp = fx.four_finger_grasp(kin)

    def cs(t: float, positions, normals, pads, frame: str = "palm") -> ContactSet:
        return contact_set(t, positions, normals, pads, frame, q=grasp.q)

    def exchange(msg: ContactSet, want=lambda m: True) -> GraspModel:
        """Publish ``msg`` until its model comes back; each retry 1 us later (the node
        drops a contact set stamped like the previous one: a duplicate)."""
        t0 = stamp_to_ns(msg.header.stamp)
        attempt = [0]

        def mine() -> list[GraspModel]:
            return [m for k, m in got.items() if t0 <= k < t0 + 10**6 and want(m)]

        def step() -> None:
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t0 + 1000 * attempt[0], 10**9)
            attempt[0] += 1
            pub_c.publish(msg)
            ex.spin_once(timeout_sec=0.05)

        assert wait_for(lambda: bool(mine()), 30.0, spin=step), f"no model for stamp {t0}"
        return mine()[0]

    try:
        # 1. A good set: the published model is the core's answer, stamped with the set.
        msg = cs(2.0, grasp.positions, grasp.normals, grasp.pads)
        out = exchange(msg, want=lambda m: m.controllable)
        ref = GraspModeler(kin).update(grasp.positions, grasp.normals, grasp.pads, grasp.q)
        n, m, k = out.num_contacts, out.num_joints, out.controllable_dim
        assert (n, m, k) == (4, 14, ref.k) and out.uncontrollable_dim == ref.uncontrollable_dim
        assert out.graspable and out.controllable and out.reason == ""
        assert out.header.frame_id == "palm" and list(out.joint_names) == list(JOINT_NAMES)
        assert list(out.contact_pads) == grasp.pads
        G = matrix_from(out.grasp_matrix, 6, 3 * n, "G")
        J = matrix_from(out.hand_jacobian, 3 * n, m, "J")
        V = matrix_from(out.controllable_basis, 3 * n, k, "V")
        np.testing.assert_allclose(G, ref.G, atol=1e-12)
        np.testing.assert_allclose(J, ref.J, atol=1e-12)
        np.testing.assert_allclose(V @ V.T, ref.V @ ref.V.T, atol=1e-10)
        np.testing.assert_allclose(out.tau_max, kin.tau_max)
        # [ms] of the update: no 4-contact update takes under a microsecond (a time in
        # seconds would), nor a second.
        assert 1e-3 < out.compute_time_ms < 1e3
        version = out.contact_set_version

        # 2. The same set again at a later stamp: republished, same version.
        out = exchange(cs(2.1, grasp.positions, grasp.normals, grasp.pads))
        assert out.contact_set_version == version

        # 3. Sets that cannot give a model: published, graspable = false, with the reason.
        one = cs(3.0, grasp.positions[:1], grasp.normals[:1], grasp.pads[:1])
        out = exchange(one)
        assert not out.graspable and not out.controllable and "at least 2 contacts" in out.reason
        assert out.contact_set_version > version
        p_col = np.array([[0.02, 0.0, 0.1], [0.0, 0.0, 0.1], [-0.02, 0.0, 0.1]])
        n_col = np.array([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
        out = exchange(cs(3.1, p_col, n_col, ["f1_distal", "f2_distal", "f3_distal"]))
        assert not out.graspable and "collinear" in out.reason
        bad = grasp.positions.copy()
        bad[2, 1] = math.nan
        out = exchange(cs(3.2, bad, grasp.normals, grasp.pads))
        assert not out.graspable and "contact 2 position is not finite" in out.reason
        out = exchange(cs(3.3, grasp.positions, grasp.normals, grasp.pads, frame="world"))
        assert not out.graspable and "frame 'world'" in out.reason
        unknown = cs(3.4, grasp.positions[:2], grasp.normals[:2], ["f1_distal", "f9_distal"])
        out = exchange(unknown)
        assert not out.graspable and "f9_distal" in out.reason

        # 4. Still alive and correct afterwards.
        out = exchange(cs(4.0, grasp.positions, grasp.normals, grasp.pads), want=lambda m: m.controllable)
        assert out.graspable and out.controllable

        # 5. The model's J is built at the joint positions its contact set carries; a set
        #    whose positions are malformed or outside the hand's limits is refused with
        #    the reason; a set without positions gives G and no controllable direction.
        q2 = grasp.q.copy()
        q2[1] += 0.05
        ref2 = GraspModeler(kin).update(grasp.positions, grasp.normals, grasp.pads, q2)
        out = exchange(contact_set(5.0, grasp.positions, grasp.normals, grasp.pads, q=q2), want=lambda m: m.controllable)
        J = matrix_from(out.hand_jacobian, 3 * out.num_contacts, out.num_joints, "J")
        np.testing.assert_allclose(J, ref2.J, atol=1e-12)
        short = contact_set(5.1, grasp.positions, grasp.normals, grasp.pads, q=grasp.q)
        short.joint_positions = [0.0] * 3
        out = exchange(short)
        assert not out.graspable and "len(position) = 3: expected 14 (one per name)" in out.reason
        wild = grasp.q.copy()
        wild[4] = 7.0
        out = exchange(contact_set(5.2, grasp.positions, grasp.normals, grasp.pads, q=wild))
        assert not out.graspable and JOINT_NAMES[4] in out.reason and "7.0" in out.reason
        out = exchange(contact_set(5.3, grasp.positions, grasp.normals, grasp.pads))
        assert out.graspable and not out.controllable and "no joint positions" in out.reason
        assert not np.allclose(ref2.J, ref.J)
        assert proc.poll() is None
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        code = stop_process(proc)
    log = log_path.read_text()
    assert code == 0, log
    assert "contact set refused, its joint_positions: len(position) = 3: expected 14 (one per name)" in log
