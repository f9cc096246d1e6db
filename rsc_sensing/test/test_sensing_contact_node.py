"""The contact_estimator executable, as its own process, fed PzrFrame + JointState."""

from __future__ import annotations

import array

import numpy as np
import pinocchio as pin
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from sensor_msgs.msg import JointState

from rsc_common.conversions import sec_to_stamp, stamp_to_ns
from rsc_common.processes import start_node, stop_process, wait_for
from rsc_common.qos import RELIABLE, SENSOR
from rsc_description import JOINT_NAMES, PAD_NAMES, default_hand, urdf_path
from rsc_msgs.msg import ContactSet, PzrFrame, TaxelPad
from rsc_sensing.contact_synthetic import SyntheticContact, render_pad

PAD = default_hand().pad
Q = np.linspace(0.1, 0.6, len(JOINT_NAMES))
TRUTH = {"f1_distal": (0.002, -0.001), "f3_intermediate": (-0.0015, 0.0025)}


def taxel_pad(name: str, p: np.ndarray, rows: int = 8, cols: int = 8) -> TaxelPad:
    return TaxelPad(
        pad_name=name, link=name, rows=rows, cols=cols, pitch=PAD.pitch, pressures=array.array("f", p.ravel().tolist())
    )


def frame_msg(t: float, pads: list[TaxelPad]) -> PzrFrame:
    msg = PzrFrame(pads=pads)
    msg.header.stamp = sec_to_stamp(t)
    msg.header.frame_id = "palm"
    return msg


def good_pads() -> list[TaxelPad]:
    out = []
    for name in PAD_NAMES:
        contacts = [SyntheticContact(*TRUTH[name], 2.0, 0.0015)] if name in TRUTH else []
        out.append(taxel_pad(name, render_pad(PAD, contacts)))
    return out


def joints(t: float, q: np.ndarray = Q, names: tuple[str, ...] = JOINT_NAMES) -> JointState:
    msg = JointState(name=list(names), position=q.tolist(), velocity=[0.0] * len(q), effort=[0.0] * len(q))
    msg.header.stamp = sec_to_stamp(t)
    return msg


