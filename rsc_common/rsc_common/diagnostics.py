"""``/diagnostics`` of a node: a ``diagnostic_msgs/DiagnosticArray`` every ``period`` (steady clock).

:func:`attach` gives a node a :class:`rsc_common.health.Health` and a timer that publishes
its verdict as one ``DiagnosticStatus`` named after the node (``hardware_id`` "rsc"), with
the node's own findings (a callable returning ``[(level, text), ...]`` and a dict of
figures: watchdog state, gaps, the bridge's real-time factor). diagnostic_updater is not
available as a wheel here; this is the part of it the nodes need.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from rsc_common.health import Health, Verdict
from rsc_common.node_runtime import clock_seconds

Findings = Callable[[], tuple[Sequence[tuple[int, str]], dict[str, Any]]]


class Diagnostics:
    """The diagnostics of one node (see the module docstring)."""

    def __init__(self, node: Node, inputs: Sequence[str], warner: Any = None, findings: Findings | None = None,
                 period: float = 1.0, clock: Callable[[], float] | None = None, unpaced: Sequence[str] = ()) -> None:
        self.node = node
        self.health = Health(inputs, clock or clock_seconds(node), unpaced=unpaced)
        self.warner = warner
        self.findings = findings
        self.name = node.get_fully_qualified_name()
        self.pub = node.create_publisher(DiagnosticArray, "/diagnostics", 10)
        self.last: Verdict | None = None
        self.timer = node.create_timer(period, self.publish, clock=Clock(clock_type=ClockType.STEADY_TIME))

    def verdict(self) -> Verdict:
        found, values = self.findings() if self.findings is not None else ((), {})
        return self.health.report(self.warner.kinds if self.warner is not None else None, found, values)

    def publish(self) -> None:
        v = self.last = self.verdict()
        msg = DiagnosticArray()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.status = [DiagnosticStatus(level=bytes([v.level]), name=self.name, message=v.message, hardware_id="rsc",
                                       values=[KeyValue(key=k, value=val) for k, val in v.values.items()])]
        self.pub.publish(msg)


def attach(node: Node, inputs: Sequence[str], warner: Any = None, findings: Findings | None = None,
           period: float = 1.0, clock: Callable[[], float] | None = None, unpaced: Sequence[str] = ()) -> Diagnostics:
    """A node's diagnostics; ``clock`` [s] defaults to the node's clock (sim time under a
    simulator); ``unpaced`` inputs are not checked against their nominal rate."""
    return Diagnostics(node, inputs, warner, findings, period, clock, unpaced)
