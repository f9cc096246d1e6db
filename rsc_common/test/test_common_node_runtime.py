"""run_node's start-up: a stop signal that lands while rclpy and the executor are being
built stops the node cleanly once they are whole."""

import gc
import os
import signal

import pytest
from rclpy.executors import SingleThreadedExecutor

from rsc_common import node_runtime


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_stop_signal_inside_the_executor_constructor_is_a_clean_stop(monkeypatch, capfd, sig):
    """The CI failure of session 4: SIGINT inside ``Executor.__init__`` left a half-built
    executor whose ``__del__`` printed a traceback. Here the signal is sent from inside the
    constructor itself (deterministic): the executor must be completed, the node never
    built, the exit code 0 and nothing printed."""
    built = []
    original = SingleThreadedExecutor.__init__

    def init_with_a_signal(self, *args, **kwargs):
        os.kill(os.getpid(), sig)  # the supervisor's stop, mid-construction
        original(self, *args, **kwargs)
        built.append(self)

    def factory():
        raise AssertionError("the node was built after the stop signal")

    monkeypatch.setattr(SingleThreadedExecutor, "__init__", init_with_a_signal)
    previous = {s: signal.getsignal(s) for s in node_runtime.STOP_SIGNALS}
    try:
        code = node_runtime.run_node(factory, args=["test_node"])
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)
    built_ok = [e._sigint_gc is not None for e in built]  # what the half-built one lacked
    built.clear()
    gc.collect()
    err = capfd.readouterr().err
    assert code == 0
    assert built_ok == [True], "the executor's constructor was interrupted before it finished"
    assert "Traceback" not in err and "Exception ignored" not in err, err


def test_without_a_signal_the_node_is_built_and_spun(monkeypatch):
    """The same start-up with no signal: the factory's node is added and spun (here the
    node shuts rclpy down from a timer, the ExternalShutdown path)."""
    import rclpy
    from rclpy.node import Node

    ticks = []

    def factory():
        node = Node("runtime_probe")

        def tick():
            ticks.append(1)
            rclpy.shutdown()

        node.create_timer(0.01, tick)
        return node

    assert node_runtime.run_node(factory, args=["test_node"]) == 0
    assert ticks == [1]
