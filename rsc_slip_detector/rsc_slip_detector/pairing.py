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
The generic policy (and its buffer and pairer) is :mod:`rsc_common.pairing`; this module
adds the joint-name ordering of efforts and the lag. ROS-free.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from rsc_common.pairing import STAMP_TOLERANCE, FramePairer, Paired, StampedBuffer
from rsc_description.hand import JOINT_NAMES

__all__ = ["EFFORT_LAG", "EffortBuffer", "EffortPairer", "FramePairer", "Paired", "latest_at_or_before"]

#: [s] lag of the effort behind the frame it is paired with (see the module docstring).
EFFORT_LAG = 0.0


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


class EffortBuffer(StampedBuffer[np.ndarray]):
    """Recent joint efforts by sensor stamp, in ``joint_names`` order (the effort side of the policy).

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
        super().__init__(max_age, lag, maxlen)
        self.joint_names = tuple(joint_names)
        self._index: dict[tuple[str, ...], np.ndarray | None] = {}

    def add(self, names: Sequence[str], effort: Sequence[float], stamp: float) -> bool:
        """Store one joint state; False (not stored, reason in ``last_refusal``) if joints are
        missing, lengths differ, or it is stamped at or before the newest one (by less than
        ``max_age``: a duplicate or a reordered message). One stamped more than ``max_age``
        before the newest restarts the buffer (the joint stream started again)."""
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
        return self.put(stamp, np.asarray(effort, dtype=float)[idx].astype(np.float32))


class EffortPairer(FramePairer):
    """:class:`rsc_common.pairing.FramePairer` of frames with an :class:`EffortBuffer`."""

    def __init__(self, efforts: EffortBuffer, budget: float, clock: Callable[[], float], max_pending: int = 256) -> None:
        super().__init__(efforts, budget, clock, max_pending)

    def add_joint_state(self, names: Sequence[str], effort: Sequence[float], stamp: float) -> tuple[bool, list[Paired]]:
        """Store a joint state; (stored?, frames released by it)."""
        ok = self.values.add(names, effort, stamp)
        return ok, (self.release() if ok and len(self) else [])
