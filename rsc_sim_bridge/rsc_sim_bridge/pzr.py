"""Synthesis of the piezoresistive (PzR) 8 x 8 taxel frames (~100 Hz) from contact geometry.

Each contact point is mapped onto the curved pad surface (rsc_description PadGeometry:
``u`` along the phalanx toward the tip = row direction, ``s`` arc length across =
column direction) and spreads a Hertzian pressure footprint, p(r) = p0 sqrt(1 - r^2/a^2),
with a = (3 F R / (4 E*))^(1/3) and p0 = 3 F / (2 pi a^2) (R the equivalent radius of the
pad/object pair, E* the skin's effective modulus). Each taxel averages the pressure over
its area (sub-sampled), then the read-out adds per-taxel gain mismatch and offset (fixed
per seed), a first-order response lag, white noise, saturation and quantization. ROS-free.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np

from rsc_description.hand import PAD_NAMES, PadGeometry

N_PADS = len(PAD_NAMES)


@dataclass
class PzrParams:
    """Parameters of the PzR model (units in brackets)."""

    rate: float = 100.0  # [Hz] frame rate
    modulus: float = 1.0e6  # [Pa] effective contact modulus E* of the pad skin
    subsamples: int = 3  # per taxel side, for the area average
    gain_spread: float = 0.05  # [1] rms per-taxel gain mismatch
    offset_spread: float = 0.3  # [kPa] rms per-taxel offset
    noise: float = 0.3  # [kPa] rms read noise per frame
    lag: float = 0.005  # [s] first-order response time constant
    saturation: float = 300.0  # [kPa]
    adc_bits: int = 12

    @classmethod
    def from_dict(cls, d: dict | None) -> PzrParams:
        names = {f.name for f in fields(cls)}
        bad = set(d or {}) - names
        if bad:
            raise ValueError(f"unknown PzR parameters {sorted(bad)}; known: {sorted(names)}")
        p = cls(**(d or {}))
        if p.rate <= 0 or p.modulus <= 0 or p.subsamples < 1:
            raise ValueError(f"invalid PzR parameters {p}")
        return p

    def as_dict(self) -> dict:
        return asdict(self)


def hertz_radius(force: float | np.ndarray, radius: float, modulus: float) -> np.ndarray:
    """Hertz contact radius a [m] for normal force [N], equivalent radius [m], E* [Pa]."""
    return np.cbrt(3.0 * np.maximum(force, 0.0) * radius / (4.0 * modulus))


class PzrSynth:
    """Stateful PzR synthesizer.

    Parameters
    ----------
    params : PzrParams
    pad : PadGeometry
    object_radius : float
        [m] radius of curvature of the object at the contact (inf for a flat face).
    seed : int
    """

    def __init__(self, params: PzrParams, pad: PadGeometry, object_radius: float, seed: int) -> None:
        self.p = params
        self.pad = pad
        self.rng = np.random.default_rng(np.random.SeedSequence([int(seed), 0x5EED]))
        # Crossed cylinders (pad across, object along the traction axis): equivalent
        # sphere radius sqrt(R1 R2); a flat face meets the pad's own radius.
        self.r_eq = float(np.sqrt(pad.radius * object_radius)) if np.isfinite(object_radius) else pad.radius
        u, s = pad.taxel_uv()
        k = params.subsamples
        off = ((np.arange(k) + 0.5) / k - 0.5) * pad.pitch
        self.su = (u[:, :, None, None] + off[None, None, :, None]) * np.ones((1, 1, 1, k))
        self.ss = (s[:, :, None, None] + off[None, None, None, :]) * np.ones((1, 1, k, 1))
        self.gain = np.exp(params.gain_spread * self.rng.standard_normal((N_PADS, pad.rows, pad.cols)))
        self.offset = params.offset_spread * self.rng.standard_normal((N_PADS, pad.rows, pad.cols))
        self.state = np.zeros((N_PADS, pad.rows, pad.cols))
        self.lsb = params.saturation / (2**params.adc_bits - 1)
        self.t_last: float | None = None

    def pressure(self, u: np.ndarray, s: np.ndarray, f: np.ndarray) -> np.ndarray:
        """Ideal taxel pressures [kPa], shape (rows, cols), of contact points on one pad.

        Parameters
        ----------
        u, s : ndarray, shape (k,)
            [m] surface coordinates of the contact points.
        f : ndarray, shape (k,)
            [N] their normal forces.
        """
        out = np.zeros((self.pad.rows, self.pad.cols))
        for ui, si, fi in zip(np.atleast_1d(u), np.atleast_1d(s), np.atleast_1d(f), strict=True):
            if fi <= 0:
                continue
            a = float(hertz_radius(fi, self.r_eq, self.p.modulus))
            p0 = 3.0 * fi / (2.0 * np.pi * a * a)
            r2 = (self.su - ui) ** 2 + (self.ss - si) ** 2
            out += (p0 * np.sqrt(np.clip(1.0 - r2 / (a * a), 0.0, None))).mean(axis=(2, 3)) * 1e-3
        return out

    def frame(self, t: float, per_pad: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]]) -> np.ndarray:
        """One read-out at time ``t`` [s]: (12, rows, cols) float32 [kPa].

        ``per_pad`` maps a pad index to the (u, s, force) arrays of its contact points.
        """
        ideal = np.zeros_like(self.state)
        for k, (u, s, f) in per_pad.items():
            ideal[k] = self.pressure(u, s, f)
        dt = 1.0 / self.p.rate if self.t_last is None else max(t - self.t_last, 1e-6)
        self.t_last = t
        a = 1.0 - np.exp(-dt / self.p.lag) if self.p.lag > 0 else 1.0
        self.state += a * (ideal - self.state)
        y = self.state * self.gain + self.offset + self.p.noise * self.rng.standard_normal(self.state.shape)
        y = np.clip(y, 0.0, self.p.saturation)
        y = np.round(y / self.lsb) * self.lsb
        return y.astype(np.float32)


def centroid(pressures: np.ndarray, pad: PadGeometry, threshold: float = 2.0) -> tuple[float, float] | None:
    """Pressure-weighted centroid (u, s) [m] of taxels above ``threshold`` [kPa], or None."""
    p = np.asarray(pressures, dtype=float).reshape(pad.rows, pad.cols)
    w = np.where(p > threshold, p - threshold, 0.0)
    if w.sum() <= 0:
        return None
    u, s = pad.taxel_uv()
    return float((w * u).sum() / w.sum()), float((w * s).sum() / w.sum())
