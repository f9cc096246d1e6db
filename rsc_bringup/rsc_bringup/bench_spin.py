"""Per-message cost of spinning a node: rclpy's executor against the fast path (JSON).

A publisher process sends ``sensor_msgs/JointState`` (the hand's 1 kHz stream) at
``--rate`` for ``--seconds``; this process subscribes with a trivial callback and is spun
once with rclpy's ``SingleThreadedExecutor.spin_once`` and once with
:class:`rsc_common.spin.FastSpin`, each in its own ROS domain, one after the other. The
figure is CPU time of this process (all its threads) per message received, between the
first and the last message: what one subscription costs a node before its callback does
anything. The ratio is executor / fast path, measured in the same run.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

_PUBLISHER = """
import sys, time
import rclpy
from rclpy.node import Node
from sensor_msgs.msg import JointState
from rsc_common.qos import SENSOR_STREAM
rate, seconds, names = float(sys.argv[1]), float(sys.argv[2]), int(sys.argv[3])
rclpy.init()
node = Node("rsc_bench_spin_publisher")
pub = node.create_publisher(JointState, "joint_states", SENSOR_STREAM)
msg = JointState(name=[f"j{i}" for i in range(names)], position=[0.0] * names, velocity=[0.0] * names,
                 effort=[0.0] * names)
deadline = time.monotonic() + 60.0
while pub.get_subscription_count() == 0 and time.monotonic() < deadline:
    time.sleep(0.01)
time.sleep(0.5)
t0, k = time.monotonic(), 0
while (t := time.monotonic() - t0) < seconds:
    while k < t * rate:
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(k, 1000)[0], (k % 1000) * 1_000_000
        pub.publish(msg)
        k += 1
    time.sleep(0.0002)
print(k, flush=True)
"""


def measure(mode: str, rate: float, seconds: float, names: int) -> dict[str, float]:
    """One publisher run into one subscriber spun by ``mode`` ("executor" or "fast")."""
    import domain_coordinator
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from sensor_msgs.msg import JointState

    from rsc_common.qos import SENSOR_STREAM
    from rsc_common.spin import FastSpin

    with domain_coordinator.domain_id() as domain:
        env = dict(os.environ, ROS_DOMAIN_ID=str(domain), ROS_AUTOMATIC_DISCOVERY_RANGE="LOCALHOST")
        ctx = Context()
        rclpy.init(context=ctx, domain_id=domain)
        node = Node("rsc_bench_spin", context=ctx)
        got: list[float] = []

        def on_message(_msg: JointState) -> None:
            got.append(time.process_time())

        node.create_subscription(JointState, "joint_states", on_message, SENSOR_STREAM)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        fast = FastSpin(ex, [node])
        spin_once = fast.spin_once if mode == "fast" else (lambda t: ex.spin_once(timeout_sec=t))
        pub = subprocess.Popen([sys.executable, "-c", _PUBLISHER, str(rate), str(seconds), str(names)],
                               stdout=subprocess.PIPE, text=True, env=env)
        try:
            while pub.poll() is None:
                spin_once(0.05)
            end = time.monotonic() + 1.0
            while time.monotonic() < end:  # what is still in flight
                spin_once(0.05)
            sent = int((pub.stdout.read() if pub.stdout else "0").strip() or 0)
        finally:
            fast.close()  # the handles its wait set holds
            if pub.poll() is None:
                pub.kill()
            ex.shutdown()
            node.destroy_node()
            rclpy.try_shutdown(context=ctx)
    n = len(got)
    cpu = (got[-1] - got[0]) if n > 1 else float("nan")
    return {"sent": sent, "received": n, "cpu_us_per_message": round(1e6 * cpu / max(n - 1, 1), 1)}


def main(argv: list[str]) -> int:
    """Per-message cost of spinning a node: rclpy's executor vs the fast path (JSON)."""
    ap = argparse.ArgumentParser(prog="rsc bench spin", description=__doc__.splitlines()[0])
    ap.add_argument("--rate", type=float, default=2000.0, help="[Hz] messages per second")
    ap.add_argument("--seconds", type=float, default=5.0, help="[s] publishing time per mode")
    ap.add_argument("--names", type=int, default=12, help="joints per JointState message")
    ap.add_argument("--json", type=Path, help="write the report here too")
    a = ap.parse_args(argv)
    report: dict[str, object] = {"rate_hz": a.rate, "seconds": a.seconds, "joints": a.names, "clock": "CPU time",
                                 "loadavg_1min_before": round(os.getloadavg()[0], 2)}
    for mode in ("executor", "fast"):
        report[mode] = measure(mode, a.rate, a.seconds, a.names)
    ex, fast = report["executor"]["cpu_us_per_message"], report["fast"]["cpu_us_per_message"]  # type: ignore[index]
    report["ratio_executor_to_fast"] = round(ex / fast, 2) if fast else None
    text = json.dumps(report, indent=2)
    print(text)
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(text + "\n")
    return 0
