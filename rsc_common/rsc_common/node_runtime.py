"""The ``main()`` of every RSC node, after demos/demo_nodes_py/topics/talker.py."""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node

from rsc_common.params import ParameterRefused


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Create the node, spin it until SIGINT or shutdown, clean up; return the exit code.

    A refused start-up parameter is reported on stderr and gives exit code 2; SIGINT and
    an external shutdown give 0. Other exceptions propagate (non-zero exit, traceback),
    as a bug should.
    """
    # A node started from a non-interactive shell's background job inherits SIGINT
    # ignored (POSIX); its supervisor's SIGINT must still stop it.
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    rclpy.init(args=args if args is not None else sys.argv)
    node: Node | None = None
    try:
        try:
            node = factory()
        except ParameterRefused as exc:
            print(f"[rsc] refused to start: {exc}", file=sys.stderr, flush=True)
            return 2
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        executor.spin()
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # SIGINT can land while rclpy converts a message being taken; pybind then reports
        # a RuntimeError instead of the shutdown. Only then is it a clean stop.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.destroy_node()
        rclpy.try_shutdown()
    return 0
