"""The ``main()`` of every RSC node, after demos/demo_nodes_py/topics/talker.py."""

from __future__ import annotations

import gc
import os
import signal
import sys
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.signals import SignalHandlerOptions, install_signal_handlers

from rsc_common.errors import ConfigError, one_line, report
from rsc_common.lean_log import lean_logging
from rsc_common.spin import FastSpin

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


#: Environment switch: ``RSC_PROFILE=DIR`` profiles the spin of every node started by
#: :func:`run_node` (or the composed runner) with cProfile, written to ``DIR/NODE.prof``
#: when it stops (``python -m pstats`` reads it), on the CPU time of the spinning thread
#: (the middleware's own threads are not in it). Costs ~2x in speed: for finding where the
#: time goes, not for figures.
PROFILE_ENV = "RSC_PROFILE"


@contextmanager
def profiled(name: str) -> Iterator[None]:
    """cProfile the block when ``RSC_PROFILE`` names a folder (see :data:`PROFILE_ENV`)."""
    where = os.environ.get(PROFILE_ENV)
    if not where:
        yield
        return
    import cProfile
    import time

    prof = cProfile.Profile(time.thread_time)  # CPU time of the spinning thread, not wall time
    prof.enable()
    try:
        yield
    finally:
        prof.disable()
        Path(where).mkdir(parents=True, exist_ok=True)
        prof.dump_stats(str(Path(where) / f"{name}.prof"))


def run_node(factory: Callable[[], Node], args: list[str] | None = None) -> int:
    """Create the node, spin it until SIGINT or shutdown, clean up; return the exit code.

    A refused configuration while the node is built (:data:`CONFIG_ERRORS`: an unknown or
    invalid start-up parameter, a bad scenario, a missing file) is reported as one line on
    stderr and gives exit code 2; SIGINT and an external shutdown give 0. Other exceptions
    propagate (non-zero exit, traceback), as a bug should.
    """
    node: Node | None = None
    try:
        refused: BaseException | None = None
        with stop_signals_held():
            try:
                executor = start_rclpy(args if args is not None else sys.argv)
            except _rclpy.RCLError as exc:
                # A malformed --ros-args part (a -p rule, an unreadable params file): rcl
                # logs "Failed to parse global arguments" itself; this line says which.
                text = one_line(exc).split(", at /")[0]
                refused = ConfigError(f"bad command-line arguments: {text}")
            else:
                try:
                    node = factory()
                except CONFIG_ERRORS as exc:
                    refused = exc
        if refused is not None:
            return report_config_error(refused)
        executor.add_node(node)
        with profiled(node.get_name()):
            spin(executor, [node])
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except RuntimeError:
        # SIGINT can land while rclpy converts a message being taken; pybind then reports
        # a RuntimeError instead of the shutdown. Only then is it a clean stop.
        if rclpy.ok():
            raise
    finally:
        _clean_up(node)
        node = executor = None
        release_frozen()
    return 0


def release_frozen() -> None:
    """Give back what :func:`spin`'s ``gc.freeze()`` kept: a destroyed node sits in
    reference cycles (its callbacks hold it) that a frozen collector never frees, so
    extension objects it holds (the controller's proxsuite QP) were still alive at
    interpreter exit, and nanobind printed ~30 lines of "leaked instance / types /
    functions" into every controller log at every stop."""
    gc.unfreeze()
    gc.collect()


#: The signals a supervisor stops a node with.
STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}


#: The stop signals received since start-up (see :func:`_note_stop`).
_stops: list[int] = []


@contextmanager
def stop_signals_held() -> Iterator[None]:
    """Hold the stop signals back while rclpy, the executor and the nodes are built.

    A stop signal that lands inside start-up leaves something half-built: inside
    ``Executor.__init__`` an executor (or its signal guard condition) whose ``__del__``
    prints a traceback (``no attribute '_sigint_gc'``); inside a node's constructor,
    rclpy's handler shuts the context down under it and the next ``create_service``
    fails with ``RCLError: rcl node's context is invalid``. Masking the signal cannot
    help: rclpy's own threads would take it. So, in this block, rclpy must be initialised
    without its signal handlers (:func:`start_rclpy`) and a Python handler notes any stop
    signal; on leaving it rclpy's handlers are installed as ``rclpy.init`` would have, and
    a noted signal becomes the ``KeyboardInterrupt`` any stop signal is for the caller:
    the stop arrives late (by the time the nodes take to build), never lost, and only once
    everything it interrupts is whole, so the caller's clean-up destroys whole nodes.
    """
    noted: list[int] = []
    _stops.clear()  # a new start-up (in-process callers may run several)
    # Also what stops a node started from a non-interactive shell's background job, which
    # inherits SIGINT ignored (POSIX).
    for sig in STOP_SIGNALS:
        signal.signal(sig, lambda signum, _frame: noted.append(signum))
    try:
        yield
    finally:
        # Then the stop-noting handler, under rclpy's (the previous ones are not restored).
        for sig in STOP_SIGNALS:
            signal.signal(sig, _note_stop)
        install_signal_handlers(SignalHandlerOptions.ALL)
    if noted:
        raise KeyboardInterrupt(f"stopped by signal {signal.Signals(noted[0]).name} during start-up")


