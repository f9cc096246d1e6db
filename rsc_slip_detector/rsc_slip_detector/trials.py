"""Labelled trials: the common form of simulator runs, bags and synthetic signals.

A :class:`Trial` holds the raw PzE stream, the joint efforts, the PzR frames and the
per-pad true slip speed, each with its own sensor-time axis. :func:`frame_dataset` turns it
into what the detectors consume and are scored on: one feature frame per hop, the effort at
each frame (latest joint sample at or before the frame stamp), the pad loads at each frame
(:mod:`rsc_sensing.pad_load` of the newest PzR frame at or before the stamp minus
``PZR_LAG``) and per-channel labels (pad slip speed > 1 mm/s at the frame stamp). ROS-free.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from rsc_description.hand import JOINT_NAMES, PAD_NAMES, PadGeometry
from rsc_sensing.pad_load import PadLoad, track
from rsc_sensing.pze_features import FeatureConfig, FeatureFrame, PzeFeatureExtractor
from rsc_slip_detector.metrics import SLIP_SPEED
from rsc_slip_detector.pairing import EFFORT_LAG, PZR_LAG, PZR_MAX_AGE, index_at_or_before, latest_at_or_before


@dataclass
class Trial:
    """One labelled recording.

    Attributes
    ----------
    pze : ndarray, shape (n, C)
        [V] raw PzE samples.
    pze_t0 : float
        [s] sensor time of ``pze[0]``.
    sample_rate : float
        [Hz]
    effort_t : ndarray, shape (m,)
        [s] stamps of the joint samples.
    effort : ndarray, shape (m, J)
        [N m] measured joint torques, JOINT_NAMES order.
    truth_t : ndarray, shape (k,)
        [s] stamps of the ground-truth samples.
    slip_speed : ndarray, shape (k, C)
        [m/s] true slip speed of each pad (0 when not in contact).
    scenario : str
    seed : int
    first_sample_index : int
    score_start : float
        [s] sensor time from which detections are scored and trained on.
    pzr_t : ndarray, shape (M,), optional
        [s] stamps of the PzR frames (None: the recording has none).
    pzr : ndarray, shape (M, C, N), optional
        [kPa] taxel pressures of each pad, row-major.
    pzr_pitch : float
        [m] taxel pitch of the pads.
    """

    pze: np.ndarray
    pze_t0: float
    sample_rate: float
    effort_t: np.ndarray
    effort: np.ndarray
    truth_t: np.ndarray
    slip_speed: np.ndarray
    scenario: str = ""
    seed: int = 0
    first_sample_index: int = 0
    score_start: float = 0.0  # [s] scoring and training loss start here (see metrics)
    info: dict = field(default_factory=dict)
    pzr_t: np.ndarray | None = None
    pzr: np.ndarray | None = None
    pzr_pitch: float = PadGeometry().pitch

    @property
    def duration(self) -> float:
        return self.pze.shape[0] / self.sample_rate

    @property
    def truth_slip(self) -> np.ndarray:
        """Grasp-level truth per truth sample, shape (k,): any pad slipping."""
        return (self.slip_speed > SLIP_SPEED).any(axis=1)


def sample_at(t_src: np.ndarray, values: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Latest value at or before each time ``t``: :func:`latest_at_or_before` without lag."""
    return latest_at_or_before(t_src, values, t, lag=0.0)


