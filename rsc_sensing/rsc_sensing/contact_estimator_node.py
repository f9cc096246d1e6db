"""Node ``contact_estimator``: PzR taxel frames + joint states in, contact set out.

Foundation version: declares the interface; the estimation core arrives with the
contact-estimation work.
"""

from __future__ import annotations

from rclpy.node import Node
from sensor_msgs.msg import JointState

from rsc_common.node_runtime import run_node
from rsc_common.params import ParamSpec, declare_parameters
from rsc_common.qos import RELIABLE, SENSOR, overridable
from rsc_msgs.msg import ContactSet, PzrFrame

PARAMS = (
    ParamSpec("on_threshold_kpa", 6.0, "Taxel pressure that makes a contact [kPa].", low=0.0, high=1000.0),
    ParamSpec("off_threshold_kpa", 3.0, "Taxel pressure below which a contact breaks [kPa].", low=0.0, high=1000.0),
    ParamSpec("max_joint_state_age", 0.05, "Oldest joint state usable for kinematics [s].", low=0.0, high=10.0),
)


class ContactEstimatorNode(Node):
    def __init__(self) -> None:
        super().__init__("contact_estimator")
        self.params = declare_parameters(self, PARAMS)
        self.pub = self.create_publisher(ContactSet, "contacts", RELIABLE, qos_overriding_options=overridable())
        self.create_subscription(PzrFrame, "tactile/pzr/frames", self.on_frame, SENSOR)
        self.create_subscription(JointState, "joint_states", self.on_joints, SENSOR)
        self.joints: JointState | None = None

    def on_joints(self, msg: JointState) -> None:
        self.joints = msg

    def on_frame(self, msg: PzrFrame) -> None:
        self.get_logger().debug(f"PzR frame with {len(msg.pads)} pads")


def main(args: list[str] | None = None) -> int:
    return run_node(ContactEstimatorNode, args)
