"""Thresholds and options of the contact estimator (ROS-free)."""

from __future__ import annotations

from dataclasses import dataclass

from rsc_common.config import setting, validate
from rsc_sensing.pzr_tare import TareConfig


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
    tare_max_kpa : float
        [kPa] Largest per-taxel zero offset learned from the frames and taken off each taxel
        before anything else (:mod:`rsc_sensing.pzr_tare`; 0: no tare).
    tare_rise_rate : float
        [kPa/s] How fast a taxel's learned offset may rise (it falls at once).
    tare_smoothing : float
        [s] Time constant of the smoothed reading the offset follows.
    """

    on_threshold_kpa: float = setting(6.0, "Taxel pressure that makes a contact", unit="kPa", low=0.0, high=1000.0)
    off_threshold_kpa: float = setting(3.0, "Taxel pressure below which a contact breaks", unit="kPa",
                                       low=0.0, high=1000.0)
    min_taxels: int = setting(1, "Smallest blob reported as a contact", unit="taxels", low=1, high=64)
    reset_after: float = setting(0.5, "Frame gap that forgets the hysteresis state", unit="s", low=1e-6, high=3600.0)
    edge_correction: bool = setting(True, "Locate blobs cut by the pad border with a log-parabola fit", unit="bool")
    edge_ratio: float = setting(0.2, "Border-to-peak ratio of a blob's profile above which the border cuts it",
                                unit="1", low=0.0, high=1.0)
    response_time: float = setting(0.0, "Taxel first-order response time to compensate (0: off)", unit="s",
                                   low=0.0, high=1.0)
    tare_max_kpa: float = setting(7.0, "Largest per-taxel zero offset learned (0: no tare)", unit="kPa",
                                  low=0.0, high=1000.0)
    tare_rise_rate: float = setting(0.5, "Fastest rise of a taxel's learned zero offset", unit="kPa/s",
                                    low=0.0, high=1000.0)
    tare_smoothing: float = setting(0.05, "Time constant of the reading the zero offset follows", unit="s",
                                    low=0.0, high=10.0)

    def __post_init__(self) -> None:
        validate(self)  # types and ranges, the contact_estimator node's parameter bounds
        on, off = self.on_threshold_kpa, self.off_threshold_kpa
        if not 0.0 < off <= on:
            raise ValueError(f"need 0 < off_threshold_kpa <= on_threshold_kpa, got off={off!r} on={on!r} kPa")

    def tare(self) -> TareConfig:
        """The taxel tare these settings describe."""
        return TareConfig(self.tare_max_kpa, self.tare_rise_rate, self.tare_smoothing, loaded_kpa=self.off_threshold_kpa)
