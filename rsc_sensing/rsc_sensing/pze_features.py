"""Streaming PzE feature extraction: continuity checks, causal band-pass, short-window FFT.

ROS-free core of the ``pze_stream`` node (and of the offline replay, training and
benchmarks). Raw chunks of interleaved samples go in; one :class:`FeatureFrame` per hop
comes out, carrying the log10 band energies of every channel over the last
``window_samples`` band-passed samples, stamped with the sensor time of the newest one.

Frames are aligned to the absolute acquisition index: a frame ends on sample ``i`` when
``(i + 1) % hop_samples == 0``, sample ``i`` is present and the current run (continuous,
or bridged over short gaps) spans at least ``window_samples`` samples. The output therefore does not depend on how the stream was
cut into chunks, and a sample never influences a frame that ends before it (causality).

Continuity (per chunk, on ``first_sample_index``):

- short gap (index > expected by at most ``max_bridge_samples``, default 200 = 20 ms at
  10 kHz): bridged. The run goes on (frames stay on the same index grid, none ends on a
  missing sample); the missing samples are marked missing in the window history, never
  invented: their rows are zeros and each band energy of a window that holds some is
  divided by the fraction of the Hann window power ``sum(w^2)`` on the samples present,
  the normalisation that keeps the expected band energy of a stationary signal (a gappy
  periodogram). Every frame whose window holds missing samples is flagged
  ``CONTINUITY_BRIDGED`` ("bridged gap of N samples before index I"); a window that
  holds only a few samples gives a noisy estimate, which the flag says.
  The band-pass is an IIR filter whose state must cross the gap. It is run through the
  gap on the mean of the last ``window_samples`` raw samples: the DC offset and slow drift
  below the pass band, which the state holds at large amplitude, continue without a step
  (zero-filling a biased channel would ring for tens of ms at the offset's amplitude), and
  the in-band content, unpredictable over a gap, is taken as its expectation 0. A restart
  seeded on the first new sample (forgets the state) and a line to that sample (a ramp
  at the noise amplitude) were measured worse on the shipped bags and on white noise. What no fill can restore is the filter's response to the true missing
  samples: after the window has left the gap, features differ from the uninterrupted
  stream's by that response, mostly in the lowest band, and the difference decays with
  the slowest pole (30 Hz high-pass edge, time constant 7.5 ms); bands above 600 Hz are
  within ~2e-3 decade as soon as the window has left the gap;
- long gap (more than ``max_bridge_samples``): window and filter restart at the new index,
  the next frame is flagged ``CONTINUITY_GAP`` with the reason;
- duplicate or reordered chunk (index < expected by at most ``max_reorder_samples``,
  default 1 s of samples): the chunk is dropped, the next frame is flagged
  ``CONTINUITY_REORDERED``;
- index restart (index < expected by more than ``max_reorder_samples``: a driver that
  restarted its count, or the return after one chunk that jumped far ahead): window and
  filter restart at the new index, the next frame is flagged ``CONTINUITY_RESET`` with
  the reason (so a single bad index never stalls the stream);
- NaN/inf samples: replaced by zeros, the channel is invalid in every frame whose window
  contains one, the frame is flagged ``CONTINUITY_INVALID``;
- wrong channel count or sample rate: the chunk is rejected and the extractor reset, the
  next frame (of a correct chunk) is flagged ``CONTINUITY_RESET``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from rsc_common.config import setting, validate

#: [Hz] the mains frequencies :attr:`FeatureConfig.mains_notch` removes, and the notches' Q
#: (-3 dB width f / Q: 10 Hz at 50 Hz, 12 Hz at 60 Hz; they ring out in ~Q / (pi f) = 30 ms).
MAINS_HZ = (50.0, 60.0)
MAINS_NOTCH_Q = 5.0


def mains_notch_sos(sample_rate: float) -> list[np.ndarray]:
    """Second-order sections (each shape (1, 6)) of the notches at :data:`MAINS_HZ`."""
    out = []
    for f in MAINS_HZ:
        b, a = signal.iirnotch(f, MAINS_NOTCH_Q, fs=sample_rate)
        out.append(np.concatenate([b, a])[None, :])
    return out


try:  # scipy's C core of sosfilt, without the ~50 us of argument handling per call
    from scipy.signal._sosfilt import _sosfilt as _sosfilt_core
except ImportError:  # pragma: no cover - another scipy layout: the public function
    _sosfilt_core = None


def sosfilt_columns(sos: np.ndarray, x: np.ndarray, zi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``scipy.signal.sosfilt(sos, x, axis=0, zi=zi)`` for ``x`` of shape (n, C) and ``zi``
    of shape (sections, 2, C): the same numbers (tested equal), through scipy's C core
    when it is there. A streaming chunk is ~10 samples, where the public function's
    argument handling costs 15x the filtering (53 vs 3.3 us measured)."""
    if _sosfilt_core is None:
        return signal.sosfilt(sos, x, axis=0, zi=zi)
    # Fresh writable copies: the core filters y and updates z in place.
    y = np.array(x.T, dtype=np.float64, order="C")  # (C, n)
    z = np.array(zi.transpose(2, 0, 1), dtype=np.float64, order="C")  # (C, sections, 2)
    _sosfilt_core(np.ascontiguousarray(sos, dtype=np.float64), y, z)
    return y.T, z.transpose(1, 2, 0)

