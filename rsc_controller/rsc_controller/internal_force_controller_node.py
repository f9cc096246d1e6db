"""Node ``internal_force_controller``: grasp model + slip state + tau_base in, torque command out.

Foundation version: declares the interface and forwards tau_base; the QP core arrives
with the controller work.
"""

from __future__ import annotations

from rclpy.node import Node
from sensor_msgs.msg import JointState

from rsc_common.node_runtime import run_node
from rsc_common.params import ParamSpec, declare_parameters
from rsc_common.qos import LATCHED, RELIABLE, SENSOR
from rsc_msgs.msg import ControllerStatus, GraspModel, SlipState, TorqueCommand

PARAMS = (
    ParamSpec("mode", "internal_force", "Reaction to slip.", choices=("internal_force", "uniform", "off")),
    ParamSpec("watchdog_timeout", 0.05, "Age beyond which slip state or grasp model are stale [s].", low=0.001, high=10.0),
    ParamSpec("alpha_rate", 60.0, "Growth rate of the force intensity while slipping [N/s].", low=0.0, high=10000.0),
)


class InternalForceControllerNode(Node):
    def __init__(self) -> None:
        super().__init__("internal_force_controller")
        self.params = declare_parameters(self, PARAMS)
        self.cmd_pub = self.create_publisher(TorqueCommand, "hand/torque_command", RELIABLE)
        self.status_pub = self.create_publisher(ControllerStatus, "controller/status", RELIABLE)
        self.create_subscription(GraspModel, "grasp/model", self.on_model, LATCHED)
        self.create_subscription(SlipState, "slip/state", self.on_slip, RELIABLE)
        self.create_subscription(TorqueCommand, "hand/torque_base", self.on_base, RELIABLE)
        self.create_subscription(JointState, "joint_states", self.on_joints, SENSOR)

    def on_model(self, msg: GraspModel) -> None:
        pass

    def on_slip(self, msg: SlipState) -> None:
        pass

    def on_base(self, msg: TorqueCommand) -> None:
        self.cmd_pub.publish(msg)

    def on_joints(self, msg: JointState) -> None:
        pass


def main(args: list[str] | None = None) -> int:
    return run_node(InternalForceControllerNode, args)
