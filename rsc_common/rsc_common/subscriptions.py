"""Take every message a subscription already holds, in one callback; polled subscriptions.

rclpy's executor serves one message per ready subscription per wait, timers first. A node
that pairs two streams by stamp (slip_detector: feature frames with joint states) must, at
a decision point, see every message that has already been delivered to it, or the pairing
would depend on the executor's order rather than on the stamps. :func:`take_pending` takes
them through the same call the executor itself uses (``Subscription.handle.take_message``)
and hands each to the subscription's own callback.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.callback_groups import CallbackGroup
from rclpy.exceptions import InvalidHandle
from rclpy.subscription import Subscription


def take_pending(sub: Subscription, callback: Callable[[Any], None] | None = None, limit: int = 10_000) -> int:
    """Run ``callback`` (default: the subscription's, with the message info if it takes
    one) on each message already received.

    Returns the number taken (at most ``limit``). A destroyed subscription takes none.
    """
    cb = callback or sub.callback
    # The subscription's own callback gets what the executor would give it: the message,
    # or the message and its info.
    with_info = callback is None and sub._callback_type is Subscription.CallbackType.WithMessageInfo
    n = 0
    while n < limit:
        try:
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
        except InvalidHandle:
            break
        if taken is None:
            break
        if with_info:
            cb(*taken)
        else:
            cb(taken[0])
        n += 1
    return n


class Polled(CallbackGroup):
    """A callback group the executor never runs: its subscriptions are taken on demand.

    An executor leaves the entities it cannot execute out of its wait set, so a message
    on such a subscription costs no wake-up and no callback; it waits in the
    middleware's history (the QoS depth) until :func:`take_all` takes it.
    """

    def can_execute(self, entity: Any) -> bool:
        return False

    def beginning_execution(self, entity: Any) -> bool:
        return False

    def ending_execution(self, entity: Any) -> None:
        pass


def take_all(sub: Subscription) -> list[Any]:
    """Every message waiting on ``sub``, oldest first."""
    out: list[Any] = []
    with sub.handle:
        while (taken := sub.handle.take_message(sub.msg_type, sub.raw)) is not None:
            out.append(taken[0])
    return out