# Continuity codes, equal to the PzeFeatures.CONTINUITY_* constants of rsc_msgs.
CONTINUITY_OK = 0
CONTINUITY_GAP = 1
CONTINUITY_REORDERED = 2
CONTINUITY_INVALID = 3
CONTINUITY_RESET = 4
CONTINUITY_BRIDGED = 5

#: [samples] default longest gap that is bridged (20 ms at 10 kHz); longer gaps restart.
DEFAULT_MAX_BRIDGE_SAMPLES = 200

#: [s] default reorder horizon: a chunk starting more than this (in samples of the
#: configured rate) before the expected index restarts the stream instead of being dropped.
DEFAULT_REORDER_HORIZON_S = 1.0

#: Largest acquisition index a chunk may reach (the index arithmetic is int64).
MAX_SAMPLE_INDEX = 2**63 - 1

# Precedence of the codes when several apply to one frame (the strongest is reported).
_RANK = {
    CONTINUITY_OK: 0,
    CONTINUITY_INVALID: 1,
    CONTINUITY_REORDERED: 2,
    CONTINUITY_BRIDGED: 3,
    CONTINUITY_GAP: 4,
    CONTINUITY_RESET: 5,
}

#: Every continuity code a frame can carry.
CONTINUITY_CODES: tuple[int, ...] = tuple(sorted(_RANK))

#: [V^2] floor added to band energies before log10 (a silent channel gives -14).
ENERGY_FLOOR = 1e-14

DEFAULT_BAND_EDGES_HZ: tuple[float, ...] = (30.0, 300.0, 600.0, 1200.0, 2500.0)