def _note_stop(signum: int, _frame: object) -> None:
    """The Python handler under rclpy's, once start-up is whole: note the stop, ignore
    any further stop signal, raise nothing.

    rclpy's own handler runs first (it triggers the executors' signal guard conditions,
    which ends the spin's wait, and shuts the context down). A ``KeyboardInterrupt``
    raised here would land at any bytecode, inside a callback or a ``__del__`` (where
    Python prints it as "Exception ignored": a traceback at shutdown); instead the spin
    loop stops at its next safe point, between two callbacks. A second SIGINT (terminal
    and ``ros2 launch`` both send one) is then ignored.
    """
    _stops.append(signum)
    for sig in STOP_SIGNALS:
        signal.signal(sig, signal.SIG_IGN)


def stop_requested() -> bool:
    """A stop signal arrived since start-up."""
    return bool(_stops)


def start_rclpy(args: list[str] | None = None) -> SingleThreadedExecutor:
    """``rclpy.init`` without rclpy's signal handlers, and the executor; call it inside
    :func:`stop_signals_held`, which installs the handlers once start-up is whole."""
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    return SingleThreadedExecutor()


#: Environment switch: ``RSC_SPIN=executor`` spins with rclpy's executor alone (the
#: baseline of ``./rsc bench graph``); anything else, the subscription fast path.
SPIN_ENV = "RSC_SPIN"


def spin(executor: SingleThreadedExecutor, nodes: list[Node]) -> None:
    """Spin ``nodes`` (added to ``executor``) until a stop: with the fast path of
    :class:`rsc_common.spin.FastSpin`, or rclpy's ``executor.spin()`` when
    ``RSC_SPIN=executor``.

    Everything built during start-up (the imported modules, torch's included, the node,
    its model) is moved out of the garbage collector's reach first (``gc.freeze``): a
    full collection then scans only what the running node allocates, instead of pausing
    it for milliseconds over objects that live as long as the process.

    Each node's logger is switched to :class:`rsc_common.lean_log.LeanLogger` first: a
    warning in a message callback then costs microseconds, not rclpy's caller inspection
    (up to ~40 ms at a process's first call).
    """
    for node in nodes:
        lean_logging(node)
    gc.collect()
    gc.freeze()
    if os.environ.get(SPIN_ENV, "fast") == "executor":
        while not stop_requested():
            executor.spin_once(timeout_sec=0.1)  # a stop signal ends the wait at once
    else:
        fast = FastSpin(executor, nodes, stop=stop_requested)
        try:
            fast.spin()
        finally:
            line = (f"spin: {fast.waits} waits, {fast.served} messages served, {fast.timers_called} timer calls, "
                    f"{fast.delegated} executor passes, {fast.builds} wait-set builds")
            if nodes[0].context.ok():
                nodes[0].get_logger().info(line)
            else:
                # rclpy's stop-signal handler has shut the context down: /rosout is gone (rcl
                # would print "Failed to publish log message to rosout" at every stop), the
                # console is not.
                print(f"[INFO] [{time.time():.9f}] [{nodes[0].get_name()}]: {line}", file=sys.stderr, flush=True)
    raise KeyboardInterrupt(f"stopped by signal {signal.Signals(_stops[0]).name}")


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


def clock_seconds(node: Node) -> Callable[[], float]:
    """[s] now on ``node``'s clock (sim time under ``use_sim_time``), as a float.

    The same value as ``node.get_clock().now().nanoseconds * 1e-9`` without building an
    rclpy ``Time`` (~3 us, on every message of a 1 kHz stream): one call into rcl.
    """
    handle = node.get_clock().handle
    return lambda: handle.get_now().nanoseconds * 1e-9
