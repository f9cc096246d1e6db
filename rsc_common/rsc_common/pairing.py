"""Pairing two streams by stamp, whatever their arrival order (ROS-free).

One policy, used by every node that pairs streams (slip_detector: feature frames with joint
efforts; internal_force_controller: slip states with grasp models):

- **Which value.** The value of an item stamped ``t`` is the newest value stamped at or
  before ``t - lag`` (1 ns tolerance); none if that one is older than ``max_age`` before
  ``t - lag``.
- **When it is final.** One publisher delivers its values in stamp order, so the pairing
  of an item is final as soon as a value stamped *after* ``t - lag`` has arrived: no later
  message can change it. Until then the item waits. An item whose pairing instant is at or
  before the epoch (``t - lag <= 0``: a simulation's first ``lag`` seconds) has no value, since
  valid stamps are after it; that is final at once.
- **How long it waits.** At most ``budget`` seconds of the injected clock. Past that, the
  item leaves with the values present and is flagged ``late``. An item does not wait at
  all when the value stream is stale (its newest stamp is more than ``max_age`` before
  ``t - lag``), or absent: never heard from after one item already waited for it in vain.
- **Order.** Items leave in arrival order, each exactly once.
- **Bad values.** A value stamped at or before the newest one (by less than ``max_age``)
  is a duplicate or reordered message: refused. One stamped more than ``max_age`` before
  the newest restarts the buffer (the stream started again).
"""

from __future__ import annotations

import bisect
import collections
from collections.abc import Callable
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

#: [s] stamps this close count as equal (stamps are ns-rounded floats).
STAMP_TOLERANCE = 1e-9

V = TypeVar("V")
F = TypeVar("F")


class StampedBuffer(Generic[V]):
    """Recent values by strictly increasing sensor stamp (the value side of the policy).

    Parameters
    ----------
    max_age : float
        [s] a value older than this before the pairing instant counts as missing.
    lag : float
        [s] the pairing instant is ``t - lag``.
    maxlen : int
        Values kept at least.
    """

    def __init__(self, max_age: float, lag: float = 0.0, maxlen: int = 4096) -> None:
        self.max_age = float(max_age)
        self.lag = float(lag)
        self.maxlen = int(maxlen)
        self._t: list[float] = []
        self._v: list[V] = []
        self.newest = -np.inf  # [s] newest stamp stored
        self.out_of_order = 0
        self.restarts = 0
        self.last_refusal = ""

    def __len__(self) -> int:
        return len(self._t)

    def put(self, stamp: float, value: V) -> bool:
        """Store a value; False (with ``last_refusal``) for a duplicate or reordered stamp."""
        stamp = float(stamp)
        if not np.isfinite(stamp):
            self.last_refusal = f"non-finite stamp {stamp!r}"
            return False
        if stamp <= self.newest + STAMP_TOLERANCE:
            if self.newest - stamp <= self.max_age:
                self.out_of_order += 1
                self.last_refusal = f"stamp {stamp:.9f} s is not after the newest one ({self.newest:.9f} s)"
                return False
            self.restarts += 1
            self._t.clear()
            self._v.clear()
        self._t.append(stamp)
        self._v.append(value)
        if len(self._t) >= 2 * self.maxlen:
            del self._t[: self.maxlen], self._v[: self.maxlen]
        self.newest = stamp
        return True

    def at(self, t: float) -> V | None:
        """Newest value stamped at or before ``t - lag`` (None if none, or older than ``max_age``)."""
        tp = t - self.lag
        i = bisect.bisect_right(self._t, tp + STAMP_TOLERANCE) - 1
        if i < 0:
            return None
        return self._v[i] if tp - self._t[i] <= self.max_age else None

    def before(self, t: float) -> tuple[float, V] | None:
        """(stamp, value) of the newest value stamped at or before ``t - lag``, however old
        (None if there is none): the caller judges its age."""
        i = bisect.bisect_right(self._t, t - self.lag + STAMP_TOLERANCE) - 1
        return (self._t[i], self._v[i]) if i >= 0 else None

    def stamp_at(self, t: float) -> float | None:
        """Stamp of the value :meth:`at` returns (None likewise)."""
        tp = t - self.lag
        i = bisect.bisect_right(self._t, tp + STAMP_TOLERANCE) - 1
        if i < 0 or tp - self._t[i] > self.max_age:
            return None
        return self._t[i]

    def covers(self, t: float) -> bool:
        """True if the pairing of an item stamped ``t`` is final (a later value arrived)."""
        return self.newest > t - self.lag + STAMP_TOLERANCE

    def before_epoch(self, t: float) -> bool:
        """True if no valid value can pair with an item stamped ``t`` (its instant is <= 0)."""
        return t - self.lag <= 0.0

    def stale_for(self, t: float) -> bool:
        """True if the stream cannot give an item stamped ``t`` a value (absent or too old)."""
        return t - self.lag - self.newest > self.max_age