@dataclass(frozen=True)
class FeatureConfig:
    """Feature layout: everything a consumer (or a model file) must agree on.

    Parameters
    ----------
    sample_rate : float
        [Hz] PzE sampling rate.
    num_channels : int
        Channels (pads) per chunk.
    window_samples : int
        FFT analysis window [samples] (Hann).
    hop_samples : int
        Samples between consecutive frames [samples].
    band_edges_hz : sequence of float, shape (B + 1,)
        Increasing band edges [Hz]; band b covers FFT bins with centre in
        [edges[b], edges[b + 1]). Every band must hold at least one bin.
    filter_low_hz, filter_high_hz : float
        [Hz] pass band of the causal Butterworth band-pass.
    filter_order : int
        Butterworth order of each edge (the band-pass has 2 * order poles).
    """

    sample_rate: float = setting(10_000.0, "Expected PzE sampling rate; chunks at another rate are rejected", unit="Hz",
                                 low=100.0, high=1e6, read_only=True)
    num_channels: int = setting(12, "Expected PzE channel count; other chunks are rejected", unit="1", low=1, high=1024,
                                read_only=True)
    window_samples: int = setting(64, "FFT analysis window (Hann)", unit="samples", low=16, high=4096)
    hop_samples: int = setting(16, "Samples between two feature frames", unit="samples", low=1, high=4096)
    band_edges_hz: tuple[float, ...] = setting(
        DEFAULT_BAND_EDGES_HZ, "Increasing band edges of the log band energies; each band must hold an FFT bin",
        unit="Hz", low=0.0, high=5000.0)
    filter_low_hz: float = setting(30.0, "Lower edge of the causal band-pass", unit="Hz", low=1.0, high=5000.0)
    filter_high_hz: float = setting(2500.0, "Upper edge of the causal band-pass", unit="Hz", low=1.0, high=5000.0)
    filter_order: int = setting(2, "Butterworth order per edge of the band-pass", unit="1", low=1, high=8,
                                read_only=True)
    mains_notch: bool = setting(
        False, "Notch filters at the mains frequencies (50 and 60 Hz, Q 5) after the band-pass: hum removed, "
        "whichever grid the lab is on. A model trained with them needs them on", unit="bool")

    def __post_init__(self) -> None:
        object.__setattr__(self, "band_edges_hz", tuple(self.band_edges_hz))
        validate(self)  # types and ranges, the pze_stream node's parameter bounds
        object.__setattr__(self, "band_edges_hz", tuple(float(e) for e in self.band_edges_hz))
        nyq = 0.5 * self.sample_rate
        if not 0.0 < self.filter_low_hz < self.filter_high_hz < nyq:
            raise ValueError(
                f"band-pass must satisfy 0 < low < high < Nyquist ({nyq} Hz), "
                f"got {self.filter_low_hz!r}..{self.filter_high_hz!r} Hz"
            )
        edges = np.asarray(self.band_edges_hz)
        if edges.size < 2 or np.any(np.diff(edges) <= 0) or edges[0] < 0 or edges[-1] > nyq:
            raise ValueError(
                f"band_edges_hz must be >= 2 increasing values in [0, {nyq}] Hz, got {list(self.band_edges_hz)}"
            )
        counts = self.band_matrix().sum(axis=0)
        empty = [i for i, n in enumerate(counts) if n == 0]
        if empty:
            res = self.sample_rate / self.window_samples
            bands = [(self.band_edges_hz[i], self.band_edges_hz[i + 1]) for i in empty]
            raise ValueError(
                f"bands {bands} Hz hold no FFT bin with window_samples={self.window_samples} "
                f"(bin spacing {res:.1f} Hz): widen them or lengthen the window"
            )

    @property
    def num_bands(self) -> int:
        return len(self.band_edges_hz) - 1

    @property
    def band_low_hz(self) -> np.ndarray:
        return np.asarray(self.band_edges_hz[:-1])

    @property
    def band_high_hz(self) -> np.ndarray:
        return np.asarray(self.band_edges_hz[1:])

    @property
    def window_s(self) -> float:
        """[s] analysis window length."""
        return self.window_samples / self.sample_rate

    @property
    def hop_s(self) -> float:
        """[s] time between frames."""
        return self.hop_samples / self.sample_rate

    def band_matrix(self) -> np.ndarray:
        """0/1 matrix, shape (window_samples // 2 + 1, B): bin k belongs to band b."""
        freqs = np.fft.rfftfreq(self.window_samples, 1.0 / self.sample_rate)
        lo = np.asarray(self.band_edges_hz[:-1])
        hi = np.asarray(self.band_edges_hz[1:])
        return ((freqs[:, None] >= lo[None, :]) & (freqs[:, None] < hi[None, :])).astype(float)

    def to_dict(self) -> dict:
        return {
            "sample_rate": self.sample_rate,
            "num_channels": self.num_channels,
            "window_samples": self.window_samples,
            "hop_samples": self.hop_samples,
            "band_edges_hz": list(self.band_edges_hz),
            "filter_low_hz": self.filter_low_hz,
            "filter_high_hz": self.filter_high_hz,
            "filter_order": self.filter_order,
            "mains_notch": self.mains_notch,
        }

    @classmethod
    def from_dict(cls, d: dict) -> FeatureConfig:
        return cls(
            sample_rate=float(d["sample_rate"]),
            num_channels=int(d["num_channels"]),
            window_samples=int(d["window_samples"]),
            hop_samples=int(d["hop_samples"]),
            band_edges_hz=tuple(float(e) for e in d["band_edges_hz"]),
            filter_low_hz=float(d["filter_low_hz"]),
            filter_high_hz=float(d["filter_high_hz"]),
            filter_order=int(d["filter_order"]),
            mains_notch=bool(d.get("mains_notch", False)),  # models trained before the notch existed: off
        )


