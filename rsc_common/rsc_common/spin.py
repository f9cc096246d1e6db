"""Spin nodes with their subscriptions on a lean fast path, everything else on the executor.

rclpy's ``SingleThreadedExecutor`` rebuilds its wait set, and wraps every callback in a
task, a generator and a context stack, at every wake-up: measured here, ~300 us of one
core per message on a trivial subscription (``./rsc bench spin``), 3-4x the cost of the
message itself. The sensing nodes take 1-2 thousand messages a second each, so that
overhead alone was about half of the graph's CPU at x1 real time (issue 11).

:class:`FastSpin` waits on one rcl wait set that holds every subscription, timer,
service, client and guard condition of its nodes, plus the executor's signal and wake
guard conditions (so SIGINT and ``rclpy.shutdown()`` end a wait at once). A ready
subscription is served here: one message taken (the executor's own call) and handed to
its callback, one per ready subscription per wait, as the executor does. Anything else
that is ready (a timer, a service request, a client's answer, a guard condition) is
handed to the executor's ``spin_once``, which serves it exactly as it always has, timers
first. Waitables (QoS event handlers) are not in the lean wait set; the executor looks at
them at least every ``catch_all`` seconds.

What stays with the executor: subscriptions in a :class:`~rsc_common.subscriptions.Polled`
group (taken on demand, never served) and subscriptions with coroutine callbacks.
Callback exceptions propagate, as from ``Executor.spin``.
"""

from __future__ import annotations

import inspect
import time
from collections.abc import Callable, Sequence
from typing import Any

from rclpy.exceptions import InvalidHandle
from rclpy.executors import Executor, ExternalShutdownException
from rclpy.impl.implementation_singleton import rclpy_implementation as _rclpy
from rclpy.node import Node
from rclpy.subscription import Subscription

from rsc_common.subscriptions import Polled

#: [s] the longest the executor goes without a look at the entities the lean wait set
#: leaves out (waitables: QoS event handlers).
CATCH_ALL_S = 0.1


def _fast(sub: Subscription) -> bool:
    return not isinstance(sub.callback_group, Polled) and not inspect.iscoroutinefunction(sub.callback)


class FastSpin:
    """Spin ``nodes`` (already added to ``executor``) with the subscription fast path."""

    def __init__(self, executor: Executor, nodes: Sequence[Node], catch_all: float = CATCH_ALL_S,
                 stop: Callable[[], bool] | None = None) -> None:
        #: Polled between callbacks: :meth:`spin` returns once it says True.
        self.stop = stop or (lambda: False)
        self.executor = executor
        self.nodes = list(nodes)
        self.catch_all = catch_all
        self.context = executor.context
        self._next_catch_all = time.monotonic() + catch_all
        #: Messages served on the fast path, and executor passes (for tests and benchmarks).
        self.served = 0
        self.delegated = 0
        # The executor's SIGINT and wake guard conditions, so a stop ends a wait at once.
        self._executor_guards = [g for g in (getattr(executor, "_sigint_gc", None), getattr(executor, "_guard", None))
                                 if g is not None]

    def _entities(self) -> tuple[list[Subscription], list[Any], list[Any], list[Any], list[Any]]:
        subs: list[Subscription] = []
        timers: list[Any] = []
        services: list[Any] = []
        clients: list[Any] = []
        guards: list[Any] = list(self._executor_guards)
        for node in self.nodes:
            subs.extend(s for s in node.subscriptions if _fast(s))
            timers.extend(node.timers)
            services.extend(node.services)
            clients.extend(node.clients)
            guards.extend(node.guards)
        return subs, timers, services, clients, guards

    def spin_once(self, timeout_sec: float | None = None) -> None:
        """Wait up to ``timeout_sec`` (None: until something is ready) and serve what is."""
        if not self.context.ok():
            raise ExternalShutdownException()
        now = time.monotonic()
        if now >= self._next_catch_all:
            self._next_catch_all = now + self.catch_all
            self.delegated += 1
            self.executor.spin_once(timeout_sec=0)
            now = time.monotonic()
        wait_s = self._next_catch_all - now
        if timeout_sec is not None:
            wait_s = min(wait_s, timeout_sec)
        subs, timers, services, clients, guards = self._entities()
        handles: list[Any] = []
        try:
            for e in (*subs, *timers, *services, *clients, *guards):
                try:
                    e.handle.__enter__()
                except InvalidHandle:
                    continue
                handles.append(e.handle)
            try:
                ws = self._wait(subs, timers, services, clients, guards, {id(h) for h in handles}, wait_s)
            except _rclpy.RCLError:
                if not self.context.ok():  # shut down (a stop signal) since the check above
                    raise ExternalShutdownException() from None
                raise
            ready_subs = ws.get_ready_entities("subscription")
            other = (ws.get_ready_entities("timer") or ws.get_ready_entities("service")
                     or ws.get_ready_entities("client"))
            guard_ready = ws.get_ready_entities("guard_condition")
        finally:
            for h in reversed(handles):
                h.__exit__(None, None, None)
        if not self.context.ok():
            raise ExternalShutdownException()
        if self.stop():
            return
        node_guards = {g.handle.pointer for g in guards[len(self._executor_guards):]}
        if other or any(p in node_guards for p in guard_ready):
            self.delegated += 1
            self.executor.spin_once(timeout_sec=0)
        for s in subs:
            if s.handle.pointer in ready_subs:
                self._serve(s)

    def _wait(self, subs: list[Any], timers: list[Any], services: list[Any], clients: list[Any],
              guards: list[Any], live: set[int], wait_s: float) -> Any:
        ws = _rclpy.WaitSet(len(subs), len(guards), len(timers), len(clients), len(services), 0, self.context.handle)
        ws.clear_entities()
        for s in subs:
            if id(s.handle) in live:
                ws.add_subscription(s.handle)
        for t in timers:
            if id(t.handle) in live:
                ws.add_timer(t.handle)
        for sv in services:
            if id(sv.handle) in live:
                ws.add_service(sv.handle)
        for c in clients:
            if id(c.handle) in live:
                ws.add_client(c.handle)
        for g in guards:
            if id(g.handle) in live:
                ws.add_guard_condition(g.handle)
        ws.wait(max(0, int(wait_s * 1e9)))
        return ws

    def _serve(self, sub: Subscription) -> None:
        try:
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
        except InvalidHandle:  # destroyed meanwhile
            return
        if taken is None:
            return
        self.served += 1
        if sub._callback_type is Subscription.CallbackType.MessageOnly:
            sub.callback(taken[0])
        else:
            sub.callback(*taken)

    def spin(self) -> None:
        """Serve until ``stop()`` says so (return), rclpy shuts down
        (ExternalShutdownException) or a KeyboardInterrupt arrives."""
        while not self.stop():
            self.spin_once(None)
