"""Take every message a subscription already holds, in one callback.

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

from rclpy.exceptions import InvalidHandle
from rclpy.subscription import Subscription


def take_pending(sub: Subscription, callback: Callable[[Any], None] | None = None, limit: int = 10_000) -> int:
    """Run ``callback`` (default: the subscription's) on each message already received.

    Returns the number taken (at most ``limit``). A destroyed subscription takes none.
    """
    cb = callback or sub.callback
    n = 0
    while n < limit:
        try:
            with sub.handle:
                taken = sub.handle.take_message(sub.msg_type, sub.raw)
        except InvalidHandle:
            break
        if taken is None:
            break
        cb(taken[0])
        n += 1
    return n
