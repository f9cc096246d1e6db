"""Node health for ``/diagnostics`` (ROS-free core; the publisher is :mod:`rsc_common.diagnostics`).

A node tells :class:`Health` about every input message (``received(topic, stamp)``) and
times its main callbacks (``with health.timed():``); every period :meth:`Health.report`
turns that, the warning counts of the period and the node's own findings into one
verdict: a level (OK / WARN / ERROR, the values of ``diagnostic_msgs/DiagnosticStatus``),
a one-line message naming every reason, and key/value figures.

Per input, over the period:

- the arrival rate on the node's clock and the stream's nominal rate from its own stamps
  (one over the shortest interval between consecutive stamps seen so far: a stream that
  loses messages still shows its period between the ones that arrive): on a robot (stamps
  on the wall clock) their ratio is the delivery; under a simulator on the wall clock it
  is also the real-time factor;
- WARN when no message has arrived yet, or when fewer than ``min_delivery`` of the
  stamped rate arrived; ERROR when a stream that was flowing has been silent for
  ``silent_after`` of the node's clock.

Warnings of the period (a ``ThrottledWarner``'s ``kinds`` counter: malformed or refused
messages, gaps, late pairings) make it WARN with their counts.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass

OK, WARN, ERROR = 0, 1, 2  # diagnostic_msgs/DiagnosticStatus levels
LEVEL_NAMES = {OK: "OK", WARN: "WARN", ERROR: "ERROR"}


@dataclass
class _Stream:
    count: int = 0
    period_count: int = 0
    last_stamp: float = math.nan
    last_arrival: float = math.nan
    min_interval: float = math.inf  # [s] shortest positive interval between consecutive stamps


@dataclass(frozen=True)
class Verdict:
    level: int
    message: str
    values: dict[str, str]


class Health:
    """See the module docstring.

    Parameters
    ----------
    inputs : sequence of str
        The input topics to watch.
    clock : callable
        [s] the node's clock (sim time under a simulator).
    silent_after : float
        [s] node time without a message after which a flowing stream is an ERROR.
    min_delivery : float
        Fraction of the nominal rate below which an input is a WARN.
    unpaced : sequence of str
        Inputs whose rate is not a sensor's (answers, events): their rate is reported but
        not compared with the nominal one.
    """

    def __init__(self, inputs: Sequence[str], clock: Callable[[], float], silent_after: float = 1.0,
                 min_delivery: float = 0.8, unpaced: Sequence[str] = ()) -> None:
        self.clock = clock
        self.unpaced = set(unpaced)
        self.silent_after = float(silent_after)
        self.min_delivery = float(min_delivery)
        self.streams: dict[str, _Stream] = {t: _Stream() for t in inputs}
        self._period_start = clock()
        self._compute: list[float] = []
        self._warned: Counter[str] = Counter()

    def received(self, topic: str, stamp: float = math.nan) -> None:
        """One message of ``topic`` (its header stamp [s], if it has one)."""
        s = self.streams.setdefault(topic, _Stream())
        s.count += 1
        s.period_count += 1
        s.last_arrival = self.clock()
        if math.isfinite(stamp):
            gap = stamp - s.last_stamp
            if gap > 0.0:
                s.min_interval = min(s.min_interval, gap)
            s.last_stamp = stamp

    @contextmanager
    def timed(self) -> Iterator[None]:
        """Time one callback (wall time) for the compute figures."""
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self._compute.append(time.perf_counter() - t0)

    def report(self, warnings: Counter[str] | None = None,
               findings: Sequence[tuple[int, str]] = (), values: dict[str, object] | None = None) -> Verdict:
        """The verdict of the period since the last report; starts the next period."""
        now = self.clock()
        span = now - self._period_start
        level, reasons = OK, []
        out: dict[str, str] = {}
        for topic, s in self.streams.items():
            rate = s.period_count / span if span > 0 else math.nan
            stamped = 1.0 / s.min_interval if math.isfinite(s.min_interval) else math.nan
            out[f"{topic} rate [Hz]"] = f"{rate:.1f}"
            out[f"{topic} nominal rate [Hz]"] = f"{stamped:.1f}"
            out[f"{topic} messages"] = str(s.count)
            if s.count == 0:
                level = max(level, WARN)
                reasons.append(f"no {topic} yet")
            elif now - s.last_arrival > self.silent_after:
                level = ERROR
                reasons.append(f"no {topic} for {now - s.last_arrival:.1f} s")
            elif (topic not in self.unpaced and math.isfinite(rate) and math.isfinite(stamped)
                  and rate < self.min_delivery * stamped):
                level = max(level, WARN)
                reasons.append(f"{topic} {rate:.0f} Hz received, {stamped:.0f} Hz nominal "
                               f"({100 * rate / stamped:.0f} %: losses, or a simulator slower than real time)")
            s.period_count = 0
        if warnings is not None:
            delta = {k: v - self._warned.get(k, 0) for k, v in warnings.items() if v > self._warned.get(k, 0)}
            self._warned = Counter(warnings)
            if delta:
                level = max(level, WARN)
                reasons.append("warnings: " + ", ".join(f"{n} {k}" for k, n in sorted(delta.items())))
        for lvl, text in findings:
            level = max(level, lvl)
            reasons.append(text)
        if self._compute:
            c = sorted(self._compute)
            out["compute mean [ms]"] = f"{1e3 * sum(c) / len(c):.3f}"
            out["compute max [ms]"] = f"{1e3 * c[-1]:.3f}"
            out["callbacks"] = str(len(c))
        for k, v in (values or {}).items():
            out[k] = str(v)
        self._compute = []
        self._period_start = now
        return Verdict(level, "; ".join(reasons) if reasons else "OK", out)


def summary_line(name: str, level: int, message: str) -> str:
    """``name: LEVEL message`` (what ``./rsc graph run`` prints per node)."""
    label = LEVEL_NAMES.get(level, str(level))
    return f"{name}: {label}" if message == label else f"{name}: {label} {message}"
