"""Is the detector running on PzE noise levels its training never saw? ROS-free.

The GRU (model version 5 and the ensemble) reads each band over its causal noise floor, so a
stationary noise reads alike at any level. What it cannot do is find a slip under a floor far
above any it was trained on: ten times the amplifier noise the training drew misses slips and
flags before them (``rsc eval stress``), and nothing in the slip state says why. A channel
that reads far below any trained floor (a disconnected or shorted pad) is as blind.

This monitor follows each pad's per-band noise level, the running median of its log band
energy (:class:`LevelTracker`: a step of ``rate`` decades a second towards each frame, so it
moves at most 0.1 decade over a 0.1 s slip, and a noise 100 times stronger is reached in
1.6 s), and compares it with the range of levels of the training trials, stored in the model
file (metadata ``input_ranges.noise_level``, written by the training run from its training
trials: :func:`training_level_ranges`). A band whose level stays more than ``margin`` decades
outside that range for ``hold_s`` is reported, with the pad, the band, the level and the
range, until it has been back inside for as long. It judges nothing in the first
``settle_frames`` after a (re)start. (The model's own causal floor, the quietest frame since
the start, is not used: on a band of one FFT bin it sits 2-3 decades under the noise and
jumps with each dip.)

It says the input is outside the training; it does not change a decision.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

#: [decades] how far outside the trained range a level must be to count (x3.2 in power).
DEFAULT_MARGIN = 0.5
#: [s] how long a level must stay outside (or back inside) before it is reported (cleared).
DEFAULT_HOLD_S = 0.2
#: [s] after a (re)start, the time the level is given to settle before it is judged.
DEFAULT_SETTLE_S = 0.3
#: [decades / s] how fast the level tracker moves towards each frame.
DEFAULT_RATE = 1.25
#: Percentiles of the training trials' settled levels that bound the range.
DEFAULT_QUANTILES = (0.5, 99.5)


@dataclass(frozen=True)
class FloorRanges:
    """Per pad and band, the range of noise levels of the training trials [log10 V^2]."""

    low: np.ndarray  # (C, B)
    high: np.ndarray  # (C, B)
    settle_frames: int
    quantiles: tuple[float, float] = DEFAULT_QUANTILES
    rate: float = DEFAULT_RATE  # [decades / s] the level tracker's (the monitor uses the same)

    def to_dict(self) -> dict:
        return {"low": np.round(self.low, 4).tolist(), "high": np.round(self.high, 4).tolist(),
                "settle_frames": int(self.settle_frames), "quantiles": list(self.quantiles), "rate": self.rate}

    @classmethod
    def from_dict(cls, d: dict) -> FloorRanges:
        low, high = np.asarray(d["low"], np.float32), np.asarray(d["high"], np.float32)
        if low.ndim != 2 or low.shape != high.shape or not np.all(np.isfinite(low)) or not np.all(high >= low):
            raise ValueError(f"noise floor ranges must be two finite (C, B) arrays with low <= high, got shapes "
                             f"{low.shape} and {high.shape}")
        return cls(low, high, int(d["settle_frames"]), tuple(float(q) for q in d.get("quantiles", DEFAULT_QUANTILES)),
                   float(d.get("rate", DEFAULT_RATE)))


#: Frames skipped after a (re)start: the front end's filters start with a transient (the
#: mains notches ring ~30 ms; under 40 mV of hum their first frames read 4 decades high).
_WARMUP_FRAMES = 64
#: Frames whose median then starts the tracker.
_START_FRAMES = 16


class LevelTracker:
    """Running median of (C, B) log energies: ``q += step * sign(x - q)`` a frame, started at
    the median of the first frames after the filters' start transient."""

    def __init__(self, step: float) -> None:
        self.step = np.float32(step)
        self.reset()

    def reset(self) -> None:
        self.frames = 0
        self._start: list[np.ndarray] = []
        self.level: np.ndarray | None = None

    def update(self, le: np.ndarray) -> None:
        self.frames += 1
        if self.frames <= _WARMUP_FRAMES:
            return
        if self.level is None:
            self._start.append(le)
            if len(self._start) == _START_FRAMES:
                self.level = np.median(np.stack(self._start), axis=0).astype(np.float32)
                self._start = []
            return
        self.level += self.step * np.sign(le - self.level).astype(np.float32)


