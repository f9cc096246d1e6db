"""Spin nodes with their subscriptions and timers on a lean fast path, the rest on the executor.

rclpy's ``SingleThreadedExecutor`` rebuilds its wait set, and wraps every callback in a
task, a generator and a context stack, at every wake-up: measured here, ~300 us of one
core per message on a trivial subscription (``./rsc bench spin``), 3-4x the cost of the
message itself, and ~1 ms per timer callback handed to ``spin_once``. The sensing nodes
take 1-2 thousand messages a second each, so that overhead alone was about half of the
graph's CPU at x1 real time (issue 11).

:class:`FastSpin` waits on one rcl wait set that holds every subscription, timer and
guard condition of its nodes, plus the executor's signal and wake guard conditions (so
SIGINT and ``rclpy.shutdown()`` end a wait at once). The entity lists and the wait set
are built once and kept (their handles held in use, so none is destroyed under the wait
set) until the executor's wake guard condition fires, which rclpy's ``Node`` triggers
whenever it creates or destroys an entity, or the catch-all period passes.

Services and clients (each node has ~9 parameter and type-description services) are in
a second wait set, looked at without waiting every ``service_period`` (20 ms): rcl adds
every entity to a wait set anew at each wait and rmw attaches and detaches each one, so
45 services of a composed graph cost ~60 us at every message's wake-up (~6 % of the
composed graph's main thread at x0.5, sampled with py-spy) for requests that come a few
times a minute. A service request or a client's answer waits at most ``service_period``.

- A ready subscription is served here: one message taken
  (:func:`~rsc_common.subscriptions.take_pending`, the executor's own call) and handed to
  its callback, one per ready subscription per wait, as the executor does.
- A ready timer is called here (``call_timer`` then its callback, as the executor's
  ``_take_timer`` does), before the subscriptions, as the executor orders them.
- Anything else that is ready (a node's guard condition; a service request or a
  client's answer that the poll found) is handed to the executor's ``spin_once``, which
  serves it exactly as it always has. Waitables (QoS event handlers) are not in the lean
  wait set; the executor looks at them at least every ``catch_all`` seconds.

What stays with the executor: subscriptions in a :class:`~rsc_common.subscriptions.Polled`
group (taken on demand, never served), and subscriptions and timers with coroutine
callbacks. Callback exceptions propagate, as from ``Executor.spin``.
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Callable, Sequence
from contextlib import ExitStack
from typing import Any

from rclpy.exceptions import InvalidHandle
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.subscription import Subscription

from rsc_common.subscriptions import Polled, take_pending

#: [s] the longest the executor goes without a look at the entities the lean wait set
#: leaves out (waitables: QoS event handlers).
CATCH_ALL_S = 0.1
#: [s] how often the services and clients are looked at (the longest a request waits).
SERVICE_PERIOD_S = 0.02


#: The entity counts of ``_rclpy.WaitSet(...)``, in its argument order.
_WAIT_SET_ORDER = ("subscription", "guard_condition", "timer", "client", "service")


def _enter(stack: ExitStack, entity: Any) -> bool:
    """Hold ``entity``'s handle in use until ``stack`` closes; False if destroyed."""
    try:
        stack.enter_context(entity.handle)
    except InvalidHandle:
        return False
    return True


def _wait(ws: Any, adds: list[tuple[Callable[[Any], None], list[Any]]], timeout_ns: int) -> None:
    """Fill ``ws`` with its entities again (rcl clears what was not ready) and wait."""
    ws.clear_entities()
    for add, handles in adds:
        for h in handles:
            add(h)
    ws.wait(timeout_ns)


def _fast(sub: Subscription) -> bool:
    return not isinstance(sub.callback_group, Polled) and not inspect.iscoroutinefunction(sub.callback)


