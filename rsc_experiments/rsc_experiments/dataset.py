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

#: No-slip pools of the generator (source ``gen``): the draws of a generator split whose
#: load is designed without slip (knocks, flicks, grip jumps and loads below capacity stay),
#: from a seed range of their own: ``name -> (generator split, seed offset)``. The mixed
#: splits hold ~30 % such draws of ~2 s each, about a minute of no-slip time per 100
#: trials; a false-alarm budget of 1 a minute cannot be tuned or scored on that (one alarm
#: more or less moves the figure by ~0.7 a minute). ``quiet_train`` is for training (the
#: plans' ``n_train_quiet``), ``quiet_val`` for tuning, ``quiet_test`` is held out
#: (``rsc eval detector --split quiet_test``).
QUIET_SPLITS: dict[str, tuple[str, int]] = {"quiet_train": ("train", 500_000), "quiet_val": ("val", 1_500_000),
                                            "quiet_test": ("test", 2_500_000)}
#: Where the seed search of a no-slip pool gives up: ~30 % of the draws qualify.
_QUIET_SEARCH = 20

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
    if split in QUIET_SPLITS:
        if source != "gen":
            raise ValueError(f"split {split!r} needs source 'gen', got {source!r}")
        return quiet_specs(split, count, base_seed)
    if split not in SPLIT_OFFSET:
        raise ValueError(f"split must be one of {[*SPLIT_OFFSET, *QUIET_SPLITS]}, got {split!r}")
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


def quiet_specs(split: str, count: int, base_seed: int) -> list[TrialSpec]:
    """The first ``count`` draws of a no-slip pool (:data:`QUIET_SPLITS`) from ``base_seed``:
    seeds ``base_seed + offset + k`` of its generator split, those designed without slip."""
    from rsc_experiments.generator import draw

    gen_split, offset = QUIET_SPLITS[split]
    out: list[TrialSpec] = []
    k = 0
    while len(out) < count:
        if k > _QUIET_SEARCH * max(count, 1):
            raise RuntimeError(f"{split}: only {len(out)} no-slip draws in {k} seeds of split {gen_split!r}")
        seed = base_seed + offset + k
        if draw(seed, gen_split).factors["load"] == "none":
            out.append(TrialSpec("gen", gen_split, seed))
        k += 1
    return out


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
