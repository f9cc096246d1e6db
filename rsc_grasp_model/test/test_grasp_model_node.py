"""The grasp_model executable as its own process: contact sets + joint states in, models out."""

from __future__ import annotations

import math

import numpy as np
import rclpy
from geometry_msgs.msg import Point, Vector3
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from rsc_common.conversions import matrix_from, sec_to_stamp, stamp_to_ns
from rsc_common.processes import start_node, stop_process, wait_for
from rsc_common.qos import LATCHED, RELIABLE, SENSOR
from rsc_description import JOINT_NAMES
from rsc_description.kinematics import HandKinematics
from rsc_grasp_model import fixtures as fx
from rsc_grasp_model.model import GraspModeler
from rsc_msgs.msg import Contact, ContactSet, GraspModel


def contact_set(t: float, positions, normals, pads, frame: str = "palm") -> ContactSet:
    msg = ContactSet()
    msg.header.stamp = sec_to_stamp(t)
    msg.header.frame_id = frame
    for p, n, pad in zip(positions, normals, pads, strict=True):
        msg.contacts.append(
            Contact(pad_name=pad, link=pad, position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                    normal=Vector3(x=float(n[0]), y=float(n[1]), z=float(n[2])), confidence=1.0)
        )
    return msg


def joint_state(t: float, q: np.ndarray) -> JointState:
    msg = JointState(name=list(JOINT_NAMES), position=q.tolist())
    msg.header.stamp = sec_to_stamp(t)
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
    pub_j = node.create_publisher(JointState, "joint_states", SENSOR)
    kin = HandKinematics()
    grasp = fx.four_finger_grasp(kin)

    def exchange(msg: ContactSet, q: np.ndarray | None = grasp.q, want=lambda m: True) -> GraspModel:
        """Publish ``msg`` until its model comes back; each retry 1 us later (the node
        drops a contact set stamped like the previous one: a duplicate)."""
        t0 = stamp_to_ns(msg.header.stamp)
        attempt = [0]

        def mine() -> list[GraspModel]:
            return [m for k, m in got.items() if t0 <= k < t0 + 10**6 and want(m)]

        def step() -> None:
            if q is not None:
                pub_j.publish(joint_state(1.0, q))
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(t0 + 1000 * attempt[0], 10**9)
            attempt[0] += 1
            pub_c.publish(msg)
            ex.spin_once(timeout_sec=0.05)

        assert wait_for(lambda: bool(mine()), 30.0, spin=step), f"no model for stamp {t0}"
        return mine()[0]

    try:
        # 1. A good set: the published model is the core's answer, stamped with the set.
        msg = contact_set(2.0, grasp.positions, grasp.normals, grasp.pads)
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
        out = exchange(contact_set(2.1, grasp.positions, grasp.normals, grasp.pads))
        assert out.contact_set_version == version

        # 3. Sets that cannot give a model: published, graspable = false, with the reason.
        one = contact_set(3.0, grasp.positions[:1], grasp.normals[:1], grasp.pads[:1])
        out = exchange(one)
        assert not out.graspable and not out.controllable and "at least 2 contacts" in out.reason
        assert out.contact_set_version > version
        p_col = np.array([[0.02, 0.0, 0.1], [0.0, 0.0, 0.1], [-0.02, 0.0, 0.1]])
        n_col = np.array([[-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]])
        out = exchange(contact_set(3.1, p_col, n_col, ["f1_distal", "f2_distal", "f3_distal"]))
        assert not out.graspable and "collinear" in out.reason
        bad = grasp.positions.copy()
        bad[2, 1] = math.nan
        out = exchange(contact_set(3.2, bad, grasp.normals, grasp.pads))
        assert not out.graspable and "contact 2 position is not finite" in out.reason
        out = exchange(contact_set(3.3, grasp.positions, grasp.normals, grasp.pads, frame="world"))
        assert not out.graspable and "frame 'world'" in out.reason
        unknown = contact_set(3.4, grasp.positions[:2], grasp.normals[:2], ["f1_distal", "f9_distal"])
        out = exchange(unknown)
        assert not out.graspable and "f9_distal" in out.reason

        # 4. Still alive and correct afterwards.
        out = exchange(contact_set(4.0, grasp.positions, grasp.normals, grasp.pads), want=lambda m: m.controllable)
        assert out.graspable and out.controllable

        # 5. The model follows the joint state stamped at or before its contact set (taken
        #    when it is computed); a malformed one is skipped with a warning.
        q2 = grasp.q.copy()
        q2[1] += 0.05
        ref2 = GraspModeler(kin).update(grasp.positions, grasp.normals, grasp.pads, q2)
        broken = joint_state(4.5, q2)
        broken.position = [0.0] * 3

        def uses_q2(m: GraspModel) -> bool:
            J = matrix_from(m.hand_jacobian, 3 * m.num_contacts, m.num_joints, "J")
            return bool(np.allclose(J, ref2.J, atol=1e-12))

        set5 = contact_set(5.0, grasp.positions, grasp.normals, grasp.pads)
        key5 = stamp_to_ns(set5.header.stamp)
        n5 = [0]

        def step5() -> None:
            pub_j.publish(broken)
            pub_j.publish(joint_state(4.5, q2))
            set5.header.stamp.sec, set5.header.stamp.nanosec = divmod(key5 + 1000 * n5[0], 10**9)  # no duplicate
            n5[0] += 1
            pub_c.publish(set5)
            ex.spin_once(timeout_sec=0.05)

        assert wait_for(lambda: any(k >= key5 and uses_q2(m) for k, m in got.items()), 30.0, spin=step5), \
            "model did not follow q2"
        assert not np.allclose(ref2.J, ref.J)
        assert proc.poll() is None
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        code = stop_process(proc)
    log = log_path.read_text()
    assert code == 0, log
    assert "joint state skipped: len(position) = 3: expected 14 (one per name)" in log
