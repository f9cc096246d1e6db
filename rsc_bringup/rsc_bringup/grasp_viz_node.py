"""Node ``grasp_viz``: ``visualization_msgs/MarkerArray`` on ``viz/grasp`` (frame "palm").

Subscribes ``grasp/model`` (contacts and frames), ``controller/status`` (the profile f0*
and alpha) and, when a simulator runs, ``bench/state`` (the object's pose). Publishes at
most ``rate`` times a second (steady clock) the markers of :func:`rsc_bringup.viz.grasp_markers`:
contact points, normals, friction cones (assumed ``friction``), the internal-force
increment alpha f0* per contact (red arrows, 2 mm per newton) and the object. Not part of
the experiments' graph (it costs CPU): ``./rsc graph run closed_loop --viz``, or
``viz:=true`` with ros2 launch; RViz or Foxglove (``foxglove/rsc_grasp.json``) show it.
"""

from __future__ import annotations

from typing import Any

import numpy as np
from builtin_interfaces.msg import Duration
from geometry_msgs.msg import Point
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from visualization_msgs.msg import Marker, MarkerArray

from rsc_bringup.viz import grasp_markers, object_of_scenario, placed
from rsc_common.conversions import stamp_to_sec
from rsc_common.diagnostics import attach as attach_diagnostics
from rsc_common.node_runtime import run_node
from rsc_common.params import ParamSpec, declare_parameters
from rsc_common.qos import LATCHED, RELIABLE
from rsc_common.warnings import ThrottledWarner
from rsc_msgs.msg import BenchState, ControllerStatus, GraspModel

PARAMS = (
    ParamSpec("rate", 10.0, "Largest publication rate of the markers [Hz].", low=0.1, high=100.0),
    ParamSpec("friction", 0.4, "Friction coefficient drawn as the cones (assumed, not measured) [1].", low=0.0,
              high=5.0),
    ParamSpec("warn_period", 5.0, "Shortest interval between two warnings of one kind [s].", low=0.0, high=3600.0),
)
_KIND = {"sphere": Marker.SPHERE, "arrow": Marker.ARROW, "triangles": Marker.TRIANGLE_LIST,
         "cylinder": Marker.CYLINDER, "box": Marker.CUBE}


class GraspVizNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("grasp_viz", **kwargs)
        self.params = declare_parameters(self, PARAMS)
        self._warn = ThrottledWarner(self, lambda: self.params["warn_period"])
        self.model: GraspModel | None = None
        self.status: ControllerStatus | None = None
        self.bench: BenchState | None = None
        self._object: dict | None = None
        self._scenario = ""
        self._n_last = 0
        self.pub = self.create_publisher(MarkerArray, "viz/grasp", 10)
        self.create_subscription(GraspModel, "grasp/model", self.on_model, LATCHED)
        self.create_subscription(ControllerStatus, "controller/status", self.on_status, RELIABLE)
        self.create_subscription(BenchState, "bench/state", self.on_bench, RELIABLE)
        self.create_timer(1.0 / float(self.params["rate"]), self.publish,
                          clock=Clock(clock_type=ClockType.STEADY_TIME))
        self.diag = attach_diagnostics(self, ["grasp/model", "controller/status"], self._warn,
                                       unpaced=["grasp/model", "controller/status"])

    def on_model(self, msg: GraspModel) -> None:
        self.diag.health.received("grasp/model", stamp_to_sec(msg.header.stamp))
        n = int(msg.num_contacts)
        if len(msg.contact_positions) != 3 * n or len(msg.contact_frames) != 9 * n:
            self._warn("bad_model", f"grasp model with {n} contacts but {len(msg.contact_positions)} position and "
                       f"{len(msg.contact_frames)} frame values: not drawn")
            return
        if not (np.isfinite(msg.contact_positions).all() and np.isfinite(msg.contact_frames).all()):
            self._warn("bad_model", "grasp model with non-finite contact positions or frames: not drawn")
            return
        self.model = msg

    def on_status(self, msg: ControllerStatus) -> None:
        self.diag.health.received("controller/status", stamp_to_sec(msg.header.stamp))
        self.status = msg

    def on_bench(self, msg: BenchState) -> None:
        self.bench = msg
        if msg.scenario != self._scenario:
            self._scenario = msg.scenario
            self._object = object_of_scenario(msg.scenario)

    def publish(self) -> None:
        if self.model is None:
            return
        m, s = self.model, self.status
        f0 = np.asarray(s.f0_star) if s is not None and s.num_contacts == m.num_contacts else None
        alpha = float(s.alpha) if s is not None and np.isfinite(s.alpha) else 0.0
        shapes = grasp_markers(np.asarray(m.contact_positions), np.asarray(m.contact_frames), f0, alpha,
                               float(self.params["friction"]),
                               placed(self._object, self.bench.object_pose) if self.bench is not None else None)
        out = MarkerArray()
        out.markers.append(Marker(action=Marker.DELETEALL))  # contacts come and go
        stamp = m.header.stamp
        for sh in shapes:
            mk = Marker(ns=sh.ns, id=sh.id, type=_KIND[sh.kind], action=Marker.ADD)
            mk.header.frame_id = m.header.frame_id or "palm"
            mk.header.stamp = stamp
            mk.lifetime = Duration(sec=1)
            mk.pose.orientation.w = 1.0
            if sh.kind in ("arrow", "triangles"):
                mk.points = [Point(x=float(a), y=float(b), z=float(c)) for a, b, c in sh.points]
            else:
                mk.pose.position.x, mk.pose.position.y, mk.pose.position.z = (float(v) for v in sh.position)
                (mk.pose.orientation.x, mk.pose.orientation.y, mk.pose.orientation.z,
                 mk.pose.orientation.w) = (float(v) for v in sh.orientation)
            mk.scale.x, mk.scale.y, mk.scale.z = (float(v) for v in sh.scale)
            mk.color.r, mk.color.g, mk.color.b, mk.color.a = sh.color
            out.markers.append(mk)
        self.pub.publish(out)


def main(args: list[str] | None = None) -> int:
    return run_node(GraspVizNode, args)
