"""Node ``pze_stream``: raw PzE chunks in, spectral feature frames out.

Foundation version: declares the interface (parameters, topics, QoS) and checks sample
continuity; the feature extraction core arrives with the slip-detection work.
"""

from __future__ import annotations

from rclpy.node import Node

from rsc_common.node_runtime import run_node
from rsc_common.params import ParamSpec, declare_parameters
from rsc_common.qos import SENSOR, overridable
from rsc_msgs.msg import PzeChunk, PzeFeatures

PARAMS = (
    ParamSpec("window_samples", 128, "FFT analysis window [samples].", low=16, high=4096),
    ParamSpec("hop_samples", 20, "Samples between two feature frames [samples].", low=1, high=4096),
    ParamSpec("band_edges_hz", [30.0, 100.0, 250.0, 500.0, 1000.0, 2500.0], "Band edges of the log band energies [Hz].", low=0.0, high=5000.0),
)


class PzeStreamNode(Node):
    def __init__(self) -> None:
        super().__init__("pze_stream")
        self.params = declare_parameters(self, PARAMS)
        self.pub = self.create_publisher(PzeFeatures, "tactile/pze/features", SENSOR, qos_overriding_options=overridable())
        self.sub = self.create_subscription(PzeChunk, "tactile/pze/raw", self.on_chunk, SENSOR, qos_overriding_options=overridable())
        self.expected_index: int | None = None

    def on_chunk(self, msg: PzeChunk) -> None:
        if self.expected_index is not None and msg.first_sample_index != self.expected_index:
            self.get_logger().warn(
                f"PzE discontinuity: expected sample {self.expected_index}, got {msg.first_sample_index}"
            )
        self.expected_index = msg.first_sample_index + msg.num_samples


def main(args: list[str] | None = None) -> int:
    return run_node(PzeStreamNode, args)
