"""The ``main()`` of every RSC node, after demos/demo_nodes_py/topics/talker.py."""

from __future__ import annotations

import signal
import sys
from collections.abc import Callable

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node

from rsc_common.errors import ConfigError, one_line, report

#: What a node's construction raises for a configuration it refuses. At start-up a node's
#: only inputs are its parameters and the files they name, so besides ConfigError (and
#: its ParameterRefused) a ValueError (a core refusing a value, e.g. pinocchio's "does
#: not contain a valid URDF model") or a missing file is a refused configuration too.
CONFIG_ERRORS: tuple[type[BaseException], ...] = (ConfigError, ValueError, FileNotFoundError, NotADirectoryError)


#: The start of a node's refusal line (the graph runner's callers look for it in logs).
REFUSED = "[rsc] refused to start"


def report_config_error(exc: BaseException) -> int:
    """Print ``[rsc] refused to start: <message>`` as one line on stderr; return 2."""
    return report(REFUSED, exc)


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Create the node, spin it until SIGINT or shutdown, clean up; return the exit code.

    A refused configuration while the node is built (:data:`CONFIG_ERRORS`: an unknown or
    invalid start-up parameter, a bad scenario, a missing file) is reported as one line on
    stderr and gives exit code 2; SIGINT and an external shutdown give 0. Other exceptions
    propagate (non-zero exit, traceback), as a bug should.
    """
    # A node started from a non-interactive shell's background job inherits SIGINT
    # ignored (POSIX); its supervisor's SIGINT must still stop it.
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)
    try:
        rclpy.init(args=args if args is not None else sys.argv)
    except _rclpy.RCLError as exc:
        # A malformed --ros-args part (a -p rule, an unreadable params file): rcl logs
        # "Failed to parse global arguments" itself; this line says which part.
        text = one_line(exc).split(", at /")[0]
        return report_config_error(ConfigError(f"bad command-line arguments: {text}"))
    node: Node | None = None
    try:
        try:
            node = factory()
        except CONFIG_ERRORS as exc:
            return report_config_error(exc)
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
        _clean_up(node)
    return 0


def _clean_up(node: Node | None) -> None:
    """Destroy the node and shut rclpy down, whatever signals arrive meanwhile.

    A supervisor often sends more than one stop signal: the terminal's SIGINT and then
    ``ros2 launch``'s own, or SIGINT then SIGTERM after a timeout. Once the stop is under
    way they are ignored, so a second one cannot interrupt ``destroy_node`` (a traceback
    and exit code 130 instead of a clean 0). One that landed before the handlers were
    replaced interrupts this attempt; the cleanup is then finished once more.
    """
    for attempt in range(3):
        try:
            signal.signal(signal.SIGINT, signal.SIG_IGN)
            signal.signal(signal.SIGTERM, signal.SIG_IGN)
            if node is not None:
                try:
                    node.destroy_node()
                except Exception:
                    if attempt == 0:
                        raise
                    # Already (partly) destroyed by the interrupted attempt.
            rclpy.try_shutdown()
            return
        except KeyboardInterrupt:
            continue
