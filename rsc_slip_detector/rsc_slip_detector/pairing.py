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

**Pad loads (PzR frames, 100 Hz).** A frame stamped ``t`` reads the pad loads of the newest
PzR frame stamped at or before ``t - PZR_LAG`` (none if that one is older than
``PZR_MAX_AGE``). ``PZR_LAG`` is one PzR period: the PzR frame that makes this pairing final
is stamped at or before ``t`` itself, so it is already there when the frame is decided
(the node does not wait for PzR; a frame decided before it is counted ``pzr late``).
The generic policy (and its buffer and pairer) is :mod:`rsc_common.pairing`; this module
adds the joint-name ordering of efforts and the lag. ROS-free.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence

import numpy as np

from rsc_common.pairing import STAMP_TOLERANCE, FramePairer, Paired, StampedBuffer
from rsc_description.hand import JOINT_NAMES

__all__ = ["EFFORT_LAG", "PZR_LAG", "PZR_MAX_AGE", "EffortBuffer", "EffortPairer", "FramePairer", "PadLoadStream",
           "Paired", "latest_at_or_before"]

#: [s] lag of the effort behind the frame it is paired with (see the module docstring).
EFFORT_LAG = 0.0
#: [s] lag of the pad loads (PzR frame) behind the frame: one period of the 100 Hz PzR stream.
PZR_LAG = 0.01
#: [s] a PzR frame older than this before ``t - PZR_LAG`` gives no pad loads.
PZR_MAX_AGE = 0.05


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
    return values[np.clip(index_at_or_before(t_src, t, lag), 0, len(t_src) - 1)]


def index_at_or_before(t_src: np.ndarray, t: np.ndarray, lag: float) -> np.ndarray:
    """Index of the newest stamp of ``t_src`` at or before each ``t - lag`` (1 ns tolerance); -1 if none."""
    return np.searchsorted(t_src, np.asarray(t) - lag + STAMP_TOLERANCE, side="right") - 1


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


class PadLoadStream:
    """The pad-load side of the pairing: PzR frames in, the :class:`PadLoad` of a frame out.

    Holds a :class:`rsc_sensing.pad_load.PadLoadTracker` and the loads by stamp
    (``PZR_LAG``, ``PZR_MAX_AGE``). The node and the offline replay feed it the same PzR
    frames (stamps already validated, in order) and read the same loads.
    """

    def __init__(self, pad_names: Sequence[str], rows: int, cols: int, pitch: float, maxlen: int = 512) -> None:
        from rsc_sensing.pad_load import PadLoadTracker

        self.pad_names = tuple(pad_names)
        self.rows, self.cols, self.pitch = int(rows), int(cols), float(pitch)
        self.tracker = PadLoadTracker(len(self.pad_names))
        self.buffer: StampedBuffer = StampedBuffer(PZR_MAX_AGE, PZR_LAG, maxlen)

    def reset(self) -> None:
        """A restarted PzR stream: forget contacts and loads."""
        self.tracker.reset()
        self.buffer = StampedBuffer(PZR_MAX_AGE, PZR_LAG, self.buffer.maxlen)

    def add(self, stamp: float, pads: Sequence[object]) -> dict[str, str]:
        """One PzR frame (``rsc_msgs/TaxelPad``-like pads); returns the pads ignored, with reasons.

        A pad missing or ignored keeps its last load and is not gated out.
        """
        from rsc_sensing.pad_load import read_pads

        accepted, rejected = read_pads(pads, self.pad_names, self.rows, self.cols, self.pitch)
        pressures = np.zeros((len(self.pad_names), self.rows * self.cols))
        known = np.zeros(len(self.pad_names), bool)
        for i, name in enumerate(self.pad_names):
            if name in accepted:
                pressures[i], known[i] = accepted[name], True
        load = self.tracker.update(float(stamp), pressures, self.pitch, known)
        if not self.buffer.put(float(stamp), load):
            self.reset()  # a restart the buffer refused (stamp at or before the newest): start again
            self.buffer.put(float(stamp), self.tracker.update(float(stamp), pressures, self.pitch, known))
        return rejected

    def at(self, t: float):
        """The PadLoad a frame stamped ``t`` reads (None: no PzR frame young enough)."""
        return self.buffer.at(t)

    def covers(self, t: float) -> bool:
        """True if that pairing is final (a PzR frame stamped after ``t - PZR_LAG`` is here)."""
        return len(self.buffer) > 0 and self.buffer.covers(t)
