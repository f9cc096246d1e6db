"""run_node's start-up: a stop signal that lands while rclpy and the executor are being
built stops the node cleanly once they are whole."""

import gc
import os
import signal

import pytest
from rclpy.executors import SingleThreadedExecutor

from rsc_common import node_runtime


def _run_node_keeping_signal_handlers(factory) -> int:
    """run_node, with this process's stop-signal handlers restored afterwards."""
    previous = {s: signal.getsignal(s) for s in node_runtime.STOP_SIGNALS}
    try:
        return node_runtime.run_node(factory, args=["test_node"])
    finally:
        for s, handler in previous.items():
            signal.signal(s, handler)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_stop_signal_inside_the_executor_constructor_is_a_clean_stop(monkeypatch, capfd, sig):
    """The CI failure of session 4: SIGINT inside ``Executor.__init__`` left a half-built
    executor whose ``__del__`` printed a traceback. Here the signal is sent from inside the
    constructor itself (deterministic): the executor must be completed, the node built
    whole and then destroyed (the stop waits for start-up), the exit code 0 and nothing
    printed."""
    from rclpy.node import Node

    built = []
    nodes = []
    original = SingleThreadedExecutor.__init__

    def init_with_a_signal(self, *args, **kwargs):
        os.kill(os.getpid(), sig)  # the supervisor's stop, mid-construction
        original(self, *args, **kwargs)
        built.append(self)

    class Probe(Node):
        def destroy_node(self):
            nodes.append("destroyed")
            return super().destroy_node()

    def factory():
        nodes.append("built")
        return Probe("runtime_probe_executor")

    monkeypatch.setattr(SingleThreadedExecutor, "__init__", init_with_a_signal)
    code = _run_node_keeping_signal_handlers(factory)
    built_ok = [e._sigint_gc is not None for e in built]  # what the half-built one lacked
    built.clear()
    gc.collect()
    err = capfd.readouterr().err
    assert code == 0
    assert built_ok == [True], "the executor's constructor was interrupted before it finished"
    assert nodes == ["built", "destroyed"]
    assert "Traceback" not in err and "Exception ignored" not in err, err


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_stop_signal_inside_a_node_constructor_is_a_clean_stop(capfd, sig):
    """The CI failure of session 5: the composed runner got SIGINT while a node's
    constructor created its parameter services; rclpy's handler had shut the context down
    under it (``RCLError: rcl node's context is invalid``, exit 1). Here the signal is sent
    from inside the constructor, before it creates anything more: the node must be built
    whole, then destroyed, exit code 0, nothing printed."""
    from rclpy.node import Node

    events = []

    class Probe(Node):
        def __init__(self):
            os.kill(os.getpid(), sig)  # the supervisor's stop, mid-construction
            super().__init__("runtime_probe_signal")
            self.create_timer(1.0, lambda: None)
            events.append("built")

        def destroy_node(self):
            events.append("destroyed")
            return super().destroy_node()

    code = _run_node_keeping_signal_handlers(Probe)
    err = capfd.readouterr().err
    assert code == 0
    assert events == ["built", "destroyed"]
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


def test_a_node_stopped_by_a_signal_while_spinning_says_its_spin_counters_without_an_rcl_error(capfd):
    """Every node's log ended with ``Failed to publish log message to rosout: publisher's
    context is invalid`` at each clean stop: the spin counters were logged after rclpy's
    stop handler had shut the context down. They now go to the console only, then."""
    from rclpy.node import Node

    def factory():
        node = Node("runtime_probe_spinning")
        node.create_timer(0.01, lambda: os.kill(os.getpid(), signal.SIGINT))  # stopped mid-spin
        return node

    code = _run_node_keeping_signal_handlers(factory)
    err = capfd.readouterr().err
    assert code == 0
    assert "[runtime_probe_spinning]: spin: " in err and "messages served" in err, err
    assert "Failed to publish log message to rosout" not in err, err
    assert "Traceback" not in err, err
