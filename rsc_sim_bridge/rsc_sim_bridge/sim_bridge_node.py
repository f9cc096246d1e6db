"""Node ``sim_bridge``: the simulated gripper and bench, as a hardware driver would appear.

Foundation version: declares the interface and publishes /clock; the simulator core
arrives with the simulation work.
"""

from __future__ import annotations

from rclpy.node import Node
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from rsc_common.conversions import sec_to_stamp
from rsc_common.node_runtime import run_node
from rsc_common.params import ParamSpec, declare_parameters
from rsc_common.qos import RELIABLE, SENSOR
from rsc_msgs.msg import BenchState, PzeChunk, PzrFrame, TorqueCommand

PARAMS = (
    ParamSpec("scenario", "tri_asym_10N", "Scenario name or YAML path.", read_only=True),
    ParamSpec("seed", 0, "Seed of every random draw of the scenario [1].", low=0, high=2**31 - 1, read_only=True),
    ParamSpec("time_step", 0.001, "Physics step [s].", low=1e-4, high=0.01, read_only=True),
    ParamSpec("time_mode", "lockstep", "Time mode.", choices=("lockstep", "realtime"), read_only=True),
)


class SimBridgeNode(Node):
    def __init__(self) -> None:
        super().__init__("sim_bridge")
        self.params = declare_parameters(self, PARAMS)
        self.clock_pub = self.create_publisher(Clock, "/clock", 10)
        self.joint_pub = self.create_publisher(JointState, "joint_states", SENSOR)
        self.pze_pub = self.create_publisher(PzeChunk, "tactile/pze/raw", SENSOR)
        self.pzr_pub = self.create_publisher(PzrFrame, "tactile/pzr/frames", SENSOR)
        self.bench_pub = self.create_publisher(BenchState, "bench/state", RELIABLE)
        self.base_pub = self.create_publisher(TorqueCommand, "hand/torque_base", RELIABLE)
        self.create_subscription(TorqueCommand, "hand/torque_command", self.on_command, RELIABLE)
        self.t = 0.0
        self.create_timer(self.params["time_step"], self.step)

    def on_command(self, msg: TorqueCommand) -> None:
        pass

    def step(self) -> None:
        self.t += self.params["time_step"]
        self.clock_pub.publish(Clock(clock=sec_to_stamp(self.t)))


def main(args: list[str] | None = None) -> int:
    return run_node(SimBridgeNode, args)
