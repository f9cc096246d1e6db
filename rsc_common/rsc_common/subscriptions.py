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

from builtin_interfaces.msg import Time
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


#: [s] period of a poll timer while something waits for a polled stream (1 kHz streams).
POLL_PERIOD = 0.001


def run_timer_while(timer: Any, active: bool) -> None:
    """Keep ``timer`` running while ``active``, cancelled otherwise (a timer that has work only
    sometimes: each wake-up of an idle one costs a callback)."""
    if active == timer.is_canceled():
        if active:
            timer.reset()
        else:
            timer.cancel()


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


# -- streams taken as bytes ---------------------------------------------------------------
def _as_message(layout: Any, data: Any) -> Any:
    """``data`` decoded with ``layout`` if it is bytes, else ``data`` as it is (an rclpy
    message: a test calling the callback, a typed subscription). A decoded header stamp has
    ``sec`` and ``nanosec`` but is no ``builtin_interfaces/Time``: :func:`as_time` makes it
    one where it goes into a message."""
    if not isinstance(data, (bytes, bytearray, memoryview)):
        return data
    return layout.decode(data)


def as_time(stamp: Any) -> Time:
    """A ``builtin_interfaces/Time`` of any stamp with ``sec`` and ``nanosec``."""
    return stamp if isinstance(stamp, Time) else Time(sec=int(stamp.sec), nanosec=int(stamp.nanosec))


def decoding(layout: Any, callback: Callable[[Any], None], on_error: Callable[[Exception], None]) -> Callable[[Any], None]:
    """A subscription callback for ``raw=True`` that decodes each message with ``layout``
    (:mod:`rsc_common.cdr`) and hands it to ``callback``; malformed bytes go to
    ``on_error`` (a :class:`rsc_common.cdr.CdrError` naming the field) and nowhere else.
    An rclpy message given instead of bytes is passed through."""
    from rsc_common.cdr import CdrError

    def on_message(data: Any) -> None:
        try:
            msg = _as_message(layout, data)
        except CdrError as exc:
            on_error(exc)
            return
        callback(msg)

    return on_message


def take_all_decoded(sub: Subscription, layout: Any, on_error: Callable[[Exception], None]) -> list[Any]:
    """:func:`take_all` of a ``raw=True`` subscription, each message decoded with ``layout``
    (malformed ones reported to ``on_error`` and left out)."""
    from rsc_common.cdr import CdrError

    out = []
    for data in take_all(sub):
        try:
            out.append(_as_message(layout, data))
        except CdrError as exc:
            on_error(exc)
    return out
