"""Synthetic PzR frames from known contacts on the curved pad (ROS-free; tests, benchmarks).

A contact at surface coordinates (u0, s0) presses a footprint onto the pad; each taxel
reads the footprint's pressure averaged over its own area (pitch x pitch, in surface
coordinates), so the frame integrates to the contact force:
``sum(p) * pitch**2 * 1e3 == force`` for a footprint that lies entirely on the pad.

Two footprints: ``"gaussian"`` (isotropic Gaussian of standard deviation ``size`` [m]),
and ``"hertz"`` (Hertzian ellipsoid, p ~ sqrt(1 - r^2 / a^2), contact radius
``size`` [m]), so the estimator is not only checked against the model its edge fit
assumes.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from rsc_description.hand import PadGeometry


@dataclass(frozen=True)
class SyntheticContact:
    """A known contact on one pad.

    Attributes
    ----------
    u, s : float
        [m] Surface coordinates of the footprint centre.
    force : float
        [N] Normal force.
    size : float
        [m] Gaussian standard deviation, or Hertzian contact radius.
    shape : str
        ``"gaussian"`` or ``"hertz"``.
    """

    u: float
    s: float
    force: float
    size: float = 0.0015
    shape: str = "gaussian"


def _gauss_cell_fractions(centres: np.ndarray, half: float, mu: float, sigma: float) -> np.ndarray:
    erf = np.vectorize(math.erf)
    k = 1.0 / (sigma * math.sqrt(2.0))
    return 0.5 * (erf((centres + half - mu) * k) - erf((centres - half - mu) * k))


def render_pad(
    pad: PadGeometry,
    contacts: Sequence[SyntheticContact],
    noise_kpa: float = 0.0,
    rng: np.random.Generator | None = None,
    supersample: int = 9,
) -> np.ndarray:
    """Taxel pressures [kPa], shape (rows, cols), of one pad pressed by ``contacts``.

    Parameters
    ----------
    pad : PadGeometry
    contacts : sequence of SyntheticContact
    noise_kpa : float
        [kPa] Standard deviation of additive Gaussian noise per taxel (needs ``rng``).
    rng : numpy.random.Generator, optional
    supersample : int
        Sub-samples per taxel side for the Hertzian footprint.
    """
    u_c = (np.arange(pad.rows) - (pad.rows - 1) / 2) * pad.pitch
    s_c = (np.arange(pad.cols) - (pad.cols - 1) / 2) * pad.pitch
    half = 0.5 * pad.pitch
    cell = pad.pitch**2 * 1e3  # [N/kPa] force of 1 kPa over one taxel
    out = np.zeros((pad.rows, pad.cols))
    for c in contacts:
        if c.force < 0 or c.size <= 0:
            raise ValueError(f"contact needs force >= 0 and size > 0, got {c}")
        if c.shape == "gaussian":
            fu = _gauss_cell_fractions(u_c, half, c.u, c.size)
            fs = _gauss_cell_fractions(s_c, half, c.s, c.size)
            out += c.force * np.outer(fu, fs) / cell
        elif c.shape == "hertz":
            k = supersample
            off = (np.arange(k) + 0.5) / k * pad.pitch - half
            uu = (u_c[:, None] + off[None, :]).ravel()
            ss = (s_c[:, None] + off[None, :]).ravel()
            r2 = ((uu[:, None] - c.u) ** 2 + (ss[None, :] - c.s) ** 2) / c.size**2
            shape = np.sqrt(np.clip(1.0 - r2, 0.0, None))
            # p0 of a Hertzian disc: F = (2/3) pi a^2 p0.
            p0 = c.force / ((2.0 / 3.0) * math.pi * c.size**2) / 1e3
            out += p0 * shape.reshape(pad.rows, k, pad.cols, k).mean(axis=(1, 3))
        else:
            raise ValueError(f"unknown footprint shape {c.shape!r}; use 'gaussian' or 'hertz'")
    if noise_kpa > 0:
        if rng is None:
            raise ValueError("noise_kpa > 0 needs an rng")
        out = out + rng.normal(0.0, noise_kpa, out.shape)
    return out
