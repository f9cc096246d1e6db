"""Node ``latency_emulator``: re-create the paper prototype's chunked slip-state delivery.

The paper's prototype recorded PzE in 350 ms chunks, transmitted them (100 ms) and ran
detection off-board, so slip decisions reached the controller in bursts, 100-400 ms
late (section "Implementation and latencies"). This relay buffers ``slip/state`` and
releases each ``chunk_period`` worth of messages ``transmission_delay`` after the chunk
closes, on ``slip/state_delayed``, keeping every message's sensor stamp. Times are the
node clock's (sim time under ``use_sim_time``).
"""

from __future__ import annotations

from collections import deque

from rclpy.node import Node

from rsc_common.conversions import stamp_to_sec
from rsc_common.node_runtime import run_node
from rsc_common.params import ParamSpec, declare_parameters
from rsc_common.qos import RELIABLE
from rsc_msgs.msg import SlipState

PARAMS = (
    ParamSpec("chunk_period", 0.3, "Length of one recorded chunk [s].", low=0.001, high=10.0, read_only=True),
    ParamSpec("transmission_delay", 0.1, "Delay from the end of a chunk to its delivery [s].", low=0.0, high=10.0, read_only=True),
)


class LatencyEmulatorNode(Node):
    def __init__(self) -> None:
        super().__init__("latency_emulator")
        self.params = declare_parameters(self, PARAMS)
        self.pub = self.create_publisher(SlipState, "slip/state_delayed", RELIABLE)
        self.create_subscription(SlipState, "slip/state", self.on_slip, RELIABLE)
        self.chunk: list[SlipState] = []
        self.chunk_end: float | None = None
        self.pending: deque[tuple[float, list[SlipState]]] = deque()
        self.create_timer(0.001, self.tick)

    def now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def on_slip(self, msg: SlipState) -> None:
        t = stamp_to_sec(msg.header.stamp)
        if self.chunk_end is None:
            self.chunk_end = t + self.params["chunk_period"]
        if t >= self.chunk_end:
            self.pending.append((self.chunk_end + self.params["transmission_delay"], self.chunk))
            self.chunk = []
            while t >= self.chunk_end:
                self.chunk_end += self.params["chunk_period"]
        self.chunk.append(msg)

    def tick(self) -> None:
        now = self.now()
        while self.pending and self.pending[0][0] <= now:
            _, msgs = self.pending.popleft()
            for m in msgs:
                self.pub.publish(m)


def main(args: list[str] | None = None) -> int:
    return run_node(LatencyEmulatorNode, args)
