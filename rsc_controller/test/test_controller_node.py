"""grasp_model and internal_force_controller as separate processes, fed from this one.

A contact set and slip states go in, torque commands come out; they must match the
cores' answer. Stopping the slip states must trip the watchdog.
"""

from __future__ import annotations

import numpy as np
import rclpy
from geometry_msgs.msg import Point, Vector3
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import QoSProfile, ReliabilityPolicy

from rsc_common.conversions import sec_to_stamp, stamp_to_ns
from rsc_common.processes import start_node, stop_process, wait_for
from rsc_common.qos import LATCHED, RELIABLE
from rsc_controller.qp import ProfileQP, QPStatus
from rsc_description import JOINT_NAMES
from rsc_description.kinematics import HandKinematics
from rsc_grasp_model import fixtures as fx
from rsc_grasp_model.model import GraspModeler
from rsc_msgs.msg import Contact, ContactSet, ControllerStatus, GraspModel, SlipState, TorqueCommand


def contact_set(t: float, grasp: fx.HandGrasp) -> ContactSet:
    msg = ContactSet()
    msg.header.stamp = sec_to_stamp(t)
    msg.header.frame_id = "palm"
    for p, n, pad in zip(grasp.positions, grasp.normals, grasp.pads, strict=True):
        msg.contacts.append(
            Contact(pad_name=pad, link=pad, position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
                    normal=Vector3(x=float(n[0]), y=float(n[1]), z=float(n[2])), confidence=1.0)
        )
    msg.joint_names = list(JOINT_NAMES)  # the configuration of the positions (grasp model's J)
    msg.joint_positions = grasp.q.tolist()
    return msg


def slip_state(t: float, slip: bool) -> SlipState:
    msg = SlipState(detector="baseline", slip=slip, confidence=1.0, slip_duration=0.1 if slip else 0.0)
    msg.header.stamp = sec_to_stamp(t)
    return msg


