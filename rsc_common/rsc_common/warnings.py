"""Per-kind throttled, counted warnings for nodes that must never crash on bad input.

rclpy's ``throttle_duration_sec`` throttles per call site; a node that reports several
kinds of problem from one helper needs one throttle per kind, and the counts for its
status and tests.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable

from rclpy.node import Node


class ThrottledWarner:
    """``warner(kind, text)``: count ``kind``; log ``text`` unless ``kind`` was logged less
    than ``period()`` seconds (wall) ago.

    Parameters
    ----------
    node : Node
        Whose logger to use.
    period : callable returning float
        Current throttle period [s] (read at every call, so a parameter change applies).
    counts : Counter, optional
        Where to count (the node's own counter, so other statistics can share it).
    with_count : bool
        Append "(kind: N so far)" to the message.
    now : callable returning float, optional
        The time base of the throttle [s] (default: the monotonic wall clock; a node may
        pass its own clock, e.g. sim time).
    """

    def __init__(self, node: Node, period: Callable[[], float], counts: Counter[str] | None = None,
                 with_count: bool = True, now: Callable[[], float] = time.monotonic) -> None:
        self._logger = node.get_logger()
        self._period = period
        self.counts: Counter[str] = counts if counts is not None else Counter()
        self.kinds: Counter[str] = Counter()  # warnings only (counts may be shared with other statistics)
        self._with_count = with_count
        self._last: dict[str, float] = {}
        self._now = now

    def __call__(self, kind: str, text: str) -> None:
        self.counts[kind] += 1
        self.kinds[kind] += 1
        now = self._now()
        if now - self._last.get(kind, -math.inf) >= float(self._period()):
            self._last[kind] = now
            suffix = f" ({kind}: {self.counts[kind]} so far)" if self._with_count else ""
            self._logger.warning(text + suffix)