@dataclass
class FeatureFrame:
    """One feature frame (the content of a ``rsc_msgs/PzeFeatures``).

    Attributes
    ----------
    last_sample_index : int
        Acquisition index of the newest sample in the window.
    stamp : float
        [s] sensor time of that sample.
    log_energy : ndarray, shape (C, B), float32
        [log10(V^2)] band energy of each channel in each band.
    channel_valid : ndarray, shape (C,), bool
        False where the window held non-finite samples of that channel.
    continuity : int
        One of the ``CONTINUITY_*`` codes.
    status_message : str
        Detail of the continuity flag ('' when OK).
    """

    last_sample_index: int
    stamp: float
    log_energy: np.ndarray
    channel_valid: np.ndarray
    continuity: int = CONTINUITY_OK
    status_message: str = ""


@dataclass(frozen=True)
class ContinuityEvent:
    """A fault seen on the input stream (for the log and the counters)."""

    code: int
    first_sample_index: int
    message: str


@dataclass
class _Counters:
    chunks: int = 0
    frames: int = 0
    gaps: int = 0  # gaps longer than max_bridge_samples (window restarted)
    bridged_gaps: int = 0  # gaps of at most max_bridge_samples (window history kept)
    missing_samples: int = 0  # samples missing in all gaps, bridged or not
    bridged_samples: int = 0  # samples missing in the bridged gaps
    dropped_chunks: int = 0
    index_restarts: int = 0  # chunks far behind the expected index (stream restarted on them)
    invalid_samples: int = 0
    rejected_chunks: int = 0
    extra: dict = field(default_factory=dict)