def test_controller_two_processes_match_cores_and_watchdog_trips() -> None:
    kin = HandKinematics()
    grasp = fx.asymmetric_three_finger_grasp(kin)
    tau_base = np.where([n.endswith("_j1") for n in JOINT_NAMES], 0.3, 0.0)
    timeout = 0.3
    gm = start_node("rsc_grasp_model", "grasp_model", ["-p", "publish_rate:=50.0"])
    ctrl = start_node(
        "rsc_controller", "internal_force_controller",
        ["-p", f"watchdog_timeout:={timeout}", "-p", "alpha_rate:=20.0", "-p", "alpha_limit:=5.0",
         "-p", "stale_hold:=0.3", "-p", "stale_decay_rate:=1000.0"],
    )
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node("controller_test", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    cmds: list[TorqueCommand] = []
    status: list[ControllerStatus] = []
    deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    node.create_subscription(TorqueCommand, "hand/torque_command", cmds.append, deep)
    node.create_subscription(ControllerStatus, "controller/status", status.append, deep)
    pub_c = node.create_publisher(ContactSet, "contacts", RELIABLE)
    pub_s = node.create_publisher(SlipState, "slip/state", RELIABLE)
    pub_b = node.create_publisher(TorqueCommand, "hand/torque_base", RELIABLE)
    t = [10.0]
    last_slip = [0.0]
    slip_ns: set[int] = set()

    def feed(slip: bool | None, contacts: bool = True) -> None:
        t[0] += 0.01
        if contacts:
            pub_c.publish(contact_set(t[0], grasp))
        base = TorqueCommand(joint_names=list(JOINT_NAMES), effort=tau_base.tolist(), source="upstream")
        base.header.stamp = sec_to_stamp(t[0])
        pub_b.publish(base)
        if slip is not None:
            # Slip stamps differ from tau_base stamps, so a command tells which drove it.
            ts = t[0] - 0.0001
            pub_s.publish(slip_state(ts, slip))
            slip_ns.add(stamp_to_ns(sec_to_stamp(ts)))
            last_slip[0] = ts
        drain()

    def drain() -> None:
        # Take every pending message (one spin_once runs one callback): the nodes answer
        # each input with a command and a status, queues must not overflow.
        ex.spin_once(timeout_sec=0.01)
        for _ in range(50):
            before = len(cmds) + len(status)
            ex.spin_once(timeout_sec=0.0)
            if len(cmds) + len(status) == before:
                break

    ref = GraspModeler(kin).update(grasp.positions, grasp.normals, grasp.pads, grasp.q)
    prof = ProfileQP().solve(ref.V, ref.J, ref.tau_min, ref.tau_max)
    assert prof.status == QPStatus.SOLVED
    try:
        # 0. Malformed grasp models (wrong matrix size, NaN) are skipped, not fatal.
        pub_m = node.create_publisher(GraspModel, "grasp/model", LATCHED)
        bad = GraspModel(num_contacts=2, num_joints=14, controllable_dim=1, joint_names=list(JOINT_NAMES),
                         contact_links=["f1_distal", "f3_distal"], grasp_matrix=[0.0] * 5)
        nan_model = GraspModel(num_contacts=0, num_joints=14, controllable_dim=0, joint_names=list(JOINT_NAMES),
                               tau_min=[float("nan")] * 14, tau_max=[1.0] * 14)
        for _ in range(20):
            pub_m.publish(bad)
            pub_m.publish(nan_model)
            drain()
        assert ctrl.poll() is None

        # 1. Slip flagged: alpha grows, the command is tau_base + alpha J^T f0* of the cores.
        def reinforced() -> bool:
            return any(s.alpha > 0.5 and s.qp_status == ControllerStatus.QP_SOLVED and not s.watchdog_active
                       for s in status)

        assert wait_for(reinforced, 60.0, spin=lambda: feed(True)), "no reinforcement seen"
        drain()
        by_stamp: dict[int, list[TorqueCommand]] = {}
        for c in cmds:
            by_stamp.setdefault(stamp_to_ns(c.header.stamp), []).append(c)
        # Status and command of one cycle share the stamp; compare the newest pairs.
        pairs = [(s, by_stamp[stamp_to_ns(s.header.stamp)]) for s in status
                 if s.alpha > 0.5 and not s.watchdog_active and stamp_to_ns(s.header.stamp) in by_stamp]
        assert pairs, "no torque command with the stamp of a reinforcing status"
        # One command per cycle: while the slip state is fresh each command answers one
        # slip state (its stamp) and a tau_base alone publishes nothing.
        fresh = [stamp_to_ns(s.header.stamp) for s in status if not s.watchdog_active]
        assert fresh and all(k in slip_ns and len(by_stamp.get(k, [])) == 1 for k in fresh)
        st, match = pairs[-1]
        assert st.mode == "internal_force" and st.slip and st.num_contacts == 3
        np.testing.assert_allclose(st.f0_star, prof.f0, atol=1e-6)
        np.testing.assert_allclose(st.delta_tau, st.alpha * (ref.J.T @ prof.f0), atol=1e-6)
        expected = np.clip(tau_base + np.asarray(st.delta_tau), ref.tau_min, ref.tau_max)
        assert any(np.allclose(c.effort, expected, atol=1e-9) for c in match)
        # delta_effort is what RSC adds on top of tau_base (after the clamp), for every command.
        for c in cmds:
            np.testing.assert_allclose(np.asarray(c.delta_effort), np.asarray(c.effort) - tau_base, atol=1e-12)
        assert any(np.abs(np.asarray(c.delta_effort)).max() > 0 for c in match)
        assert list(match[0].joint_names) == list(JOINT_NAMES) and match[0].source == "rsc:internal_force"
        # The object wrench of the commanded force increment is zero.
        assert np.linalg.norm(ref.G @ (st.alpha * np.asarray(st.f0_star))) < 1e-6
        assert all(np.all(np.asarray(c.effort) <= ref.tau_max) and np.all(np.asarray(c.effort) >= ref.tau_min)
                   for c in cmds)

        # 2. Slip states stop (contacts and tau_base keep coming): the watchdog trips and
        #    says why; the reinforcement is held (stale_hold), then decays to tau_base.
        n_before = len(status)

        def tripped() -> bool:
            return any(s.watchdog_active and "slip state" in s.watchdog_reason for s in status[n_before:])

        assert wait_for(tripped, 30.0, spin=lambda: feed(None)), "watchdog did not trip"
        trip = next(s for s in status[n_before:] if s.watchdog_active)
        assert trip.alpha > 0.5, "the reinforcement was dropped at the trip instead of held"
        assert wait_for(lambda: status[-1].watchdog_active and status[-1].alpha == 0.0, 30.0,
                        spin=lambda: feed(None)), "the held reinforcement never decayed"
        cmds.clear()
        wait_for(lambda: len(cmds) >= 3, 10.0, spin=lambda: feed(None))
        assert cmds and all(np.allclose(c.effort, tau_base, atol=1e-12) for c in cmds[-3:])
        st = status[-1]
        assert st.watchdog_active and st.alpha == 0.0
        # No fresh slip state: commands carry the tau_base stamps, newer than any slip state.
        assert stamp_to_ns(cmds[-1].header.stamp) > stamp_to_ns(sec_to_stamp(last_slip[0]))

        # 3. Slip states again, but no more contact sets: grasp_model stops republishing
        #    (contact_timeout), the model goes stale, the watchdog says so.
        n_before = len(status)

        def model_stale() -> bool:
            return any(s.watchdog_active and "grasp model is" in s.watchdog_reason for s in status[n_before:])

        assert wait_for(model_stale, 30.0, spin=lambda: feed(True, contacts=False)), "stale model not detected"
        assert gm.poll() is None and ctrl.poll() is None
    finally:
        node.destroy_node()
        rclpy.shutdown(context=ctx)
        codes = (stop_process(ctrl), stop_process(gm))
    assert codes == (0, 0)
