"""Classical slip detector: vibration band energy over an adaptive noise floor.

Per channel, the score is the log10 of the summed energy of the vibration bands (every
band from ``low_band`` up: slip-induced friction vibration, above the stress-rate band).
An exponentially weighted mean and variance of that score, updated only while the
channel is quiet, form its noise floor; the probability is a logistic function of the
score's distance to the floor in floor standard deviations. The decision (hysteresis,
confidence, resets) is the same as the GRU's. ROS-free, no training needed.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from rsc_description.hand import JOINT_NAMES, PAD_NAMES
from rsc_sensing.pad_load import PadLoad
from rsc_sensing.pze_features import FeatureConfig
from rsc_slip_detector.detector import DecisionConfig, StreamingDetector

BASELINE_FORMAT = "rsc-slip-baseline"


@dataclass(frozen=True)
class BaselineParams:
    """Parameters of the baseline.

    Parameters
    ----------
    low_band : int
        First band index counted as vibration.
    floor_time_constant : float
        [s] time constant of the adaptive floor.
    z_threshold : float
        [1] floor standard deviations at which the probability is 0.5.
    z_scale : float
        [1] logistic width in standard deviations.
    min_sigma : float
        [log10 units] lower bound of the floor's standard deviation.
    quiet_probability : float
        [1] the floor adapts only while the channel probability is below this.
    init_frames : int
        Frames after a (re)start that only learn the floor (probability 0).
    load_reference : float
        [N] with pad loads, the score is the energy per squared newton of normal force
        above this (0: not normalized by load).
    """

    low_band: int = 1
    floor_time_constant: float = 0.3
    z_threshold: float = 5.0
    z_scale: float = 1.0
    min_sigma: float = 0.08
    quiet_probability: float = 0.3
    init_frames: int = 20
    load_reference: float = 0.0

    def __post_init__(self) -> None:
        if self.low_band < 0:
            raise ValueError(f"low_band must be >= 0, got {self.low_band!r}")
        for name in ("floor_time_constant", "z_scale", "min_sigma"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be > 0, got {v!r}")
        if not (math.isfinite(self.load_reference) and self.load_reference >= 0):
            raise ValueError(f"load_reference must be >= 0 [N], got {self.load_reference!r}")
        if self.init_frames < 0:
            raise ValueError(f"init_frames must be >= 0, got {self.init_frames!r}")
        if not 0.0 < self.quiet_probability <= 1.0:
            raise ValueError(f"quiet_probability must be in (0, 1], got {self.quiet_probability!r}")

    def to_dict(self) -> dict:
        return asdict(self)


class BaselineSlipDetector(StreamingDetector):
    """Band energy over an adaptive threshold, with the shared hysteresis.

    Parameters
    ----------
    feature_config : FeatureConfig
    params : BaselineParams, optional
    decision : DecisionConfig, optional
    channel_names, joint_names : sequence of str
    """

    name = "baseline"

    def __init__(
        self,
        feature_config: FeatureConfig,
        params: BaselineParams | None = None,
        decision: DecisionConfig | None = None,
        channel_names: Sequence[str] = PAD_NAMES,
        joint_names: Sequence[str] = JOINT_NAMES,
    ) -> None:
        super().__init__(feature_config, decision, channel_names, joint_names)
        self.params = params or BaselineParams()
        if self.params.low_band >= feature_config.num_bands:
            raise ValueError(
                f"low_band {self.params.low_band} is not below the {feature_config.num_bands} bands of the features"
            )
        self._alpha = 1.0 - math.exp(-feature_config.hop_s / self.params.floor_time_constant)
        self._reset_model()

    def _reset_model(self) -> None:
        self._mean: np.ndarray | None = None
        self._var: np.ndarray | None = None
        self._seen = 0

    def _probabilities(
        self,
        log_energy: np.ndarray,
        valid: np.ndarray,
        effort: np.ndarray | None,
        d_effort: np.ndarray,
        load: PadLoad | None,
    ) -> np.ndarray:
        p_ = self.params
        e = np.power(10.0, log_energy[:, p_.low_band :].astype(np.float64)).sum(axis=1)
        score = np.log10(e)
        if p_.load_reference > 0 and load is not None:
            # The friction vibration grows with the normal load (PzE volts per newton):
            # energy per squared newton above the reference, so a light grip's slip is not
            # lost under a heavy grip's floor, nor a heavy grip's load change read as slip.
            score = score - 2.0 * np.log10(np.maximum(load.force.astype(np.float64), p_.load_reference))
        if self._mean is None:
            self._mean = score.copy()
            self._var = np.full_like(score, p_.min_sigma**2)
        sigma = np.sqrt(np.maximum(self._var, p_.min_sigma**2))
        z = (score - self._mean) / sigma
        prob = 1.0 / (1.0 + np.exp(-(z - p_.z_threshold) / p_.z_scale))
        self._seen += 1
        learning = self._seen <= p_.init_frames
        if learning:
            prob = np.zeros_like(prob)
        quiet = valid & (prob < p_.quiet_probability)
        # While learning, a faster floor (time constant ~ the frames seen so far).
        a = max(self._alpha, 1.0 / self._seen) if learning else self._alpha
        d = score - self._mean
        self._mean = np.where(quiet, self._mean + a * d, self._mean)
        self._var = np.where(quiet, (1.0 - a) * (self._var + a * d * d), self._var)
        return prob.astype(np.float32)


def save_baseline(path: str | Path, params: BaselineParams, decision: DecisionConfig, provenance: dict) -> None:
    """Write the tuned baseline (parameters + hysteresis) as JSON."""
    Path(path).parent.mkdir(parents=True, exist_ok=True)
    Path(path).write_text(
        json.dumps(
            {"format": BASELINE_FORMAT, "params": params.to_dict(), "decision": asdict(decision), "provenance": provenance},
            indent=2,
        )
        + "\n"
    )


def load_baseline(path: str | Path) -> tuple[BaselineParams, DecisionConfig]:
    """Read a baseline JSON file; ValueError with the reason if unusable."""
    path = Path(path)
    if not path.is_file():
        raise ValueError(f"baseline file {path} does not exist")
    try:
        blob = json.loads(path.read_text())
        if blob.get("format") != BASELINE_FORMAT:
            raise ValueError(f"not an {BASELINE_FORMAT!r} file")
        return BaselineParams(**blob["params"]), DecisionConfig(**blob["decision"])
    except (ValueError, KeyError, TypeError, AttributeError) as exc:
        raise ValueError(f"baseline file {path} is unusable: {exc}") from exc


def default_baseline_path() -> Path:
    """The tuned baseline shipped beside the GRU model."""
    from rsc_slip_detector.gru import default_model_path

    return default_model_path().parent / "baseline.json"
