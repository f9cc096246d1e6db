"""Node ``recorder``: record graph topics into a crash-safe rosbag2/MCAP folder.

The stand-in for ``ros2 bag record`` on this pip-installed ROS (no rosbag2_py): raw
(CDR) subscriptions, written as received with the node clock's time (sim time under
``use_sim_time``) by the crash-safe :class:`rsc_bag.writer.BagWriter`, committed every
``commit_period`` wall seconds, so a killed run keeps what was committed.
"""

from __future__ import annotations

import time

from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from rsc_bag.writer import BagWriter
from rsc_common.node_runtime import run_node
from rsc_common.params import ParameterRefused, ParamSpec, declare_parameters
from rsc_common.qos import overridable

#: Every topic of the closed-loop graph: (topic, type, qos kind).
GRAPH_TOPICS: tuple[tuple[str, str, str], ...] = (
    ("/clock", "rosgraph_msgs/msg/Clock", "clock"),
    ("/joint_states", "sensor_msgs/msg/JointState", "sensor"),
    ("/tactile/pze/raw", "rsc_msgs/msg/PzeChunk", "sensor"),
    ("/tactile/pze/features", "rsc_msgs/msg/PzeFeatures", "sensor"),
    ("/tactile/pzr/frames", "rsc_msgs/msg/PzrFrame", "sensor"),
    ("/contacts", "rsc_msgs/msg/ContactSet", "reliable"),
    ("/grasp/model", "rsc_msgs/msg/GraspModel", "reliable"),
    ("/slip/state", "rsc_msgs/msg/SlipState", "reliable"),
    ("/hand/torque_base", "rsc_msgs/msg/TorqueCommand", "reliable"),
    ("/hand/torque_command", "rsc_msgs/msg/TorqueCommand", "reliable"),
    ("/controller/status", "rsc_msgs/msg/ControllerStatus", "reliable"),
    ("/bench/state", "rsc_msgs/msg/BenchState", "reliable"),
    ("/viz/grasp", "visualization_msgs/msg/MarkerArray", "reliable"),  # when grasp_viz runs (Foxglove 3D)
    ("/diagnostics", "diagnostic_msgs/msg/DiagnosticArray", "reliable"),
)

PARAMS = (
    ParamSpec("output", "", "Bag folder to create (must not exist or be empty) [path].", read_only=True),
    ParamSpec(
        "topics",
        [t for t, _, _ in GRAPH_TOPICS],
        "Topics to record (absolute names, among the graph's topics).",
        read_only=True,
        list_type=str,
    ),
    ParamSpec("commit_period", 0.5, "Wall time between two durable commits [s].", low=0.01, high=60.0),
)


def _qos(kind: str) -> QoSProfile:
    # Deep queues: the recorder must keep up with 1 kHz streams without dropping.
    reliability = ReliabilityPolicy.RELIABLE if kind == "reliable" else ReliabilityPolicy.BEST_EFFORT
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=2000, reliability=reliability)


class RecorderNode(Node):
    def __init__(self) -> None:
        super().__init__("recorder")
        self.params = declare_parameters(self, PARAMS)
        known = {t: (ty, k) for t, ty, k in GRAPH_TOPICS}
        unknown = [t for t in self.params["topics"] if t not in known]
        if unknown:
            raise ParameterRefused(f"parameter 'topics': unknown topics {unknown}; known: {sorted(known)}")
        if not self.params["output"]:
            raise ParameterRefused("parameter 'output' must name the bag folder to create")
        topics = [(t, *known[t]) for t in self.params["topics"]]
        try:
            self.writer: BagWriter | None = BagWriter(self.params["output"], topics)
        except ValueError as exc:
            raise ParameterRefused(f"parameter 'output': {exc}") from exc
        self.counts = dict.fromkeys(self.params["topics"], 0)
        for topic, typename, kind in topics:
            pkg, _, name = typename.partition("/msg/")
            msg_type = getattr(__import__(f"{pkg}.msg", fromlist=[name]), name)
            self.create_subscription(msg_type, topic, lambda data, t=topic: self.on_message(t, data), _qos(kind), raw=True,
                                     qos_overriding_options=overridable())
        self.last_commit = time.monotonic()
        self.create_timer(0.05, self.maybe_commit)

    def on_message(self, topic: str, data: bytes) -> None:
        if self.writer is None:
            return
        self.writer.write(topic, self.get_clock().now().nanoseconds, data)
        self.counts[topic] += 1

    def maybe_commit(self) -> None:
        if self.writer is not None and time.monotonic() - self.last_commit >= self.params["commit_period"]:
            self.writer.commit()
            self.last_commit = time.monotonic()

    def destroy_node(self) -> None:
        if self.writer is not None:
            self.writer.close()
            self.writer = None
            self.get_logger().info("bag closed: " + ", ".join(f"{t} {n}" for t, n in self.counts.items()))
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(RecorderNode, args)