@dataclass
class Paired(Generic[F, V]):
    """An item leaving the pairer: its value (None if missing) and whether it waited in vain."""

    frame: F
    stamp: float
    effort: V | None  # the paired value (named for the first user, the detector's efforts)
    late: bool
    waited: float  # [s] on the pairer's clock

    @property
    def value(self) -> V | None:
        return self.effort


class FramePairer(Generic[F, V]):
    """Holds items until their pairing with a :class:`StampedBuffer` is final (module docstring).

    Parameters
    ----------
    values : StampedBuffer
    budget : float
        [s] longest wait of an item for the value that makes its pairing final.
    clock : callable
        () -> [s] monotonic time (injected: nodes pass their steady wall clock).
    max_pending : int
        Items held at most; beyond, the oldest leaves as late.
    wait_for_first : bool
        Wait (the budget) for a stream never heard from: True where its first values come
        with the items' own (joint states with the first PzE chunks) or, through the lag,
        before the items that need them (grasp models); False: a silent stream counts as
        absent from the start, so the first pairings depend on arrival.
    """

    def __init__(self, values: StampedBuffer[V], budget: float, clock: Callable[[], float],
                 max_pending: int = 256, wait_for_first: bool = True) -> None:
        if budget < 0:
            raise ValueError(f"budget must be >= 0 [s], got {budget!r}")
        self.values = values
        self.budget = float(budget)
        self.clock = clock
        self.max_pending = int(max_pending)
        self._pending: collections.deque[tuple[F, float, float]] = collections.deque()
        self.late = 0
        self.waited_max = 0.0
        # An item left late while the value stream had never spoken (or, without
        # wait_for_first, a silent stream counts as absent from the start).
        self._gave_up = not wait_for_first

    @property
    def efforts(self) -> StampedBuffer[V]:
        return self.values

    def __len__(self) -> int:
        return len(self._pending)

    def add_frame(self, frame: F, stamp: float) -> list[Paired[F, V]]:
        """Queue an item; return the items whose pairing is now final or past the budget."""
        self._pending.append((frame, float(stamp), self.clock()))
        return self.release()

    def release(self, flush: bool = False) -> list[Paired[F, V]]:
        """Items ready now, in arrival order (``flush``: all of them, the unpaired as late)."""
        out: list[Paired[F, V]] = []
        now = self.clock()
        vb = self.values
        while self._pending:
            frame, stamp, arrival = self._pending[0]
            waited = now - arrival
            # A stream never heard from is waited for (its first values may be in flight);
            # once one item waited in vain for it, it counts as absent until it speaks.
            absent = not len(vb) and self._gave_up
            final = vb.covers(stamp) or (len(vb) > 0 and vb.stale_for(stamp)) or absent or vb.before_epoch(stamp)
            overdue = waited >= self.budget or len(self._pending) > self.max_pending
            if not (final or overdue or flush):
                break
            self._pending.popleft()
            late = not final
            if late:
                self.late += 1
                self._gave_up = not len(vb)
            self.waited_max = max(self.waited_max, waited)
            out.append(Paired(frame, stamp, vb.at(stamp), late, waited))
        return out

    def oldest_wait(self) -> float:
        """[s] how long the oldest held item has waited (0 if none)."""
        return self.clock() - self._pending[0][2] if self._pending else 0.0