@dataclass
class FrameSet:
    """Per-frame view of a trial (what detectors consume and are scored on)."""

    frames: list[FeatureFrame]
    stamp: np.ndarray  # (F,) [s]
    log_energy: np.ndarray  # (F, C, B) float32
    effort: np.ndarray  # (F, J) float32
    d_effort: np.ndarray  # (F, J) float32
    labels: np.ndarray  # (F, C) bool, per-pad truth at the frame stamp
    trial: Trial
    loads: list[PadLoad] | None = None  # one per PzR frame of the trial (rsc_sensing.pad_load.track)
    load_index: np.ndarray | None = None  # (F,) int: the PzR frame paired with each frame, -1 = none

    def pad_loads(self) -> list[PadLoad | None]:
        """The :class:`PadLoad` each frame is paired with, as the detector's ``step`` takes it."""
        if self.loads is None or self.load_index is None:
            return [None] * len(self.frames)
        return [self.loads[i] if i >= 0 else None for i in self.load_index]

    def load_features(self) -> tuple[np.ndarray, np.ndarray]:
        """(F, C, 3) float32 :meth:`PadLoad.features` per frame (0 where none) and validity (F,)."""
        c = self.log_energy.shape[1]
        feats = np.zeros((len(self.stamp), c, 3), np.float32)
        if self.loads is None or self.load_index is None:
            return feats, np.zeros(len(self.stamp), bool)
        table = np.stack([ld.features() for ld in self.loads]) if self.loads else np.zeros((0, c, 3), np.float32)
        valid = self.load_index >= 0
        feats[valid] = table[self.load_index[valid]]
        return feats, valid

    def __getstate__(self) -> dict:
        # Pickle compactly (trial caches): frames as arrays, without the raw PzE.
        state = dict(self.__dict__)
        fr = state.pop("frames")
        state["_frames"] = (
            np.array([f.last_sample_index for f in fr], dtype=np.int64),
            np.stack([f.channel_valid for f in fr]) if fr else np.zeros((0, 0), bool),
            np.array([f.continuity for f in fr], dtype=np.uint8),
            [f.status_message for f in fr],
        )
        tr = state["trial"]
        state["trial"] = dataclasses.replace(tr, pze=np.zeros((0, tr.pze.shape[1]), np.float32), pzr=None)
        return state

    def __setstate__(self, state: dict) -> None:
        idx, valid, cont, msgs = state.pop("_frames")
        state["frames"] = [
            FeatureFrame(int(i), float(t), le, v, int(c), m)
            for i, t, le, v, c, m in zip(idx, state["stamp"], state["log_energy"], valid, cont, msgs, strict=True)
        ]
        state.setdefault("loads", None)
        state.setdefault("load_index", None)
        self.__dict__.update(state)


def paired_loads(trial: Trial, stamp: np.ndarray) -> tuple[list[PadLoad] | None, np.ndarray | None]:
    """The trial's pad loads and, per frame stamp, the index of the one paired (PZR_LAG
    pairing, -1 if none or older than PZR_MAX_AGE)."""
    if trial.pzr_t is None or trial.pzr is None or len(trial.pzr_t) == 0:
        return None, None
    pzr = np.asarray(trial.pzr, dtype=np.float32).reshape(len(trial.pzr_t), trial.pzr.shape[1], -1)
    loads = track(trial.pzr_t, pzr, trial.pzr_pitch)
    t_src = np.asarray(trial.pzr_t, dtype=float)
    t_want = np.asarray(stamp, dtype=float) - PZR_LAG
    idx = index_at_or_before(t_src, stamp, PZR_LAG)
    ok = (idx >= 0) & (t_want - t_src[np.clip(idx, 0, None)] <= PZR_MAX_AGE)
    return loads, np.where(ok, idx, -1)


def frame_dataset(trial: Trial, config: FeatureConfig) -> FrameSet:
    """Features, efforts and labels of ``trial`` at every frame."""
    ex = PzeFeatureExtractor(config)
    frames = ex.push(trial.first_sample_index, trial.pze, trial.pze_t0, trial.sample_rate)
    stamp = np.array([f.stamp for f in frames])
    le = np.stack([f.log_energy for f in frames]) if frames else np.zeros((0, config.num_channels, config.num_bands))
    # The pairing policy of the live node (rsc_slip_detector.pairing), EFFORT_LAG included.
    eff = latest_at_or_before(trial.effort_t, trial.effort, stamp, EFFORT_LAG).astype(np.float32)
    d_eff = np.zeros_like(eff)
    d_eff[1:] = eff[1:] - eff[:-1]
    labels = sample_at(trial.truth_t, trial.slip_speed, stamp) > SLIP_SPEED
    loads, load_index = paired_loads(trial, stamp)
    return FrameSet(frames, stamp, le.astype(np.float32), eff, d_eff, labels, trial, loads, load_index)


