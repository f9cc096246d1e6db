"""LeanLogger: a node's plain log calls reach rcutils (console and /rosout) with the caller's
function, file and line, without rclpy's source inspection; filter arguments keep rclpy's path.

Run in a subprocess: the console format is read once, when rclpy starts.
"""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap

SCRIPT = textwrap.dedent(
    """
    import inspect, sys, time
    import rclpy
    from rclpy.node import Node
    from rcl_interfaces.msg import Log
    from rclpy.qos import QoSProfile, ReliabilityPolicy, DurabilityPolicy
    from rsc_common.lean_log import LeanLogger, lean_logging
    from rsc_common.warnings import ThrottledWarner

    rclpy.init()
    node = Node("lean_talker")
    held = node.get_logger()
    warner = ThrottledWarner(node, lambda: 0.0)  # holds the logger from before the switch
    got = []
    listener = Node("lean_listener")
    listener.create_subscription(Log, "/rosout", got.append,
                                 QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE,
                                            durability=DurabilityPolicy.TRANSIENT_LOCAL))
    assert lean_logging(node) is held and isinstance(held, LeanLogger)

    real_getframeinfo = inspect.getframeinfo
    def no_inspection(*a, **k):
        raise AssertionError("rclpy's caller inspection ran")
    inspect.getframeinfo = no_inspection

    def callback_that_warns():
        return node.get_logger().warning("plain warning")  # LINE_PLAIN

    assert callback_that_warns() is True
    warner("kind", "through the warner")
    node.get_logger().set_level(rclpy.logging.LoggingSeverity.ERROR)
    assert node.get_logger().warning("filtered out") is False
    node.get_logger().set_level(rclpy.logging.LoggingSeverity.INFO)
    inspect.getframeinfo = real_getframeinfo
    # A filter argument goes through rclpy's own path: throttled to one line.
    for _ in range(3):
        node.get_logger().warning("throttled", throttle_duration_sec=60.0)
    node.get_logger().get_child("child").info("from a child")

    t_end = time.monotonic() + 20
    while time.monotonic() < t_end and not any(m.msg == "from a child" for m in got):
        rclpy.spin_once(listener, timeout_sec=0.05)
    for m in got:
        if m.name.startswith("lean_talker"):
            print("ROSOUT", m.name, m.function, m.file.rsplit("/", 1)[-1], m.line, m.msg, sep="|")
    node.destroy_node(); listener.destroy_node(); rclpy.shutdown()
    """
)


def test_plain_calls_reach_console_and_rosout_with_the_caller_and_skip_inspection(tmp_path) -> None:
    script = tmp_path / "talker.py"
    script.write_text(SCRIPT)
    env = os.environ.copy()
    env["RCUTILS_CONSOLE_OUTPUT_FORMAT"] = "CONSOLE|{severity}|{function_name}|{line_number}|{message}"
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True, env=env, timeout=120)
    assert proc.returncode == 0, proc.stderr[-3000:]
    plain_line = next(i for i, t in enumerate(SCRIPT.splitlines(), 1) if "LINE_PLAIN" in t)
    console = [line.split("|") for line in proc.stderr.splitlines() if line.startswith("CONSOLE|")]
    by_msg = {c[4]: c for c in console}
    assert by_msg["plain warning"][1:4] == ["WARN", "callback_that_warns", str(plain_line)], console
    assert by_msg["through the warner (kind: 1 so far)"][2] == "__call__"  # the warner's own frame
    assert "filtered out" not in by_msg
    assert [c[4] for c in console].count("throttled") == 1
    assert by_msg["from a child"][1] == "INFO"
    rosout = {r[5]: r for r in (line.split("|") for line in proc.stdout.splitlines() if line.startswith("ROSOUT|"))}
    assert rosout["plain warning"][1:5] == ["lean_talker", "callback_that_warns", "talker.py", str(plain_line)], rosout
    assert "filtered out" not in rosout and "throttled" in rosout