class PzeFeatureExtractor:
    """Streaming feature extractor (one instance per PzE stream).

    Parameters
    ----------
    config : FeatureConfig
        Layout of the stream and of the features.
    max_bridge_samples : int
        [samples] longest gap that is bridged (window and filter state kept, frames flagged
        ``CONTINUITY_BRIDGED``); a longer one restarts the run (``CONTINUITY_GAP``). 0
        restarts at every gap. Not part of :class:`FeatureConfig`: it changes no feature
        of a continuous stream, so a model file does not depend on it.
    max_reorder_samples : int, optional
        [samples] a chunk at most this far behind the expected index is a duplicate or
        reordered one (dropped, ``CONTINUITY_REORDERED``); farther behind, the stream
        restarts at its index (``CONTINUITY_RESET``). Default: 1 s of samples.

    Examples
    --------
    >>> ex = PzeFeatureExtractor(FeatureConfig(num_channels=2))
    >>> frames = ex.push(0, np.zeros((160, 2)), t0=0.0, rate=10_000.0)
    >>> [f.last_sample_index for f in frames]
    [63, 79, 95, 111, 127, 143, 159]
    """

    def __init__(
        self, config: FeatureConfig | None = None, max_bridge_samples: int = DEFAULT_MAX_BRIDGE_SAMPLES,
        max_reorder_samples: int | None = None,
    ) -> None:
        self.config = config or FeatureConfig()
        c = self.config
        self.max_bridge_samples = max_bridge_samples
        #: [samples] a chunk this far or less behind the expected index is a duplicate or
        #: reordered (dropped); farther behind, the stream restarts at its index.
        self.max_reorder_samples = (
            round(DEFAULT_REORDER_HORIZON_S * c.sample_rate) if max_reorder_samples is None else int(max_reorder_samples)
        )
        self._sos = signal.butter(
            c.filter_order, [c.filter_low_hz, c.filter_high_hz], btype="bandpass", fs=c.sample_rate, output="sos"
        )
        if c.mains_notch:
            self._sos = np.vstack([self._sos, *mains_notch_sos(c.sample_rate)])
        self._sos_zi = signal.sosfilt_zi(self._sos)  # (sections, 2), unit-step steady state
        self._win = np.hanning(c.window_samples + 2)[1:-1]  # strictly positive Hann taps
        self._taps = np.arange(c.window_samples)  # offsets of a window's samples from its first
        # One-sided band power [V^2]: 2 |X_k|^2 / (N sum w^2) summed over the band's bins.
        self._scale = 2.0 / (c.window_samples * float(np.sum(self._win**2)))
        self._cum_w2 = np.concatenate([[0.0], np.cumsum(self._win**2)])  # window power of taps [0, k)
        self._bands = c.band_matrix()
        self.counters = _Counters()
        self._events: list[ContinuityEvent] = []
        self._pending_code = CONTINUITY_RESET
        self._pending_msg = "stream start"
        self._clear_run()
        self._expected: int | None = None

    @property
    def max_bridge_samples(self) -> int:
        """[samples] longest gap that is bridged; longer gaps restart the run."""
        return self._max_bridge

    @max_bridge_samples.setter
    def max_bridge_samples(self, n: int) -> None:
        if int(n) != n or n < 0:
            raise ValueError(f"max_bridge_samples must be an integer >= 0, got {n!r}")
        self._max_bridge = int(n)

    # -- state ---------------------------------------------------------------------------
    def _clear_run(self) -> None:
        """Forget the filter state and the window history (a new continuous run starts)."""
        self._zi: np.ndarray | None = None
        self._hist = np.zeros((0, self.config.num_channels))
        self._raw_tail = np.zeros((0, self.config.num_channels))  # last <= window_samples raw samples of the run
        self._bridged: list[tuple[int, int]] = []  # (first missing index, count) of gaps still in reach
        self._run_start: int | None = None
        self._last_bad = np.full(self.config.num_channels, -1, dtype=np.int64)

    def reset(self, reason: str = "reset") -> None:
        """Restart from scratch: the next accepted chunk starts a new run (flag RESET)."""
        self._clear_run()
        self._expected = None
        self._flag(CONTINUITY_RESET, reason)

    def _flag(self, code: int, msg: str) -> None:
        # The strongest pending flag wins: RESET > GAP > REORDERED.
        if _RANK[code] >= _RANK[self._pending_code]:
            self._pending_code, self._pending_msg = code, msg
        else:
            self._pending_msg = f"{self._pending_msg}; {msg}"

    def _event(self, code: int, first: int, msg: str) -> None:
        self._events.append(ContinuityEvent(code, first, msg))

    def pop_events(self) -> list[ContinuityEvent]:
        """The continuity events seen since the last call (oldest first)."""
        ev, self._events = self._events, []
        return ev

    @property
    def expected_index(self) -> int | None:
        """Acquisition index of the next sample the extractor expects (None after reset)."""
        return self._expected

    # -- input ---------------------------------------------------------------------------
    def push(self, first_sample_index: int, samples: np.ndarray, t0: float, rate: float) -> list[FeatureFrame]:
        """Feed one chunk; return the frames that end inside it.

        Parameters
        ----------
        first_sample_index : int
            Acquisition index of ``samples[0]``.
        samples : array-like, shape (n, C)
            [V] raw samples, sample-major (row s = sample s of every channel).
        t0 : float
            [s] sensor time of ``samples[0]``.
        rate : float
            [Hz] sampling rate the chunk declares.

        Returns
        -------
        list of FeatureFrame
            Oldest first; empty if no frame ends in the chunk or the chunk was dropped.

        Raises
        ------
        ValueError
            If ``samples`` is not 2-D, or ``first_sample_index`` is negative or the chunk
            would end past :data:`MAX_SAMPLE_INDEX` (malformed call, not a stream fault:
            the node refuses such a chunk before).
        """
        x = np.asarray(samples, dtype=float)
        if x.ndim != 2:
            raise ValueError(f"samples must have shape (n, C), got shape {x.shape}")
        first = int(first_sample_index)
        if first < 0 or first + x.shape[0] > MAX_SAMPLE_INDEX:
            raise ValueError(
                f"first_sample_index must be in [0, 2^63 - 1 - n] for a chunk of n = {x.shape[0]} samples, "
                f"got {first_sample_index!r}"
            )
        c = self.config
        self.counters.chunks += 1
        n = x.shape[0]
        if x.shape[1] != c.num_channels:
            self._reject(first, f"chunk has {x.shape[1]} channels, expected {c.num_channels}")
            return []
        if not (math.isfinite(rate) and abs(rate - c.sample_rate) <= 1e-6 * c.sample_rate):
            self._reject(first, f"chunk sample rate {rate!r} Hz differs from the configured {c.sample_rate} Hz")
            return []
        if n == 0:
            return []
        bridge = 0
        if self._expected is not None:
            if first < self._expected - self.max_reorder_samples:
                # Far behind: not a late chunk but a new count (driver restart, or the
                # stream coming back after one chunk that jumped ahead). Resync on it.
                self.counters.index_restarts += 1
                msg = (
                    f"first_sample_index {first} is {self._expected - first} samples before the expected "
                    f"{self._expected} (more than max_reorder_samples={self.max_reorder_samples}): index restart, "
                    "window restarted at the new index"
                )
                self._event(CONTINUITY_RESET, first, msg)
                self._clear_run()
                self._flag(CONTINUITY_RESET, msg)
            elif first < self._expected:
                self.counters.dropped_chunks += 1
                msg = (
                    f"duplicated or reordered chunk dropped: first_sample_index {first} < expected {self._expected}"
                )
                self._event(CONTINUITY_REORDERED, first, msg)
                self._flag(CONTINUITY_REORDERED, msg)
                return []
            if first > self._expected:
                missing = first - self._expected
                self.counters.missing_samples += missing
                if missing <= self._max_bridge:
                    bridge = missing
                    self.counters.bridged_gaps += 1
                    self.counters.bridged_samples += missing
                    self._event(
                        CONTINUITY_BRIDGED,
                        first,
                        f"bridged gap of {missing} samples before index {first} (expected {self._expected}); "
                        "window history kept, the missing samples left out of the band energies",
                    )
                else:
                    self.counters.gaps += 1
                    msg = (
                        f"gap of {missing} samples before index {first} (expected {self._expected}) is longer than "
                        f"max_bridge_samples={self._max_bridge}; window restarted"
                    )
                    self._event(CONTINUITY_GAP, first, msg)
                    self._clear_run()
                    self._flag(CONTINUITY_GAP, msg)
        self._expected = first + n

        bad = ~np.isfinite(x)
        any_bad = bool(bad.any())
        if any_bad:
            nbad = int(bad.sum())
            self.counters.invalid_samples += nbad
            chans = sorted(set(np.nonzero(bad)[1].tolist()))
            self._event(CONTINUITY_INVALID, first, f"{nbad} non-finite samples on channels {chans} replaced by 0")
            x = np.where(bad, 0.0, x)

        if bridge:
            self._bridge(first, bridge)
        if self._zi is None:
            self._zi = self._sos_zi[:, :, None] * x[0][None, None, :]
            self._run_start = first
        y, self._zi = sosfilt_columns(self._sos, x, self._zi)
        self._raw_tail = np.concatenate([self._raw_tail, x])[-c.window_samples:]

        # Newest non-finite sample index up to each row, per channel (a clean chunk, the
        # usual case, changes nothing: every row holds the previous chunk's).
        last_bad_rows = None
        if any_bad:
            idx = np.arange(first, first + n, dtype=np.int64)
            last_bad_rows = np.maximum.accumulate(np.where(bad, idx[:, None], -1), axis=0)
            last_bad_rows = np.maximum(last_bad_rows, self._last_bad[None, :])
            self._last_bad = last_bad_rows[-1].copy()

        w = c.window_samples
        ext = np.concatenate([self._hist, y], axis=0)
        ext0 = first - self._hist.shape[0]  # acquisition index of ext[0]
        self._hist = ext[-(w - 1):] if w > 1 else ext[:0]
        # Forget the bridged gaps no window of this chunk (or a later one) reaches.
        self._bridged = [(g0, m) for g0, m in self._bridged if g0 + m > first - w + 1]

        # Frame ends e in [first, first + n): (e + 1) % hop == 0 and a full window in this run.
        hop = c.hop_samples
        e_lo = max(first, self._run_start + w - 1)
        e_first = e_lo + ((-(e_lo + 1)) % hop)
        ends = np.arange(e_first, first + n, hop, dtype=np.int64)
        if ends.size == 0:
            return []
        starts = ends - w + 1 - ext0
        # (F, C, w): the window of each frame (a gather, not sliding_window_view: ~20 us less
        # per chunk of Python around the same values).
        windows = ext[starts[:, None] + self._taps].transpose(0, 2, 1)
        spec = np.fft.rfft(windows * self._win, axis=-1)
        power = (spec.real**2 + spec.imag**2) * self._scale  # (F, C, K)
        energy = power @ self._bands  # (F, C, B)
        gappy = np.zeros(ends.size, dtype=bool)
        if self._bridged:
            # Missing rows are zeros: rescale by the window power of the samples present,
            # so a stationary signal keeps its expected band energy.
            lo = ends - w + 1  # acquisition index of each window's first tap
            lost = np.zeros(ends.size)
            for g0, m in self._bridged:
                a = np.clip(g0 - lo, 0, w)
                b = np.maximum(np.clip(g0 + m - lo, 0, w), a)
                lost += self._cum_w2[b] - self._cum_w2[a]
            gappy = lost > 0.0
            total = self._cum_w2[-1]
            energy[gappy] *= (total / (total - lost[gappy]))[:, None, None]
        log_e = np.log10(energy + ENERGY_FLOOR).astype(np.float32)
        newest_bad = self._last_bad[None, :] if last_bad_rows is None else last_bad_rows[ends - first]
        valid = newest_bad < (ends - w + 1)[:, None]  # (F, C)

        frames: list[FeatureFrame] = []
        for k, e in enumerate(ends.tolist()):
            code, msg = CONTINUITY_OK, ""
            if self._pending_code != CONTINUITY_OK:
                code, msg = self._pending_code, self._pending_msg
                self._pending_code, self._pending_msg = CONTINUITY_OK, ""
            if gappy[k]:
                lo = e - w + 1
                extra = "; ".join(
                    f"bridged gap of {m} samples before index {g0 + m}" for g0, m in self._bridged if g0 + m > lo
                )
                if _RANK[CONTINUITY_BRIDGED] > _RANK[code]:
                    msg = f"{extra}; {msg}" if msg else extra
                    code = CONTINUITY_BRIDGED
                else:
                    msg = f"{msg}; {extra}"
            if not valid[k].all():
                bad_ch = np.nonzero(~valid[k])[0].tolist()
                extra = f"channels {bad_ch} held non-finite samples (zeroed)"
                if code == CONTINUITY_OK:
                    code, msg = CONTINUITY_INVALID, extra
                else:
                    msg = f"{msg}; {extra}"
            frames.append(
                FeatureFrame(
                    last_sample_index=e,
                    stamp=t0 + (e - first) / rate,
                    log_energy=log_e[k],
                    channel_valid=valid[k].copy(),
                    continuity=code,
                    status_message=msg,
                )
            )
        self.counters.frames += len(frames)
        return frames

    def _bridge(self, first: int, missing: int) -> None:
        """Carry the run over ``missing`` absent samples that end just before ``first``.

        The window history gets ``missing`` rows of zeros, listed in ``_bridged`` so the
        band energies of the windows that hold them are rescaled to the samples present. The filter runs through the gap on the mean of the last window of
        raw samples (see the module docstring); its outputs there are discarded.
        """
        fill = np.broadcast_to(self._raw_tail.mean(axis=0), (missing, self.config.num_channels))
        _, self._zi = sosfilt_columns(self._sos, fill, self._zi)
        w = self.config.window_samples
        keep = min(missing, w - 1)
        self._hist = np.concatenate([self._hist, np.zeros((keep, self.config.num_channels))])[-(w - 1):]
        self._bridged.append((first - missing, missing))

    def _reject(self, first: int, why: str) -> None:
        self.counters.rejected_chunks += 1
        msg = f"chunk at index {first} rejected: {why}; extractor reset"
        self._event(CONTINUITY_RESET, first, msg)
        self._clear_run()
        self._expected = None
        self._flag(CONTINUITY_RESET, msg)

    def push_interleaved(
        self, first_sample_index: int, data: Sequence[float] | np.ndarray, num_channels: int, t0: float, rate: float
    ) -> list[FeatureFrame]:
        """Like :meth:`push`, from interleaved data (``data[s * num_channels + c]``).

        A length that is not a multiple of ``num_channels`` is a rejected chunk.
        """
        arr = np.asarray(data, dtype=float).ravel()
        if num_channels < 1 or arr.size % num_channels != 0:
            self.counters.chunks += 1
            self._reject(
                int(first_sample_index), f"{arr.size} values cannot be {num_channels} interleaved channels"
            )
            return []
        return self.push(first_sample_index, arr.reshape(-1, num_channels), t0, rate)