def test_node_publishes_expected_contact_set_and_reports_bad_inputs(tmp_path):
    log_path = tmp_path / "contact_estimator.log"
    # The frames are loaded from the first one, which the taxel tare would take for the zero.
    proc = start_node("rsc_sensing", "contact_estimator", ["-p", "max_joint_state_age:=0.05", "-p", "tare_max_kpa:=0.0"],
                      log_path=log_path)
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node("contact_estimator_test", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    got: dict[int, ContactSet] = {}
    node.create_subscription(ContactSet, "contacts", lambda m: got.__setitem__(stamp_to_ns(m.header.stamp), m), RELIABLE)
    pub_f = node.create_publisher(PzrFrame, "tactile/pzr/frames", SENSOR)
    pub_j = node.create_publisher(JointState, "joint_states", SENSOR)

    def exchange(frame: PzrFrame, joint_msgs: list[JointState], js_stamp: float | None = None) -> ContactSet:
        """Publish until a ContactSet for this frame arrives (that used ``js_stamp``, if given).

        Each retry is stamped 1 us later: the node drops a frame stamped like the previous
        one (a duplicate), and re-sent joint states likewise (the first one counts)."""
        key = stamp_to_ns(frame.header.stamp)
        js_ns = None if js_stamp is None else stamp_to_ns(sec_to_stamp(js_stamp))
        attempt = [0]

        def mine() -> list[ContactSet]:
            return [m for k, m in got.items() if key <= k < key + 10**6
                    and (js_ns is None or stamp_to_ns(m.joint_state_stamp) == js_ns)]

        def step() -> None:
            for j in joint_msgs:
                pub_j.publish(j)
            frame.header.stamp.sec, frame.header.stamp.nanosec = divmod(key + 1000 * attempt[0], 10**9)
            attempt[0] += 1
            pub_f.publish(frame)
            ex.spin_once(timeout_sec=0.05)

        assert wait_for(lambda: bool(mine()), 30.0, spin=step), f"no ContactSet for stamp {key} (joint state {js_ns})"
        return mine()[0]

    try:
        # 1. A good frame, joint states 10 ms apart around it: the one at its stamp (1.0 s)
        #    is used, not the one after it.
        out = exchange(
            frame_msg(1.0, good_pads()), [joints(0.99, Q + 0.2), joints(1.0), joints(1.01, Q - 0.2)], js_stamp=1.0
        )
        assert out.header.frame_id == "palm"
        assert stamp_to_ns(out.joint_state_stamp) == stamp_to_ns(sec_to_stamp(1.0))
        # The set carries the positions it was computed with (the grasp model's J uses them).
        assert list(out.joint_names) == list(JOINT_NAMES)
        np.testing.assert_array_equal(out.joint_positions, Q)
        assert list(out.dropped_pads) == [] and list(out.dropped_reasons) == []
        assert sorted(c.pad_name for c in out.contacts) == sorted(TRUTH)
        model = pin.buildModelFromUrdf(str(urdf_path()))
        data = model.createData()
        pin.framesForwardKinematics(model, data, Q)
        for c in out.contacts:
            u, s = TRUTH[c.pad_name]
            oMp = data.oMf[model.getFrameId(f"{c.pad_name}_pad")]
            p_true = oMp.act(PAD.surface_point(u, s))
            n_true = oMp.rotation @ PAD.surface_normal(s)
            p = np.array([c.position.x, c.position.y, c.position.z])
            n = np.array([c.normal.x, c.normal.y, c.normal.z])
            assert np.linalg.norm(p - p_true) < 2e-4
            assert np.degrees(np.arccos(min(1.0, float(n @ n_true)))) < 1.0
            assert c.link == c.pad_name
            assert 1.8 < c.force_estimate <= 2.0 and c.area > 0 and 0.0 < c.confidence <= 1.0

        # 2. Bad inputs: NaN taxel, wrong size, unknown name, missing pad, duplicate; plus a
        #    malformed joint state. Dropped and reported, the rest still estimated.
        pads = {tp.pad_name: tp for tp in good_pads()}
        nan = np.zeros(64)
        nan[10] = np.nan
        pads["f2_distal"] = taxel_pad("f2_distal", nan)
        pads["f2_proximal"] = taxel_pad("f2_proximal", np.zeros(63), rows=7, cols=9)
        del pads["f4_distal"]
        bad_list = [*pads.values(), taxel_pad("f7_distal", np.zeros(64)), pads["f4_proximal"]]
        broken_js = joints(1.01)
        broken_js.position = [0.0] * 3
        out = exchange(frame_msg(1.01, bad_list), [broken_js, joints(1.01)], js_stamp=1.01)
        reasons = dict(zip(out.dropped_pads, out.dropped_reasons, strict=True))
        assert set(reasons) == {"f2_distal", "f2_proximal", "f4_distal", "f4_proximal", "f7_distal"}
        assert "non-finite" in reasons["f2_distal"]
        assert "wrong size" in reasons["f2_proximal"]
        assert "missing" in reasons["f4_distal"]
        assert "duplicate" in reasons["f4_proximal"]
        assert "unknown pad" in reasons["f7_distal"]
        assert sorted(c.pad_name for c in out.contacts) == sorted(TRUTH)

        # 3. Stale joint states: the newest is 2 s older than the PzR stamp.
        out = exchange(frame_msg(3.0, good_pads()), [], js_stamp=1.01)
        assert list(out.contacts) == []
        assert list(out.dropped_pads) == list(PAD_NAMES)
        assert all("stale joint state" in r for r in out.dropped_reasons)
        assert list(out.joint_names) == [] and list(out.joint_positions) == []
        assert stamp_to_ns(out.joint_state_stamp) == stamp_to_ns(sec_to_stamp(1.01))

        assert proc.poll() is None, "the node died on bad input"
    finally:
        code = stop_process(proc)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    log = log_path.read_text()
    assert code == 0, log
    assert "dropped" in log and "joint state skipped: len(position) = 3: expected 14 (one per name)" in log


def test_node_refuses_off_threshold_above_on_threshold(tmp_path):
    log_path = tmp_path / "contact_estimator.log"
    proc = start_node("rsc_sensing", "contact_estimator", ["-p", "on_threshold_kpa:=2.0", "-p", "off_threshold_kpa:=3.0"],
                      log_path=log_path)
    try:
        code = proc.wait(timeout=30)
    finally:
        stop_process(proc)
    log = log_path.read_text()
    assert code == 2, log
    assert "off_threshold_kpa <= on_threshold_kpa" in log


def test_runtime_threshold_changes_are_validated_and_applied():
    from rclpy.parameter import Parameter

    from rsc_sensing.contact_estimator_node import ContactEstimatorNode

    ctx = Context()
    rclpy.init(context=ctx)
    try:
        node = ContactEstimatorNode(context=ctx)
        try:
            res = node.set_parameters([Parameter("off_threshold_kpa", value=10.0)])
            assert not res[0].successful and "off_threshold_kpa <= on_threshold_kpa" in res[0].reason
            assert node.estimator.config.off_threshold_kpa == 3.0
            res = node.set_parameters_atomically(
                [Parameter("on_threshold_kpa", value=12.0), Parameter("off_threshold_kpa", value=5.0)]
            )
            assert res.successful, res.reason
            assert node.estimator.config.on_threshold_kpa == 12.0
            assert node.estimator.config.off_threshold_kpa == 5.0
            res = node.set_parameters([Parameter("joint_buffer_size", value=5)])
            assert not res[0].successful and "read-only" in res[0].reason
            res = node.set_parameters([Parameter("response_time", value=-1.0)])
            assert not res[0].successful and "response_time" in res[0].reason
        finally:
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
