"""Labelled trial sets for training and evaluation: simulator runs or synthetic signals.

Sources: ``gen`` (whole trials drawn by :mod:`rsc_experiments.generator`: grasp family,
surface, sensor noise, load profile, confounders, reactive grip; the training source),
``sim`` (the five shipped scenarios with their own randomization plus
:func:`rsc_experiments.sim_trials.domain_overrides`: the reference the model must not
get worse on) and ``synthetic`` (signal-level trials for tests).

Seeds: trial ``k`` of split ``s`` uses seed ``base + SPLIT_OFFSET[s] + k``, so train,
validation, held-out test and out-of-distribution trials never share a seed, and the same
command gives the same trials. ROS-free.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

from tqdm import tqdm

from rsc_slip_detector.trials import Trial, synthetic_trial

SPLIT_OFFSET = {"train": 0, "val": 1_000_000, "test": 2_000_000, "ood": 3_000_000, "family": 4_000_000}
#: The splits a model is scored on (never trained or tuned on): the ``--split`` choices of
#: ``rsc eval detector`` and ``rsc experiment generated``.
HELD_OUT_SPLITS: tuple[str, ...] = tuple(s for s in SPLIT_OFFSET if s not in ("train", "val"))

#: Simulator scenarios used for training and evaluation (DESIGN.md / rsc_sim_bridge).
SIM_SCENARIOS: tuple[str, ...] = (
    "controlled_trials",
    "sym2_intermediate_20N",
    "distal2_2to6N",
    "tri_asym_10N",
    "manipulation_no_slip",
)


@dataclass(frozen=True)
class TrialSpec:
    source: str  # "gen", "sim" or "synthetic"
    scenario: str  # gen: the generator split ("train", "val", "test", "ood")
    seed: int
    duration: float | None = None


def specs(source: str, split: str, count: int, base_seed: int, scenarios: Sequence[str] | None = None) -> list[TrialSpec]:
    """``count`` trial specs of a split, cycling through the scenarios."""
    if split not in SPLIT_OFFSET:
        raise ValueError(f"split must be one of {list(SPLIT_OFFSET)}, got {split!r}")
    if source == "synthetic":
        scen = list(scenarios or ("synthetic", "synthetic", "synthetic", "synthetic_no_slip"))
    elif source == "sim":
        # No-slip manipulation twice per cycle: false alarms come from its confounders.
        scen = list(scenarios or (*SIM_SCENARIOS, "manipulation_no_slip"))
    elif source == "gen":
        scen = [split]
    else:
        raise ValueError(f"source must be 'gen', 'sim' or 'synthetic', got {source!r}")
    return [TrialSpec(source, scen[k % len(scen)], base_seed + SPLIT_OFFSET[split] + k) for k in range(count)]


def make_trial(spec: TrialSpec) -> Trial:
    if spec.source == "synthetic":
        return synthetic_trial(spec.seed, slip=spec.scenario != "synthetic_no_slip", **(
            {"duration": spec.duration} if spec.duration else {}))
    if spec.source == "gen":
        from rsc_experiments.sim_trials import generated_trial

        return generated_trial(spec.scenario, spec.seed)
    from rsc_experiments.sim_trials import sim_trial

    return sim_trial(spec.scenario, spec.seed, duration=spec.duration)


def generate(
    trial_specs: Sequence[TrialSpec],
    workers: int = 1,
    desc: str = "trials",
    progress: bool = True,
    convert: Callable[[Trial], object] | None = None,
) -> list:
    """Run the trials (in ``workers`` processes), in spec order; optionally convert each."""
    fn = make_trial if convert is None else _Converted(convert)
    if workers <= 1:
        return [fn(s) for s in tqdm(trial_specs, desc=desc, unit="trial", disable=not progress)]
    with ProcessPoolExecutor(max_workers=workers) as pool:
        return list(tqdm(pool.map(fn, trial_specs), total=len(trial_specs), desc=desc, unit="trial",
                         disable=not progress))


class _Converted:
    def __init__(self, convert: Callable[[Trial], object]) -> None:
        self.convert = convert

    def __call__(self, spec: TrialSpec) -> object:
        return self.convert(make_trial(spec))
