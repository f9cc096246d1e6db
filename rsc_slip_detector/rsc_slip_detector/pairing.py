"""Stamp pairing of PzE feature frames with joint efforts: one policy, whatever the arrival order.

The policy (the same in training, offline replay and the live node):

- **Which effort.** The effort of a frame stamped ``t`` is the newest joint state stamped at
  or before ``t - EFFORT_LAG`` (1 ns tolerance); none if that one is older than
  ``max_age`` before the frame (the decision is then marked degraded).
  ``EFFORT_LAG`` is 0: the model was trained with exactly this pairing
  (:func:`rsc_slip_detector.trials.frame_dataset` calls :func:`latest_at_or_before`).
- **When it is final.** One publisher delivers its joint states in stamp order, so the
  pairing of a frame is final as soon as a joint state stamped *after* ``t - EFFORT_LAG``
  has arrived: no later message can change it. Until then the frame waits.
- **How long it waits.** At most ``budget`` seconds of the injected clock (the node uses
  the steady wall clock). Past that, the frame is decided with the efforts present and
  flagged ``late`` (the node says so in the SlipState status). A frame does not wait at
  all when the joint stream is absent or stale (its newest stamp is more than
  ``max_age`` before the frame): the effort is missing either way.
- **Order.** Frames leave in arrival order (first in, first out), each exactly once.

So the decision of every frame depends on stamps only, never on which of the two streams
DDS delivered first, unless a joint state is later than the budget, which is counted.
ROS-free.
"""

from __future__ import annotations

import bisect
import collections
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import Generic, TypeVar

import numpy as np

from rsc_description.hand import JOINT_NAMES

#: [s] lag of the effort behind the frame it is paired with (see the module docstring).
EFFORT_LAG = 0.0
#: [s] stamps this close count as equal (the stamps are ns-rounded floats).
STAMP_TOLERANCE = 1e-9


def latest_at_or_before(t_src: np.ndarray, values: np.ndarray, t: np.ndarray, lag: float = EFFORT_LAG) -> np.ndarray:
    """Vectorized pairing for whole trials: the value at or before each ``t - lag``.

    Parameters
    ----------
    t_src : ndarray, shape (m,)
        Increasing stamps [s].
    values : ndarray, shape (m, ...)
    t : ndarray, shape (F,)
        [s] frame stamps.
    lag : float
        [s] ``EFFORT_LAG`` for efforts.

    Before the first stamp the first value is returned (a trial starts with its joints at
    rest; the live node marks such frames degraded instead).
    """
    idx = np.searchsorted(t_src, np.asarray(t) - lag + STAMP_TOLERANCE, side="right") - 1
    return values[np.clip(idx, 0, len(t_src) - 1)]


class EffortBuffer:
    """Recent joint efforts by sensor stamp (the effort side of the pairing policy).

    Parameters
    ----------
    joint_names : sequence of str
        Order of the returned effort vectors.
    max_age : float
        [s] an effort older than this before the frame counts as missing.
    maxlen : int
        Efforts kept at least (4096 = 4 s at 1 kHz): a frame that reaches the node later than
        that after its joint states finds no effort (the feature branch lags that much).
    lag : float
        [s] ``EFFORT_LAG``.
    """

    def __init__(
        self, joint_names: Sequence[str] = JOINT_NAMES, max_age: float = 0.1, maxlen: int = 4096, lag: float = EFFORT_LAG
    ) -> None:
        self.joint_names = tuple(joint_names)
        self.max_age = float(max_age)
        self.lag = float(lag)
        self.maxlen = int(maxlen)
        # Stamps strictly increasing (add refuses the others): bisect finds a frame's effort.
        self._t: list[float] = []
        self._e: list[np.ndarray] = []
        self._index: dict[tuple[str, ...], np.ndarray | None] = {}
        self.newest = -np.inf  # [s] newest stamp stored
        self.out_of_order = 0  # joint states dropped: stamp at or before the newest (within max_age)
        self.restarts = 0  # joint states stamped more than max_age before the newest: buffer restarted
        self.last_refusal = ""  # why the last refused joint state was refused

    def add(self, names: Sequence[str], effort: Sequence[float], stamp: float) -> bool:
        """Store one joint state; False (not stored) if joints are missing, lengths differ, or
        it is stamped at or before the newest one (by less than ``max_age``: a duplicate or a
        reordered message). One stamped more than ``max_age`` before the newest restarts the
        buffer (the joint stream started again)."""
        key = tuple(names)
        if key not in self._index:
            pos = {n: i for i, n in enumerate(key)}
            self._index[key] = (
                np.array([pos[n] for n in self.joint_names]) if all(n in pos for n in self.joint_names) else None
            )
        idx = self._index[key]
        if idx is None or len(effort) != len(key):
            self.last_refusal = (
                f"needs efforts of {len(self.joint_names)} joints {self.joint_names[:2]}..., "
                f"got {len(key)} names, {len(effort)} efforts"
            )
            return False
        stamp = float(stamp)
        if stamp <= self.newest + STAMP_TOLERANCE:
            if self.newest - stamp <= self.max_age:
                # Duplicate or reordered: the stream is in stamp order by contract.
                self.out_of_order += 1
                self.last_refusal = f"stamp {stamp:.9f} s is not after the newest joint state ({self.newest:.9f} s)"
                return False
            # Far back in time: the joint stream restarted (driver restart, bag replayed).
            self.restarts += 1
            self._t.clear()
            self._e.clear()
        self._t.append(stamp)
        self._e.append(np.asarray(effort, dtype=float)[idx].astype(np.float32))
        if len(self._t) >= 2 * self.maxlen:
            del self._t[: self.maxlen], self._e[: self.maxlen]
        self.newest = stamp
        return True

    def at(self, t: float) -> np.ndarray | None:
        """Newest effort stamped at or before ``t - lag`` (None if none, or older than ``max_age``)."""
        tp = t - self.lag
        i = bisect.bisect_right(self._t, tp + STAMP_TOLERANCE) - 1
        if i < 0:
            return None
        return self._e[i] if tp - self._t[i] <= self.max_age else None

    def covers(self, t: float) -> bool:
        """True if the pairing of a frame stamped ``t`` is final (a later joint state arrived)."""
        return self.newest > t - self.lag + STAMP_TOLERANCE

    def stale_for(self, t: float) -> bool:
        """True if the joint stream cannot give a frame stamped ``t`` an effort (absent or too old)."""
        return t - self.lag - self.newest > self.max_age


