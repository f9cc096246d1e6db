"""Node ``grasp_model``: contact set + joint states in, grasp model out.

Foundation version: declares the interface; the model core arrives with the grasp-model
work.
"""

from __future__ import annotations

from rclpy.node import Node
from sensor_msgs.msg import JointState

from rsc_common.node_runtime import run_node
from rsc_common.params import ParamSpec, declare_parameters
from rsc_common.qos import LATCHED, RELIABLE, SENSOR
from rsc_msgs.msg import ContactSet, GraspModel

PARAMS = (
    ParamSpec("publish_rate", 50.0, "Rate of model republication [Hz] (also on every contact-set change).", low=0.1, high=1000.0),
    ParamSpec("rank_tolerance", 1e-9, "Singular values below tol * max are treated as zero [1].", low=1e-15, high=1e-2),
)


class GraspModelNode(Node):
    def __init__(self) -> None:
        super().__init__("grasp_model")
        self.params = declare_parameters(self, PARAMS)
        self.pub = self.create_publisher(GraspModel, "grasp/model", LATCHED)
        self.create_subscription(ContactSet, "contacts", self.on_contacts, RELIABLE)
        self.create_subscription(JointState, "joint_states", self.on_joints, SENSOR)

    def on_contacts(self, msg: ContactSet) -> None:
        pass

    def on_joints(self, msg: JointState) -> None:
        pass


def main(args: list[str] | None = None) -> int:
    return run_node(GraspModelNode, args)
