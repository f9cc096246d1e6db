"""grasp_viz: a grasp model and a controller status in, a MarkerArray out with the contacts,
normals, friction cones and the internal-force arrows scaled by alpha; a malformed model is
not drawn (and does not crash it). The README frame renders from the shipped bag."""

from __future__ import annotations

import numpy as np
from std_msgs.msg import Header
from visualization_msgs.msg import Marker, MarkerArray

from rsc_bringup.grasp_viz_node import GraspVizNode
from rsc_bringup.viz import FORCE_SCALE, frame_from_bag, render
from rsc_common.fuzz import InProcess
from rsc_common.qos import LATCHED
from rsc_description.kinematics import HandKinematics
from rsc_grasp_model import fixtures as fx
from rsc_grasp_model.grasp_model_node import model_message
from rsc_grasp_model.model import GraspModeler
from rsc_msgs.msg import ControllerStatus, GraspModel


def test_markers_of_a_model_and_a_status():
    kin = HandKinematics()
    grasp = fx.asymmetric_three_finger_grasp(kin)
    res = GraspModeler(kin).update(grasp.positions, grasp.normals, grasp.pads, grasp.q)
    with InProcess(GraspVizNode, {"rate": 50.0}) as h:
        mpub = h.publisher(GraspModel, "grasp/model", LATCHED)
        spub = h.publisher(ControllerStatus, "controller/status")
        got: list[MarkerArray] = h.collect(MarkerArray, "viz/grasp")
        assert h.wait(lambda: mpub.get_subscription_count() > 0 and spub.get_subscription_count() > 0)
        bad = model_message(res, Header(frame_id="palm"), 1)
        bad.contact_frames = bad.contact_frames[:-1]
        mpub.publish(bad)
        assert h.wait(lambda: h.node._warn.kinds["bad_model"] == 1, timeout=10.0)
        assert got == []
        mpub.publish(model_message(res, Header(frame_id="palm"), 1))
        f0 = np.tile([1.0, 0.0, 0.0], res.n) / np.sqrt(res.n)
        spub.publish(ControllerStatus(num_contacts=res.n, f0_star=f0.tolist(), alpha=5.0))
        assert h.wait(lambda: any(any(m.ns == "internal_force" for m in a.markers) for a in got), timeout=10.0)
    arr = next(a for a in got if any(m.ns == "internal_force" for m in a.markers))
    by_ns: dict[str, list[Marker]] = {}
    for m in arr.markers:
        by_ns.setdefault(m.ns, []).append(m)
    assert {len(by_ns[k]) for k in ("contacts", "normals", "friction_cones", "internal_force")} == {res.n}
    arrow = by_ns["internal_force"][0]
    a, b = (np.array([p.x, p.y, p.z]) for p in arrow.points)
    # alpha f0 along the normal: length alpha * |f0_i| * scale, direction the contact normal.
    assert abs(np.linalg.norm(b - a) - 5.0 / np.sqrt(res.n) * FORCE_SCALE) < 1e-9
    n0 = res.frames[0][:, 0]
    np.testing.assert_allclose((b - a) / np.linalg.norm(b - a), n0, atol=1e-9)
    assert all(m.header.frame_id == "palm" for m in arr.markers if m.action == Marker.ADD)


def test_a_frame_of_the_shipped_bag_renders(tmp_path):
    shapes, title = frame_from_bag("bags/closed_loop_tri_asym_10N_seed0", 1.15)
    assert {s.ns for s in shapes} >= {"contacts", "normals", "friction_cones", "internal_force", "object"}
    assert "alpha" in title
    render(shapes, str(tmp_path / "f.png"), title)
    assert (tmp_path / "f.png").stat().st_size > 10_000
