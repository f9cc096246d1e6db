"""Thresholds and options of the contact estimator (ROS-free)."""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class ContactEstimatorConfig:
    """Thresholds and options of the contact estimator.

    Parameters
    ----------
    on_threshold_kpa : float
        [kPa] Peak taxel pressure that makes a new contact.
    off_threshold_kpa : float
        [kPa] Taxels at or above it belong to a blob; a held contact breaks when all its
        taxels fall below it. ``0 < off <= on``.
    min_taxels : int
        Smallest blob (active taxels) reported as a contact.
    reset_after : float
        [s] A gap between two frames longer than this (or time going backwards) forgets
        the hysteresis state: old contacts must be made again.
    edge_correction : bool
        Use the log-parabola location along axes where the border cuts the blob.
    response_time : float
        [s] Time constant of the taxels' first-order response (0: no compensation). When
        > 0, each pad frame is deconvolved with the previous one of the same pad,
        ``p = (y_k - b y_(k-1)) / (1 - b)``, ``b = exp(-dt / response_time)`` (the exact
        inverse of a first-order sensor sampled at the frame times), so a contact that
        breaks is seen in the first frame after it broke rather than after the reading
        decays; white noise grows by ``sqrt(1 + b^2) / (1 - b)`` (1.17 at 5 ms and 100 Hz).
    edge_ratio : float
        A blob that reaches a border row / column counts as cut by it along that axis when
        the border sample of its marginal pressure profile is at least this fraction of the
        profile's maximum (below, the lost tail and the centroid's bias are small).
    """

    on_threshold_kpa: float = 6.0
    off_threshold_kpa: float = 3.0
    min_taxels: int = 1
    reset_after: float = 0.5
    edge_correction: bool = True
    edge_ratio: float = 0.2
    response_time: float = 0.0

    def __post_init__(self) -> None:
        on, off = self.on_threshold_kpa, self.off_threshold_kpa
        if not (math.isfinite(on) and math.isfinite(off)):
            raise ValueError(f"thresholds must be finite, got on={on!r} off={off!r} kPa")
        if not 0.0 < off <= on:
            raise ValueError(f"need 0 < off_threshold_kpa <= on_threshold_kpa, got off={off!r} on={on!r} kPa")
        if self.min_taxels < 1:
            raise ValueError(f"min_taxels must be >= 1, got {self.min_taxels!r}")
        if not 0.0 <= self.edge_ratio <= 1.0:
            raise ValueError(f"edge_ratio must be in [0, 1], got {self.edge_ratio!r}")
        if not (math.isfinite(self.response_time) and self.response_time >= 0.0):
            raise ValueError(f"response_time must be finite and >= 0 s, got {self.response_time!r}")
        if not self.reset_after > 0.0:
            raise ValueError(f"reset_after must be > 0 s, got {self.reset_after!r}")
