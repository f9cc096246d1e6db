"""The five product nodes' own compute per message, without the middleware (JSON).

A recorded bag's sensor messages (PzE chunks, joint states, PzR frames, tau_base), in
their play order, go straight into the subscription callbacks of pze_stream,
slip_detector, contact_estimator, grasp_model and internal_force_controller, built in this
process. What a node publishes is handed at once to the callbacks of the nodes that
subscribe to it, as Python objects (nothing is serialized, no DDS, no executor). The
streams the nodes take as bytes get the bag's bytes, so their decoding is measured too;
the typed ones get them deserialized by rclpy inside the timed call, as a take would.

The figure is CPU time of this one thread (``time.thread_time``) per callback, per input
message type, and per second of bag for each node: what the nodes' Python costs before any
transport. ``./rsc bench graph`` measures the same nodes between real processes; the
difference between the two is the middleware's and the executor's share (README, "The
product without the simulator").
"""

from __future__ import annotations

import argparse
import json
import os
import time
from collections import defaultdict
from collections.abc import Callable
from pathlib import Path
from typing import Any

from rsc_bringup.bench_graph import BASE, DEFAULT_BAG, JOINTS, PZR, RAW, load_recording, machine_speed_ms


class _Ledger:
    """CPU time per (node, input) of the callbacks run through it."""

    def __init__(self) -> None:
        self.cpu: dict[tuple[str, str], float] = defaultdict(float)
        self.count: dict[tuple[str, str], int] = defaultdict(int)

    def run(self, node: str, what: str, callback: Callable[[Any], None], msg: Any) -> None:
        t0 = time.thread_time()
        callback(msg)
        self.cpu[(node, what)] += time.thread_time() - t0
        self.count[(node, what)] += 1


def measure(bag: Path, start: float = 0.0, duration: float | None = None) -> dict[str, Any]:
    import rclpy
    from rclpy.context import Context

    from rsc_controller.internal_force_controller_node import InternalForceControllerNode
    from rsc_grasp_model.grasp_model_node import GraspModelNode
    from rsc_sensing.contact_estimator_node import ContactEstimatorNode
    from rsc_sensing.pze_stream_node import PzeStreamNode
    from rsc_slip_detector.slip_detector_node import SlipDetectorNode

    rec = load_recording(bag, start, duration)
    bag_s = (int(rec.due_ns[-1]) - int(rec.due_ns[0])) * 1e-9
    ctx = Context()
    rclpy.init(context=ctx, domain_id=_private_domain())
    ledger = _Ledger()
    try:
        nodes = {
            "pze_stream": PzeStreamNode(context=ctx),
            "slip_detector": SlipDetectorNode(context=ctx),
            "contact_estimator": ContactEstimatorNode(context=ctx),
            "grasp_model": GraspModelNode(context=ctx),
            "internal_force_controller": InternalForceControllerNode(context=ctx),
        }
        # topic -> [(node name, callback)]: every subscription of the five, the polled ones
        # included (their callback is what taking them runs).
        routes: dict[str, list[tuple[str, Callable[[Any], None]]]] = defaultdict(list)
        for name, node in nodes.items():
            for sub in node.subscriptions:
                callback = sub.callback
                if not sub.raw:  # a typed take: the bag's bytes deserialized, inside the timing
                    callback = _typed(callback, sub.msg_type)
                routes["/" + sub.topic_name.lstrip("/")].append((name, callback))
        pending: list[tuple[str, Any]] = []
        for node in nodes.values():
            for pub in node.publishers:
                topic = "/" + pub.topic_name.lstrip("/")
                pub.publish = lambda msg, topic=topic: pending.append((topic, msg))

        def deliver(topic: str, msg: Any) -> None:
            for name, callback in routes.get(topic, []):
                ledger.run(name, topic, callback, msg)

        for topic, data in zip(rec.topic, rec.raw, strict=True):
            deliver(topic, data)
            while pending:
                deliver(*pending.pop(0))
        # The end of the slice: the frames still waiting for a later joint state leave (in a
        # running node, its poll timer does that after joint_wait).
        ledger.run("contact_estimator", PZR, lambda _: nodes["contact_estimator"].flush(), None)
        ledger.count[("contact_estimator", PZR)] -= 1  # no message of its own
        while pending:
            deliver(*pending.pop(0))
        for node in nodes.values():
            node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    per_node: dict[str, Any] = {}
    for (name, topic), cpu in sorted(ledger.cpu.items()):
        n = ledger.count[(name, topic)]
        entry = per_node.setdefault(name, {"inputs": {}, "cpu_s_per_bag_s": 0.0})
        entry["inputs"][topic] = {"messages": n, "us_per_message": round(1e6 * cpu / max(n, 1), 1)}
        entry["cpu_s_per_bag_s"] += cpu / bag_s
    for entry in per_node.values():
        entry["cpu_s_per_bag_s"] = round(entry["cpu_s_per_bag_s"], 4)
    return {
        "bag": str(bag),
        "bag_seconds": round(bag_s, 3),
        "inputs": {t: rec.topic.count(t) for t in (RAW, JOINTS, PZR, BASE)},
        "clock": "CPU time of the one thread that runs every callback",
        "nodes": per_node,
        "total_cpu_s_per_bag_s": round(sum(e["cpu_s_per_bag_s"] for e in per_node.values()), 4),
        "loadavg_1min": round(os.getloadavg()[0], 2),
        "machine_speed_ms": machine_speed_ms(),  # bench_graph.machine_speed_ms: the VM host's speed now
    }


def _typed(callback: Callable[[Any], None], msg_type: type) -> Callable[[Any], None]:
    from rclpy.serialization import deserialize_message

    def on_message(msg: Any) -> None:
        callback(deserialize_message(msg, msg_type) if isinstance(msg, bytes) else msg)

    return on_message


def _private_domain() -> int:
    """A ROS domain no other process of this machine is likely to use (nothing is sent:
    the publishers are replaced; the nodes still join a domain to exist)."""
    return 200 + os.getpid() % 30


def main(argv: list[str]) -> int:
    """The five product nodes' compute per message, without the middleware (JSON)."""
    ap = argparse.ArgumentParser(prog="rsc bench nodes", description=__doc__.splitlines()[0])
    ap.add_argument("--bag", default=DEFAULT_BAG, help=f"rosbag2 folder with the sensor topics (default {DEFAULT_BAG})")
    ap.add_argument("--start", type=float, default=0.0, help="[s] bag time to start at, from its first message")
    ap.add_argument("--duration", type=float, default=None, help="[s] bag time to use (default: all)")
    ap.add_argument("--json", type=Path, help="write the report here too")
    a = ap.parse_args(argv)
    report = measure(Path(a.bag), a.start, a.duration)
    text = json.dumps(report, indent=2)
    print(text)
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(text + "\n")
    return 0
