"""FastSpin: subscriptions on the lean wait set, everything else through the executor,
stops at once on shutdown or a stop signal."""

from __future__ import annotations

import pytest
import rclpy
from rcl_interfaces.srv import GetParameters
from rclpy.context import Context
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from std_msgs.msg import Int32

from rsc_common.spin import FastSpin
from rsc_common.subscriptions import Polled, take_all


@pytest.fixture
def ctx():
    context = Context()
    rclpy.init(context=context)
    yield context
    rclpy.try_shutdown(context=context)


def _spin_until(fast: FastSpin, done, limit: int = 2000) -> None:
    for _ in range(limit):
        if done():
            return
        fast.spin_once(0.05)
    raise AssertionError("condition never met")


def test_subscriptions_are_served_on_the_fast_path_and_timers_services_by_the_executor(ctx):
    node = Node("fast_spin_probe", context=ctx)
    client_node = Node("fast_spin_client", context=ctx)
    got: list[int] = []
    ticks: list[int] = []
    node.create_subscription(Int32, "numbers", lambda m: got.append(m.data), 100)
    pub = client_node.create_publisher(Int32, "numbers", 100)
    node.create_timer(0.01, lambda: ticks.append(1))
    node.declare_parameter("answer", 42)
    client = client_node.create_client(GetParameters, "fast_spin_probe/get_parameters")
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    ex.add_node(client_node)
    fast = FastSpin(ex, [node, client_node])
    _spin_until(fast, lambda: pub.get_subscription_count() > 0 and client.service_is_ready())
    for i in range(20):
        pub.publish(Int32(data=i))
    future = client.call_async(GetParameters.Request(names=["answer"]))
    _spin_until(fast, lambda: len(got) == 20 and future.done() and len(ticks) >= 3)
    assert got == list(range(20)), "messages lost or reordered"
    assert future.result().values[0].integer_value == 42
    assert fast.served > 0, "the subscription was never served on the fast path"
    assert fast.timers_called >= 3, "the timer was not called on the fast path"
    assert fast.delegated >= 1, "the service request never went to the executor"
    fast.close()


def test_entities_created_or_destroyed_while_spinning_are_picked_up(ctx):
    """The wait set is kept between waits; creating or destroying an entity (which
    rclpy announces on the executor's wake guard condition) rebuilds it."""
    node = Node("fast_spin_changes", context=ctx)
    pub = node.create_publisher(Int32, "changes", 100)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    fast = FastSpin(ex, [node], catch_all=60.0)  # no periodic rebuild: only the guard
    fast.spin_once(0)
    builds = fast.builds
    first: list[int] = []
    sub = node.create_subscription(Int32, "changes", lambda m: first.append(m.data), 100)
    _spin_until(fast, lambda: pub.get_subscription_count() == 1)
    pub.publish(Int32(data=1))
    _spin_until(fast, lambda: first == [1])
    assert fast.builds > builds, "a subscription created while spinning was served without a rebuild?"
    ticks: list[int] = []
    node.create_timer(0.005, lambda: ticks.append(1))
    _spin_until(fast, lambda: len(ticks) >= 2)
    node.destroy_subscription(sub)
    second: list[int] = []
    node.create_subscription(Int32, "changes", lambda m: second.append(m.data), 100)
    _spin_until(fast, lambda: pub.get_subscription_count() == 1)
    pub.publish(Int32(data=2))
    _spin_until(fast, lambda: second == [2])
    assert first == [1], "the destroyed subscription was still served"
    fast.close()


def test_polled_subscriptions_are_left_for_take_all(ctx):
    node = Node("fast_spin_polled", context=ctx)
    called: list[int] = []
    sub = node.create_subscription(Int32, "polled", lambda m: called.append(m.data), 100, callback_group=Polled())
    seen: list[int] = []
    node.create_subscription(Int32, "polled", lambda m: seen.append(m.data), 100)
    pub = node.create_publisher(Int32, "polled", 100)
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    fast = FastSpin(ex, [node])
    _spin_until(fast, lambda: pub.get_subscription_count() == 2)
    for i in range(5):
        pub.publish(Int32(data=i))
    _spin_until(fast, lambda: len(seen) == 5)
    fast.close()
    assert called == []
    assert [m.data for m in take_all(sub)] == list(range(5))


def test_shutdown_from_a_callback_ends_the_spin(ctx):
    node = Node("fast_spin_shutdown", context=ctx)
    node.create_timer(0.01, lambda: ctx.shutdown())
    ex = SingleThreadedExecutor(context=ctx)
    ex.add_node(node)
    with pytest.raises(ExternalShutdownException):
        FastSpin(ex, [node], catch_all=60.0).spin()


_SIGNAL_SCRIPT = """
import os, signal, sys, threading, time
import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rsc_common.spin import FastSpin

rclpy.init()
node = Node("fast_spin_signal")
ex = SingleThreadedExecutor()
ex.add_node(node)
fast = FastSpin(ex, [node], catch_all=60.0)
fast.spin_once(0)  # the first pass (catch-all) is behind us
timer = threading.Timer(0.2, lambda: os.kill(os.getpid(), signal.SIGINT))
t0 = time.monotonic()
timer.start()
try:
    fast.spin()
except (KeyboardInterrupt, ExternalShutdownException):
    print(f"stopped after {time.monotonic() - t0:.3f} s")
    sys.exit(0)
sys.exit(3)
"""


def test_a_stop_signal_ends_a_wait_at_once():
    """Nothing to do and a catch-all of 60 s: the SIGINT (sent from another thread) must
    end the wait through the executor's signal guard condition, not after the 60 s. In a
    fresh process: signal dispositions are process-wide, and other tests change them."""
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", _SIGNAL_SCRIPT], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    elapsed = float(proc.stdout.split("stopped after ")[1].split()[0])
    assert elapsed < 30.0, f"the signal did not end the wait ({elapsed} s)"
