"""Every rsc_msgs type, published by one process, arrives intact in another (real DDS)."""

from __future__ import annotations

import importlib
import subprocess
import sys
import textwrap

import pytest
import rclpy
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from rsc_common.processes import stop_process, wait_for
from rsc_common.qos import RELIABLE
from rsc_common.testing import fill_message

MSG_TYPES = [
    "PzeChunk", "PzeFeatures", "TaxelPad", "PzrFrame", "Contact", "ContactSet", "SlipState",
    "GraspModel", "ControllerStatus", "TorqueCommand", "ContactTruth", "BenchState",
]
SEED = 1234

PUBLISHER = textwrap.dedent(
    """
    import sys, rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node
    import importlib
    from rsc_common.qos import RELIABLE
    from rsc_common.testing import fill_message
    rclpy.init()
    node = Node("msg_publisher")
    pubs = []
    for i, name in enumerate(sys.argv[2:]):
        t = getattr(importlib.import_module("rsc_msgs.msg"), name)
        pubs.append((node.create_publisher(t, f"roundtrip/{name}", RELIABLE), fill_message(t, int(sys.argv[1]) + i)))
    node.create_timer(0.1, lambda: [p.publish(m) for p, m in pubs])
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass  # the stop signal: as SIGINT, or as the context rclpy's handler shut down
    finally:
        node.destroy_node()
        rclpy.try_shutdown()
    """
)


def test_the_roundtrip_covers_every_installed_message():
    """A message added to rsc_msgs must be added to MSG_TYPES (what ament installed)."""
    from ament_index_python.packages import get_resource

    index, _ = get_resource("rosidl_interfaces", "rsc_msgs")
    installed = {line.split("/")[1].removesuffix(".msg") for line in index.splitlines() if line.endswith(".msg")}
    assert installed == set(MSG_TYPES)


def test_every_type_roundtrips_between_processes(tmp_path):
    ctx = Context()
    rclpy.init(context=ctx)
    node = Node("msg_subscriber", context=ctx)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    received: dict[str, object] = {}
    for name in MSG_TYPES:
        t = getattr(importlib.import_module("rsc_msgs.msg"), name)
        node.create_subscription(t, f"roundtrip/{name}", lambda m, n=name: received.setdefault(n, m), RELIABLE)
    err_path = tmp_path / "publisher.err"
    with open(err_path, "wb") as err:
        proc = subprocess.Popen([sys.executable, "-c", PUBLISHER, str(SEED), *MSG_TYPES], stderr=err)
    try:
        ok = wait_for(lambda: len(received) == len(MSG_TYPES), 30.0, spin=lambda: ex.spin_once(timeout_sec=0.05))
        missing = sorted(set(MSG_TYPES) - set(received))
        assert ok, f"never received: {missing}"
        for i, name in enumerate(MSG_TYPES):
            expected = fill_message(getattr(importlib.import_module("rsc_msgs.msg"), name), SEED + i)
            assert received[name] == expected, f"{name} changed in transit"
    finally:
        code = stop_process(proc)
        ex.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    assert code == 0, err_path.read_text()


@pytest.mark.parametrize("name", MSG_TYPES)
def test_fill_is_deterministic_and_seed_sensitive(name):
    t = getattr(importlib.import_module("rsc_msgs.msg"), name)
    assert fill_message(t, 7) == fill_message(t, 7)
    assert fill_message(t, 7) != fill_message(t, 8)