def levels(log_energy: np.ndarray, step: float) -> np.ndarray:
    """(T, C, B) the tracker's level after each frame since a (re)start (NaN while it starts)."""
    le = np.asarray(log_energy, dtype=np.float32)
    tr = LevelTracker(step)
    out = np.full(le.shape, np.nan, np.float32)
    for t, frame in enumerate(le):
        tr.update(frame)
        if tr.level is not None:
            out[t] = tr.level
    return out


def training_level_ranges(log_energies: Sequence[np.ndarray], hop_s: float, rate: float = DEFAULT_RATE,
                          settle_s: float = DEFAULT_SETTLE_S, quantiles: tuple[float, float] = DEFAULT_QUANTILES,
                          stride: int = 8) -> FloorRanges:
    """The levels' range over training trials (each (T, C, B), from its start): the
    ``quantiles`` of every ``stride``-th settled frame's level, per pad and band."""
    settle = max(_WARMUP_FRAMES + _START_FRAMES, round(settle_s / hop_s))
    parts = [levels(le, rate * hop_s)[settle::stride] for le in log_energies if len(le) > settle]
    if not parts:
        raise ValueError(f"no training trial is longer than the settling time ({settle_s} s)")
    x = np.concatenate(parts)
    lo, hi = np.percentile(x, quantiles, axis=0)
    return FloorRanges(lo.astype(np.float32), hi.astype(np.float32), settle, tuple(quantiles), rate)


class FloorMonitor:
    """Streaming check of each pad's band noise levels against :class:`FloorRanges`.

    Call :meth:`update` with every frame's (C, B) log energies (in the model's channel
    order), :meth:`reset` where the detector resets (a stream restart)."""

    def __init__(self, ranges: FloorRanges, hop_s: float, margin: float = DEFAULT_MARGIN,
                 hold_s: float = DEFAULT_HOLD_S) -> None:
        self.ranges = ranges
        self.margin = float(margin)
        self.hold_frames = max(1, round(hold_s / hop_s))
        self._level = LevelTracker(ranges.rate * hop_s)
        self.reset()

    def reset(self) -> None:
        self._level.reset()
        shape = self.ranges.low.shape
        self._run = np.zeros(shape, np.int32)  # consecutive frames on the other side of the verdict
        #: (C, B): -1 below the trained range, +1 above, 0 inside (after the hold).
        self.state = np.zeros(shape, np.int8)

    @property
    def level(self) -> np.ndarray:
        """(C, B) the newest noise level [log10 V^2] (NaN while the tracker starts)."""
        lv = self._level.level
        return np.full(self.ranges.low.shape, np.nan, np.float32) if lv is None else lv

    def update(self, log_energy: np.ndarray) -> None:
        le = np.asarray(log_energy, dtype=np.float32)
        if le.shape != self.ranges.low.shape:
            raise ValueError(f"log energies of shape {le.shape}, the ranges are {self.ranges.low.shape}")
        if not np.all(np.isfinite(le)):
            return  # a frame the detector refuses is not judged either
        self._level.update(le)
        lv = self._level.level
        if lv is None or self._level.frames <= self.ranges.settle_frames:
            return  # still starting (a model's settle_frames may be shorter than the start)
        side = np.where(lv > self.ranges.high + self.margin, 1,
                        np.where(lv < self.ranges.low - self.margin, -1, 0)).astype(np.int8)
        changing = side != self.state
        self._run = np.where(changing, self._run + 1, 0)
        flip = self._run >= self.hold_frames
        self.state = np.where(flip, side, self.state).astype(np.int8)
        self._run[flip] = 0

    @property
    def outside(self) -> bool:
        return bool(np.any(self.state != 0))

    def findings(self, channel_names: Sequence[str], band_names: Sequence[str]) -> list[str]:
        """One line per pad with a band outside its trained floor range."""
        out = []
        for c in np.flatnonzero(np.any(self.state != 0, axis=1)):
            parts = []
            for b in np.flatnonzero(self.state[c] != 0):
                where = "above" if self.state[c, b] > 0 else "below"
                edge = self.ranges.high[c, b] if self.state[c, b] > 0 else self.ranges.low[c, b]
                parts.append(f"{band_names[b]} {abs(float(self.level[c, b] - edge)):.1f} decades {where}")
            out.append(f"PzE noise level of {channel_names[c]} outside the training's: {', '.join(parts)} "
                       "(detections may be missed or false)")
        return out


__all__ = ["DEFAULT_HOLD_S", "DEFAULT_MARGIN", "DEFAULT_QUANTILES", "DEFAULT_RATE", "DEFAULT_SETTLE_S", "FloorMonitor",
           "FloorRanges", "LevelTracker", "levels", "training_level_ranges"]