def extract_all(
    samples: np.ndarray, config: FeatureConfig | None = None, t0: float = 0.0, first_sample_index: int = 0
) -> list[FeatureFrame]:
    """Frames of a whole recording at once (same result as any chunking of it).

    Parameters
    ----------
    samples : array-like, shape (n, C)
        [V] raw samples.
    config : FeatureConfig, optional
        Feature layout (default: :class:`FeatureConfig` with C channels).
    t0 : float
        [s] sensor time of ``samples[0]``.
    first_sample_index : int
        Acquisition index of ``samples[0]``.
    """
    x = np.asarray(samples, dtype=float)
    if x.ndim != 2:
        raise ValueError(f"samples must have shape (n, C), got shape {x.shape}")
    cfg = config or FeatureConfig(num_channels=x.shape[1])
    return PzeFeatureExtractor(cfg).push(first_sample_index, x, t0, cfg.sample_rate)


def frames_to_arrays(frames: Sequence[FeatureFrame]) -> dict[str, np.ndarray]:
    """Stack frames: ``log_energy`` (F, C, B), ``stamp`` (F,), ``index`` (F,), ``valid`` (F, C), ``continuity`` (F,)."""
    if not frames:
        return {
            "log_energy": np.zeros((0, 0, 0), np.float32),
            "stamp": np.zeros(0),
            "index": np.zeros(0, np.int64),
            "valid": np.zeros((0, 0), bool),
            "continuity": np.zeros(0, np.uint8),
        }
    return {
        "log_energy": np.stack([f.log_energy for f in frames]),
        "stamp": np.array([f.stamp for f in frames]),
        "index": np.array([f.last_sample_index for f in frames], dtype=np.int64),
        "valid": np.stack([f.channel_valid for f in frames]),
        "continuity": np.array([f.continuity for f in frames], dtype=np.uint8),
    }