class FastSpin:
    """Spin ``nodes`` (already added to ``executor``) with the subscription and timer fast path.

    Between waits it holds its entities' handles in use (a destroy requested meanwhile
    happens when it lets go: at a rebuild, when :meth:`spin` ends, or at :meth:`close`),
    so a caller of :meth:`spin_once` calls :meth:`close` before destroying the nodes.
    """

    def __init__(self, executor: Executor, nodes: Sequence[Node], catch_all: float = CATCH_ALL_S,
                 stop: Callable[[], bool] | None = None, service_period: float = SERVICE_PERIOD_S) -> None:
        #: Polled between callbacks: :meth:`spin` returns once it says True.
        self.stop = stop or (lambda: False)
        self.executor = executor
        self.nodes = list(nodes)
        self.catch_all = catch_all
        self.service_period = service_period
        self.context = executor.context
        self._next_catch_all = time.monotonic() + catch_all
        self._next_service_poll = time.monotonic()
        #: Messages served, waits, timers called on the fast path, executor passes,
        #: wait-set builds (for tests and benchmarks).
        self.served = 0
        self.waits = 0
        self.timers_called = 0
        self.delegated = 0
        self.builds = 0
        # The executor's SIGINT and wake guard conditions, so a stop ends a wait at once.
        self._executor_guards = [g for g in (getattr(executor, "_sigint_gc", None), getattr(executor, "_guard", None))
                                 if g is not None]
        self._in_use: ExitStack | None = None
        self._ws: Any = None
        self._service_ws: Any = None  # services and clients, polled (None: the nodes have none)

    def _entities(self) -> dict[str, list[Any]]:
        """Every entity of the lean wait set, by the wait set's name for its kind."""
        out: dict[str, list[Any]] = {"subscription": [], "timer": [], "service": [], "client": [],
                                     "guard_condition": list(self._executor_guards)}
        for node in self.nodes:
            out["subscription"].extend(s for s in node.subscriptions if _fast(s))
            out["timer"].extend(node.timers)
            out["service"].extend(node.services)
            out["client"].extend(node.clients)
            out["guard_condition"].extend(node.guards)
        return out

    def _release(self) -> None:
        """Let go of the held handles (a destroy requested meanwhile happens now)."""
        if self._in_use is not None:
            self._in_use.close()
        self._in_use, self._ws, self._service_ws = None, None, None

    def _build(self) -> None:
        try:
            self._build_wait_sets()
        except _rclpy.RCLError:
            self._release()
            if not self.context.ok():  # shut down since the last check: a stop, not an error
                raise ExternalShutdownException() from None
            raise

    def _build_wait_sets(self) -> None:
        self._release()
        self._in_use = ExitStack()
        live = {kind: [e for e in es if _enter(self._in_use, e)] for kind, es in self._entities().items()}
        polled = {k: live.pop(k) for k in ("service", "client")}
        self._ws = _rclpy.WaitSet(*(len(live.get(k, ())) for k in _WAIT_SET_ORDER), 0, self.context.handle)
        self._adds = [(getattr(self._ws, f"add_{kind}"), [e.handle for e in es]) for kind, es in live.items()]
        if any(polled.values()):
            self._service_ws = _rclpy.WaitSet(*(len(polled.get(k, ())) for k in _WAIT_SET_ORDER), 0,
                                              self.context.handle)
            self._service_adds = [(getattr(self._service_ws, f"add_{kind}"), [e.handle for e in es])
                                  for kind, es in polled.items()]
        self._subs = [(s.handle.pointer, s) for s in live["subscription"]]
        self._timers = [(t.handle.pointer, t, inspect.iscoroutinefunction(t.callback)) for t in live["timer"]]
        self._node_guards = {g.handle.pointer for g in live["guard_condition"][len(self._executor_guards):]}
        self._wake_guards = {g.handle.pointer for g in self._executor_guards}
        self.builds += 1

    def _services_ready(self) -> bool:
        """A request or an answer waits (the services' wait set, without waiting)."""
        ws = self._service_ws
        try:
            _wait(ws, self._service_adds, 0)
        except _rclpy.RCLError:
            return True  # the executor's pass reports it or finds nothing
        return bool(ws.get_ready_entities("service") or ws.get_ready_entities("client"))

    def close(self) -> None:
        """Release the wait set and the handles it held (also done when :meth:`spin` ends)."""
        self._release()

    def spin_once(self, timeout_sec: float | None = None) -> None:
        """Wait up to ``timeout_sec`` (None: until something is ready) and serve what is."""
        if not self.context.ok():
            self._release()
            raise ExternalShutdownException()
        now = time.monotonic()
        if now >= self._next_catch_all:
            self._next_catch_all = now + self.catch_all
            self._release()  # rebuilt below: entities the wake guard did not announce
            self.delegated += 1
            self.executor.spin_once(timeout_sec=0)
            now = time.monotonic()
        if self._ws is None:
            self._build()
        if self._service_ws is not None and now >= self._next_service_poll:
            self._next_service_poll = now + self.service_period
            if self._services_ready():
                self.delegated += 1
                self.executor.spin_once(timeout_sec=0)
                if not self.context.ok():  # shut down (a stop signal) during the executor's pass
                    self._release()
                    raise ExternalShutdownException()
                self._build()  # its wait may have taken a wake-guard trigger meant for ours
        wait_s = self._next_catch_all - now
        if self._service_ws is not None:
            wait_s = min(wait_s, self._next_service_poll - now)
        if timeout_sec is not None:
            wait_s = min(wait_s, timeout_sec)
        ws = self._ws
        try:
            _wait(ws, self._adds, max(0, int(wait_s * 1e9)))
            self.waits += 1
        except _rclpy.RCLError:
            self._release()
            if not self.context.ok():  # shut down (a stop signal) since the check above
                raise ExternalShutdownException() from None
            raise
        guards = set(ws.get_ready_entities("guard_condition"))
        timers = ws.get_ready_entities("timer")
        subs = ws.get_ready_entities("subscription")
        others = guards & self._node_guards
        if guards & self._wake_guards:
            self._release()  # an entity was created or destroyed: rebuild at the next wait
        if not self.context.ok():
            self._release()
            raise ExternalShutdownException()
        if self.stop():
            return
        if timers:
            ready = set(timers)
            for ptr, tmr, coro in self._timers:
                if ptr in ready:
                    if coro:
                        others = True
                        continue
                    try:
                        with tmr.handle:
                            if not tmr.handle.is_timer_ready():  # a timer cancelled since the wait
                                continue
                            tmr.handle.call_timer()
                    except InvalidHandle:
                        continue
                    self.timers_called += 1
                    tmr.callback()
        if others:
            self.delegated += 1
            self.executor.spin_once(timeout_sec=0)
        if subs:
            ready = set(subs)
            for ptr, sub in self._subs:
                if ptr in ready:
                    self.served += take_pending(sub, limit=1)

    def spin(self) -> None:
        """Serve until ``stop()`` says so (return), rclpy shuts down
        (ExternalShutdownException) or a KeyboardInterrupt arrives."""
        try:
            while not self.stop():
                self.spin_once(None)
        finally:
            self._release()
