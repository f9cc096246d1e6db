"""Node ``slip_detector``: PzE feature frames + joint efforts in, slip state out.

Foundation version: declares the interface; the GRU core arrives with the
slip-detection work.
"""

from __future__ import annotations

from rclpy.node import Node
from sensor_msgs.msg import JointState

from rsc_common.node_runtime import run_node
from rsc_common.params import ParamSpec, declare_parameters
from rsc_common.qos import RELIABLE, SENSOR, overridable
from rsc_msgs.msg import PzeFeatures, SlipState

PARAMS = (
    ParamSpec("detector", "gru", "Which detector decides.", choices=("gru", "baseline"), read_only=True),
    ParamSpec("model_path", "", "GRU model file; empty = the model shipped in the package share folder.", read_only=True),
    ParamSpec("on_threshold", 0.6, "Slip probability that raises the flag [1].", low=0.0, high=1.0),
    ParamSpec("off_threshold", 0.4, "Slip probability below which the flag falls [1].", low=0.0, high=1.0),
)


class SlipDetectorNode(Node):
    def __init__(self) -> None:
        super().__init__("slip_detector")
        self.params = declare_parameters(self, PARAMS)
        self.pub = self.create_publisher(SlipState, "slip/state", RELIABLE, qos_overriding_options=overridable())
        self.create_subscription(PzeFeatures, "tactile/pze/features", self.on_features, SENSOR)
        self.create_subscription(JointState, "joint_states", self.on_joints, SENSOR)

    def on_joints(self, msg: JointState) -> None:
        pass

    def on_features(self, msg: PzeFeatures) -> None:
        pass


def main(args: list[str] | None = None) -> int:
    return run_node(SlipDetectorNode, args)