F = TypeVar("F")


@dataclass
class Paired(Generic[F]):
    """A frame leaving the pairer: its effort (None if missing) and whether it waited in vain."""

    frame: F
    stamp: float
    effort: np.ndarray | None
    late: bool
    waited: float  # [s] on the pairer's clock


class FramePairer(Generic[F]):
    """Holds frames until their effort pairing is final (see the module docstring).

    Parameters
    ----------
    efforts : EffortBuffer
    budget : float
        [s] longest wait of a frame for the joint state that makes its pairing final.
    clock : callable
        () -> [s] monotonic time (injected: the node passes its steady wall clock).
    max_pending : int
        Frames held at most; beyond, the oldest leaves as late.
    """

    def __init__(self, efforts: EffortBuffer, budget: float, clock: Callable[[], float], max_pending: int = 256) -> None:
        if budget < 0:
            raise ValueError(f"budget must be >= 0 [s], got {budget!r}")
        self.efforts = efforts
        self.budget = float(budget)
        self.clock = clock
        self.max_pending = int(max_pending)
        self._pending: collections.deque[tuple[F, float, float]] = collections.deque()  # (frame, stamp, arrival)
        self.late = 0
        self.waited_max = 0.0

    def __len__(self) -> int:
        return len(self._pending)

    def add_frame(self, frame: F, stamp: float) -> list[Paired[F]]:
        """Queue a frame; return the frames whose pairing is now final or past the budget."""
        self._pending.append((frame, float(stamp), self.clock()))
        return self.release()

    def add_joint_state(self, names: Sequence[str], effort: Sequence[float], stamp: float) -> tuple[bool, list[Paired[F]]]:
        """Store a joint state; (stored?, frames released by it)."""
        ok = self.efforts.add(names, effort, stamp)
        return ok, (self.release() if ok and self._pending else [])

    def release(self, flush: bool = False) -> list[Paired[F]]:
        """Frames ready now, in arrival order (``flush``: all of them, the unpaired as late)."""
        out: list[Paired[F]] = []
        now = self.clock()
        eb = self.efforts
        while self._pending:
            frame, stamp, arrival = self._pending[0]
            waited = now - arrival
            final = eb.covers(stamp) or eb.stale_for(stamp)
            overdue = waited >= self.budget or len(self._pending) > self.max_pending
            if not (final or overdue or flush):
                break
            self._pending.popleft()
            late = not final
            if late:
                self.late += 1
            self.waited_max = max(self.waited_max, waited)
            out.append(Paired(frame, stamp, eb.at(stamp), late, waited))
        return out

    def oldest_wait(self) -> float:
        """[s] how long the oldest held frame has waited (0 if none)."""
        return self.clock() - self._pending[0][2] if self._pending else 0.0