# ---------------------------------------------------------------------------------------
# Synthetic trials: used by the tests (before and beside the simulator) and the benchmark.
# ---------------------------------------------------------------------------------------


def synthetic_trial(
    seed: int,
    duration: float = 1.2,
    slip: bool = True,
    sample_rate: float = 10_000.0,
    num_channels: int = len(PAD_NAMES),
    num_joints: int = len(JOINT_NAMES),
) -> Trial:
    """A seeded synthetic PzE trial with known slip truth.

    Sensor noise, actuation hum, load transients (stress rate, low frequency, no slip) on
    the contacting pads, and, if ``slip``, one slip event on some of them: broadband
    friction vibration (300 Hz-2.5 kHz) with stick-slip bursts, and a torque change.
    """
    if duration < 1.0:
        raise ValueError(f"duration must be >= 1.0 s (slip between 0.3 s and the end - 0.5 s), got {duration!r}")
    rng = np.random.default_rng(seed)
    n = round(duration * sample_rate)
    t = np.arange(n) / sample_rate
    x = rng.normal(0.0, rng.uniform(0.5e-3, 2e-3), size=(n, num_channels))
    hum_f = rng.uniform(50, 150)
    x += rng.uniform(0, 2e-3) * np.sin(2 * np.pi * hum_f * t)[:, None] * rng.uniform(0.3, 1, num_channels)
    contact = rng.choice(num_channels, size=rng.integers(2, 7), replace=False)
    b_lo, a_lo = signal.butter(2, 60.0, fs=sample_rate)
    for _ in range(rng.integers(1, 4)):  # load transients: pressing/releasing, no slip
        c0, dur = rng.uniform(0.05, duration - 0.1), rng.uniform(0.02, 0.1)
        env = np.clip((t - c0) / dur, 0, 1)
        bump = np.gradient(0.5 - 0.5 * np.cos(np.pi * env)) * sample_rate * dur
        x[:, contact] += signal.lfilter(b_lo, a_lo, bump)[:, None] * rng.uniform(5e-3, 3e-2, len(contact))
    slip_speed = np.zeros((n, num_channels))
    m_t = np.arange(0, n, 10)  # joint states at 1 kHz
    effort = np.tile(rng.uniform(-0.5, 0.5, num_joints), (len(m_t), 1))
    effort += rng.normal(0, 2e-3, effort.shape)
    if slip:
        t_on = rng.uniform(0.3, duration - 0.5)
        t_off = t_on + rng.uniform(0.05, 0.35)
        pads = rng.choice(contact, size=rng.integers(1, len(contact) + 1), replace=False)
        speed = np.where((t >= t_on) & (t < t_off), rng.uniform(5e-3, 5e-2), 0.0)
        b_hi, a_hi = signal.butter(2, [300.0, 2500.0], btype="bandpass", fs=sample_rate)
        for p in pads:
            vib = signal.lfilter(b_hi, a_hi, rng.normal(size=n)) * rng.uniform(5e-3, 3e-2)
            bursts = (rng.random(n) < rng.uniform(20, 80) / sample_rate).astype(float)
            ring = np.exp(-np.arange(80) / 15.0) * np.sin(2 * np.pi * rng.uniform(800, 2000) * np.arange(80) / sample_rate)
            vib += np.convolve(bursts, ring)[:n] * rng.uniform(0.01, 0.05)
            x[:, p] += vib * (speed > 0)
            slip_speed[:, p] = speed
        on = (m_t / sample_rate >= t_on) & (m_t / sample_rate < t_off)
        effort[on] += rng.normal(0, 0.05, num_joints)
    return Trial(
        pze=x,
        pze_t0=0.0,
        sample_rate=sample_rate,
        effort_t=m_t / sample_rate,
        effort=effort,
        truth_t=t[::10],
        slip_speed=slip_speed[::10],
        scenario="synthetic" if slip else "synthetic_no_slip",
        seed=seed,
    )
