"""``./rsc train-detector``: data generation, training, tuning, held-out evaluation, report.

Trials (source ``gen``, :mod:`rsc_experiments.generator`): ``train`` and ``val`` from the
training distribution, plus shipped-scenario trials (source ``sim``); three evaluation sets, never trained or tuned on: ``test`` (the
training distribution, new seeds), ``ood`` (families and factor ranges the training never
drew, one held-out factor per trial) and ``shipped`` (the five shipped scenarios with their
own randomization: what worked before must not get worse). The GRU's hysteresis and the
baseline (its parameters and hysteresis) are tuned on ``val`` by the same rule.

Writes into ``out``: ``slip_gru.pt`` (model + metadata), ``baseline.json`` (tuned
baseline), ``training_report.json`` (every set, per factor) and ``report/*.png``. ROS-free.
"""

from __future__ import annotations

import hashlib
import json
import os
import pickle
import platform
import subprocess
import time
from dataclasses import asdict, dataclass, replace
from functools import partial
from pathlib import Path

import numpy as np
import torch

from rsc_description.hand import JOINT_NAMES, PAD_NAMES
from rsc_experiments.dataset import generate, specs
from rsc_sensing.pze_features import FeatureConfig
from rsc_slip_detector.baseline import BaselineSlipDetector, save_baseline
from rsc_slip_detector.detector import DecisionConfig
from rsc_slip_detector.evaluation import at_decision, detection_timeline, evaluate, tune_baseline
from rsc_slip_detector.gru import MAX_MEMBERS, GruSlipDetector, SlipGRUEnsemble, save_model
from rsc_slip_detector.train import TrainConfig, matched_budget, sequence_probabilities, train_gru, tune_decision
from rsc_slip_detector.trials import FrameSet, frame_dataset


@dataclass(frozen=True)
class RunPlan:
    n_train: int
    n_val: int
    n_test: int
    train: TrainConfig
    n_ood: int = 0  # out-of-distribution trials (source gen)
    n_shipped: int = 0  # shipped-scenario test trials (source sim)
    n_train_shipped: int = 0  # shipped-scenario trials added to the training split (source gen)
    n_val_shipped: int = 0  # ... and to the validation split
    # Trials of the held-out grasp families (generator split "family": every other factor
    # from the training distribution) added to the training and validation splits, so that
    # every pad of the hand is seen; the ood split's family group is then in distribution.
    n_train_family: int = 0
    n_val_family: int = 0
    # No-slip draws (dataset.QUIET_SPLITS "quiet_val", source gen) added to the tuning of the
    # decision only (not to the training's validation loss): the false-alarm budget is tuned
    # on minutes of no-slip time instead of about one.
    n_val_quiet: int = 0
    # No-slip draws of the training pool ("quiet_train") added to the training split: more
    # of the manipulation without slip that a lab meets (light grips, loads near capacity,
    # grip jumps), about 2 s each, where the mixed split holds ~5 min of it in 500 trials.
    n_train_quiet: int = 0
    # Held-out no-slip draws ("quiet_test", never trained or tuned on) evaluated beside the
    # test sets: the false-alarm rate on minutes of no-slip manipulation, not on ~1.5.
    n_test_quiet: int = 0
    # The shipped decision (hysteresis), fixed by the plan as a product choice; None ships
    # the tuning rule's (``tune_decision``: at most 1 false alarm a minute of validation
    # no-slip time). The rule's setting and its held-out figures are reported either way.
    decision: DecisionConfig | None = None
    # Networks trained on the same trials with training seeds train_seed .. train_seed +
    # members - 1 and shipped as one ensemble (model version 6: the mean of their
    # probabilities). With more than one, the shipped decision is the tuning rule's at the
    # false alarms a minute that member 0 gives at ``decision`` on the same tuning trials
    # (so ``decision`` is required): the ensemble is compared with one network at one
    # measured rate. Training takes ``members`` times as long.
    members: int = 1
    # The PzE front end's mains notches (FeatureConfig.mains_notch): features without mains
    # hum at 50 and 60 Hz. A model trained with them needs its pze_stream to run them too.
    mains_notch: bool = False

    def __post_init__(self) -> None:
        if not 1 <= self.members <= MAX_MEMBERS:
            raise ValueError(f"members must be 1 to {MAX_MEMBERS}, got {self.members}")
        if self.members > 1 and self.decision is None:
            raise ValueError("a plan of several members needs its decision: member 0's false alarms at it are "
                             "the ensemble's tuning budget")
        if self.members > 1 and (self.train.per_pad or not self.train.noise_floor):
            raise ValueError("only whole-hand networks over the noise floor (per_pad=False, noise_floor=True) "
                             "form an ensemble")

#: Seed offset of the validation trials of the "family" split (its training trials start at 0).
FAMILY_VAL_SEED = 100_000


# Per-pad models (the default): each touching pad of a trial is one sequence, so a batch
# holds 48 of them (~16 trials), at about the cost per epoch of the whole-hand model's 16
# trials with 64 hidden units.
_QUICK = RunPlan(n_train=40, n_val=10, n_test=20, n_ood=10, n_shipped=10, n_train_shipped=10, n_val_shipped=4,
                 train=TrainConfig(epochs=6, hidden_size=48, num_layers=2, batch_size=48))
_FULL = RunPlan(n_train=500, n_val=80, n_test=120, n_ood=100, n_shipped=50, n_train_shipped=250, n_val_shipped=40,
                train=TrainConfig(epochs=30, hidden_size=48, num_layers=2, batch_size=48))
# Whole-hand model (version 2) with each slip event's first 30 ms weighted 4x in the loss
# (onset emphasis); 20 epochs (the general model's validation loss stopped falling after
# ~15 of 30).
_HAND = TrainConfig(epochs=20, hidden_size=64, num_layers=2, batch_size=16, per_pad=False, onset_weight=4.0)

# Every pad of the hand: the held-out family (tri_proximal, the only grasp on the proximal
# pads) drawn with the training factors, about as many trials as each other family gets
# (~85 of the 500), plus 14 for validation.
_ALL_PADS = replace(_FULL, n_train_family=85, n_val_family=14)

_NOSLIP = replace(_ALL_PADS, train=replace(_HAND, load_norm=True, noise_floor=True),
                  n_val_quiet=300, n_train_quiet=300, n_test_quiet=300,
                  decision=DecisionConfig(on_threshold=0.6, off_threshold=0.5, min_on_frames=2, min_off_frames=1,
                                          warmup_frames=3))
PLANS = {
    "quick": _QUICK,
    "full": _FULL,
    "hand": replace(_FULL, train=_HAND),
    # The per-pad model (version 3) with the same onset emphasis, 20 epochs.
    "pad": replace(_FULL, train=replace(_FULL.train, epochs=20, onset_weight=4.0)),
    # The hand model with light pads (touching below 5 N: the distal grasps) weighted 3x too.
    "hand-light": replace(_FULL, train=replace(_HAND, light_load_n=5.0, light_load_weight=3.0)),
    "quick-hand": replace(_QUICK, train=replace(_HAND, epochs=6)),
    # The hand model with the band energies also normalized by each pad's load (version 4).
    "hand-norm": replace(_FULL, train=replace(_HAND, load_norm=True)),
    "quick-hand-norm": replace(_QUICK, train=replace(_HAND, epochs=6, load_norm=True)),
    # ... and half of the training sequences relabelled by a symmetry of the hand (other pads).
    "hand-norm-sym": replace(_FULL, train=replace(_HAND, load_norm=True, pad_permute=0.5)),
    # The hand model (version 2, no load normalization) with the symmetries.
    "hand-sym": replace(_FULL, train=replace(_HAND, pad_permute=0.5)),
    # The hand model with the band energies over their causal noise floor too (version 5),
    # without and with the load-normalized energies.
    "hand-floor": replace(_FULL, train=replace(_HAND, noise_floor=True)),
    "hand-norm-floor": replace(_FULL, train=replace(_HAND, load_norm=True, noise_floor=True)),
    # ... and half of the training sequences relabelled by a symmetry of the hand.
    "hand-norm-floor-sym": replace(_FULL, train=replace(_HAND, load_norm=True, noise_floor=True, pad_permute=0.5)),
    "quick-hand-norm-floor": replace(_QUICK, train=replace(_HAND, epochs=6, load_norm=True, noise_floor=True)),
    # hand-norm-floor trained on every pad of the hand (the shipped default's recipe).
    "hand-norm-floor-all": replace(_ALL_PADS, train=replace(_HAND, load_norm=True, noise_floor=True)),
    # The general model's recipe (version 2) on every pad, the same trials.
    "hand-all": replace(_ALL_PADS, train=_HAND),
    # The default's recipe and trials with its decision tuned on 300 no-slip draws more
    # (~10 min of no-slip time instead of 1.5): the same weights as the default, the
    # false-alarm budget measured (``rsc tune-detector`` does the same to a trained model).
    "hand-norm-floor-all-quiet": replace(_ALL_PADS, train=replace(_HAND, load_norm=True, noise_floor=True),
                                         n_val_quiet=300),
    # The shipped default (a version 5 model): trained on 300 no-slip draws more too (~10 min; the
    # mixed training trials hold ~5), its held-out false alarms measured on 300 more, and
    # the decision fixed at the former default's 0.6 / 0.5, 2 frames on, 1 off. A product
    # choice, not the tuning rule's: the rule (1 false alarm a minute of validation no-slip
    # time) chooses 0.9 / 0.6, which costs 22-28 points of held-out recall (detector
    # README); 0.6 / 0.5 keeps the false alarms of the former default (~6 a minute of
    # held-out no-slip draws) at higher recall.
    "hand-norm-floor-all-noslip": _NOSLIP,
    # Three networks of that recipe (training seeds 0, 1, 2) as one ensemble, its decision
    # tuned at the false alarms a minute the first gives at 0.6 / 0.5 on the tuning trials.
    "hand-norm-floor-all-noslip-x3": replace(_NOSLIP, members=3),
    # The default's recipe on features with the mains hum notched out (FeatureConfig.mains_notch).
    "hand-norm-floor-all-noslip-notch": replace(_NOSLIP, mains_notch=True),
}

#: The plan of a run without --plan or --quick: the shipped default model's recipe
#: (``models/slip_gru.pt``), so that a full run into ``models/`` reproduces it.
DEFAULT_PLAN = "hand-norm-floor-all-noslip"

#: Bump when the trials or their frame sets change in a way the cache key does not see.
CACHE_VERSION = "pad-load-2-tare"  # pad loads of tared PzR frames (rsc_sensing.pzr_tare)


def input_ranges(train_sets: list[FrameSet], config: FeatureConfig) -> dict:
    """What a model's training inputs spanned, for its run-time check (the model file's
    ``input_ranges``): the PzE noise level of each pad and band over the training trials."""
    from rsc_slip_detector.input_range import training_level_ranges

    return {"noise_level": training_level_ranges([fs.log_energy for fs in train_sets], config.hop_s).to_dict()}


def _git_commit() -> str:
    try:
        root = os.environ.get("RSC_ROOT", ".")
        return subprocess.run(["git", "-C", root, "rev-parse", "HEAD"], capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def _frames(trial, config: FeatureConfig) -> FrameSet:
    return frame_dataset(trial, config)


def build_sets(
    source: str,
    split: str,
    count: int,
    seed: int,
    config: FeatureConfig,
    workers: int,
    progress: bool,
    cache: Path | None = None,
) -> list[FrameSet]:
    """Frame sets of a split; with ``cache``, stored/reused as a pickle keyed by everything that matters."""
    path = None
    if cache is not None:
        path = Path(cache) / f"{split}_{source}_{count}_{seed}_{set_key(source, split, count, seed, config)}.pkl"
        if path.is_file():
            with open(path, "rb") as fh:
                return pickle.load(fh)
    sets = generate(
        specs(source, split, count, seed), workers=workers, desc=f"{split} trials ({source})", progress=progress,
        convert=partial(_frames, config=config),
    )
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        with open(tmp, "wb") as fh:
            pickle.dump(sets, fh, protocol=pickle.HIGHEST_PROTOCOL)
        tmp.replace(path)
    return sets


def validation_specs(plan: RunPlan, source: str, seed: int) -> list[tuple[str, str, int, int]]:
    """(source, split, count, seed) of a plan's validation trials (the training's validation
    loss and the decision's tuning)."""
    out = [(source, "val", plan.n_val, seed)]
    if source == "gen":
        out.append(("sim", "val", plan.n_val_shipped, seed))
        if plan.n_val_family:
            out.append(("gen", "family", plan.n_val_family, seed + FAMILY_VAL_SEED))
    return out


def quiet_spec(plan: RunPlan, seed: int, count: int | None = None) -> tuple[str, str, int, int]:
    """(source, split, count, seed) of the no-slip pool the decision is tuned on too."""
    return ("gen", "quiet_val", plan.n_val_quiet if count is None else count, seed)


def set_key(source: str, split: str, count: int, seed: int, config: FeatureConfig) -> str:
    """What a cached trial set depends on, hashed (its file name's suffix)."""
    key = hashlib.sha256(json.dumps([source, split, count, seed, config.to_dict(), _sim_commit(), CACHE_VERSION,
                                     _generator_digest() if source == "gen" else ""]).encode())
    return key.hexdigest()[:12]


def _baseline_digest() -> str:
    """Hash of the code a baseline tuning depends on besides its trials: the detector, its
    decision rule, the scoring and the tuning rule."""
    import rsc_slip_detector.baseline as b
    import rsc_slip_detector.detector as d
    import rsc_slip_detector.evaluation as e
    import rsc_slip_detector.metrics as m

    h = hashlib.sha256()
    for mod in (b, d, e, m):
        h.update(Path(mod.__file__).read_bytes())
    return h.hexdigest()[:16]


def tuned_baseline(config: FeatureConfig, val_sets: list[FrameSet], val_keys: list[str], progress: bool,
                   cache: Path | None) -> tuple:
    """:func:`tune_baseline` on ``val_sets``, or its stored result when the same validation
    trials (``val_keys``: their :func:`set_key` s), feature configuration and baseline code
    were tuned before (~6 min of a training run that no model change affects)."""
    from rsc_slip_detector.baseline import BaselineParams

    path = None
    if cache is not None:
        key = hashlib.sha256(json.dumps([val_keys, config.to_dict(), _baseline_digest()]).encode()).hexdigest()[:12]
        path = Path(cache) / f"baseline_tuning_{key}.json"
        if path.is_file():
            d = json.loads(path.read_text())
            return BaselineParams(**d["params"]), DecisionConfig(**d["decision"]), d["grid"]
    params, decision, grid = tune_baseline(config, val_sets, progress=progress)
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps({"params": params.to_dict(), "decision": asdict(decision), "grid": grid}))
        tmp.replace(path)
    return params, decision, grid


def _generator_digest() -> str:
    """Hash of the generator and its grasp families (generated trials change with them)."""
    import rsc_experiments.generator as gen

    h = hashlib.sha256(Path(gen.__file__).read_bytes())
    for f in sorted(gen.family_dir().glob("*.yaml")):
        h.update(f.read_bytes())
    return h.hexdigest()[:16]


def _sim_commit() -> str:
    """Last commit touching the simulator (trial caches are invalid after it changes); its
    tests do not count (a new test changes no trial)."""
    try:
        root = os.environ.get("RSC_ROOT", ".")
        return subprocess.run(["git", "-C", root, "log", "-1", "--format=%H", "--", "rsc_sim_bridge",
                               ":(exclude)rsc_sim_bridge/test"],
                              capture_output=True, text=True, check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "unknown"


def run_training(
    out: Path,
    quick: bool = False,
    seed: int = 0,
    source: str = "gen",
    workers: int = 2,
    feature_config: FeatureConfig | None = None,
    progress: bool = True,
    plan: RunPlan | None = None,
    cache: Path | None = None,
    plan_name: str | None = None,
    train_seed: int | None = None,
) -> dict:
    """The whole pipeline; returns the report (also written to ``out``). ``plan_name``
    picks one of :data:`PLANS` (else ``quick`` or :data:`DEFAULT_PLAN`); ``plan`` overrides both.

    ``seed`` draws the trials (and, unless ``train_seed`` is given, seeds the training: the
    shipped models were trained so); ``train_seed`` seeds the weights' initialization and the
    batch order alone, so the same trials (from the cache) train a model of another seed."""
    t_start = time.perf_counter()
    torch.set_num_threads(1)
    plan_name = plan_name or ("quick" if quick else DEFAULT_PLAN)
    plan = plan or PLANS[plan_name]
    pools = {k: getattr(plan, k) for k in ("n_train_quiet", "n_val_quiet", "n_test_quiet")}
    if any(pools.values()) and source != "gen":
        raise ValueError(f"plan {plan_name!r} uses the generator's no-slip pools "
                         f"({', '.join(f'{k} {v}' for k, v in pools.items())}): it needs source 'gen', got {source!r}")
    fcfg = feature_config or FeatureConfig(mains_notch=plan.mains_notch)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    timings: dict[str, float] = {}

    t = time.perf_counter()
    family_trained = source == "gen" and plan.n_train_family > 0
    train_sets = build_sets(source, "train", plan.n_train, seed, fcfg, workers, progress, cache)
    if source == "gen":
        # The shipped scenarios too (their regrasp, grip ramps and postures are confounders
        # the generator's families replace): what worked on them must keep working.
        train_sets += build_sets("sim", "train", plan.n_train_shipped, seed, fcfg, workers, progress, cache)
        if family_trained:
            train_sets += build_sets("gen", "family", plan.n_train_family, seed, fcfg, workers, progress, cache)
        if plan.n_train_quiet:
            train_sets += build_sets("gen", "quiet_train", plan.n_train_quiet, seed, fcfg, workers, progress, cache)
    val_specs = validation_specs(plan, source, seed)
    val_sets = [fs for spec in val_specs for fs in build_sets(*spec, fcfg, workers, progress, cache)]
    quiet_sets = build_sets(*quiet_spec(plan, seed), fcfg, workers, progress, cache) if plan.n_val_quiet else []
    eval_sets = {"test": build_sets(source, "test", plan.n_test, seed, fcfg, workers, progress, cache)}
    if source == "gen" and plan.n_ood:
        eval_sets["ood"] = build_sets(source, "ood", plan.n_ood, seed, fcfg, workers, progress, cache)
    if source == "gen" and plan.n_shipped:
        eval_sets["shipped"] = build_sets("sim", "test", plan.n_shipped, seed, fcfg, workers, progress, cache)
    if source == "gen" and plan.n_test_quiet:
        eval_sets["quiet_test"] = build_sets("gen", "quiet_test", plan.n_test_quiet, seed, fcfg, workers, progress,
                                             cache)
    test_sets = eval_sets["test"]
    timings["data_s"] = time.perf_counter() - t

    t = time.perf_counter()
    first_seed = seed if train_seed is None else train_seed
    nets, histories = [], []
    for k in range(plan.members):  # the same trials, other training seeds
        tcfg = TrainConfig(**{**asdict(plan.train), "seed": first_seed + k})
        net_k, history_k = train_gru(train_sets, val_sets, fcfg, len(JOINT_NAMES), tcfg, progress=progress)
        nets.append(net_k)
        histories.append(history_k)
    tcfg = TrainConfig(**{**asdict(plan.train), "seed": first_seed})  # member 0's, in the provenance
    net = nets[0] if plan.members == 1 else SlipGRUEnsemble(nets)
    history = histories[0]  # member 0's curves (the report's plot); the others' best losses below
    timings["train_s"] = time.perf_counter() - t

    t = time.perf_counter()
    tune_sets = val_sets + quiet_sets
    p_val = [sequence_probabilities(net, fs).max(axis=1) for fs in tune_sets]
    tuned, grid = tune_decision(p_val, tune_sets, "gru")
    matched = None
    if plan.members > 1:
        budget, member0 = matched_budget([sequence_probabilities(nets[0], fs).max(axis=1) for fs in tune_sets],
                                         tune_sets, plan.decision, "member 0 at the plan's decision")
        decision, grid = tune_decision(p_val, tune_sets, "gru", warmup_frames=plan.decision.warmup_frames,
                                       budget=budget)
        decision_source = "matched"
        matched = {"budget_per_min": budget, "member": 0, "member_decision": asdict(plan.decision),
                   "member_validation": member0}
    else:
        decision_source = "tuned" if plan.decision is None else "plan"
        decision = tuned if plan.decision is None else plan.decision
    b_params, b_decision, b_grid = tuned_baseline(fcfg, val_sets, [set_key(*spec, fcfg) for spec in val_specs],
                                                  progress, cache)
    timings["tune_s"] = time.perf_counter() - t

    provenance = {
        "source": source,
        "seed": seed,
        "plan": plan_name,
        "trials": {"train": len(train_sets), **({"train_quiet": plan.n_train_quiet} if plan.n_train_quiet else {}), "val": len(val_sets), **({"val_quiet": len(quiet_sets)} if quiet_sets else {}),
                   **{k: len(v) for k, v in eval_sets.items()}},
        "held_out_families_trained": family_trained,
        "train_config": asdict(tcfg),
        "best_val_loss": history["best_val_loss"],
        "git_commit": _git_commit(),
        "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
        "torch": str(torch.__version__),
        "python": platform.python_version(),
    }
    if plan.members > 1:
        provenance["members"] = plan.members
    model_path = out / "slip_gru.pt"
    members = [{"train_seed": first_seed + k, "best_val_loss": h["best_val_loss"]} for k, h in enumerate(histories)]
    sha = save_model(model_path, net, fcfg, PAD_NAMES, JOINT_NAMES, decision,
                     {**provenance, "member_training": members} if plan.members > 1 else provenance,
                     input_ranges=input_ranges(train_sets, fcfg))
    save_baseline(out / "baseline.json", b_params, b_decision, {**provenance, "tuned_on": "val"})

    t = time.perf_counter()
    gru = GruSlipDetector.load(model_path)
    base = BaselineSlipDetector(fcfg, b_params, b_decision)
    evaluations: dict[str, dict] = {}
    for name, sets in eval_sets.items():
        g_rep, g_dec = evaluate(gru, sets, progress=progress, with_operating_points=True)
        g_rep["at_tuned_decision"] = at_decision(g_dec, sets, gru.name, tuned)
        b_rep, b_dec = evaluate(base, sets, progress=progress)
        evaluations[name] = {"gru": g_rep, "baseline": b_rep}
        if name == "test":
            gru_rep, gru_dec, base_rep, base_dec = g_rep, g_dec, b_rep, b_dec
    timings["eval_s"] = time.perf_counter() - t
    timings["total_s"] = time.perf_counter() - t_start

    never_shown: list[str] = []
    if source == "gen":
        from rsc_experiments.generator import describe

        never_shown = describe(held_out_families_trained=family_trained)
    report = {
        "gru": gru_rep,
        "baseline": base_rep,
        "evaluations": evaluations,
        "training_distribution": never_shown,
        "model": {"path": str(model_path), "sha256": sha, "bytes": model_path.stat().st_size,
                  "decision": asdict(decision), "decision_source": decision_source,
                  "tuned_decision": asdict(tuned), "feature_config": fcfg.to_dict(),
                  **({"members": members, "matched": matched} if matched else {})},
        "baseline_params": {"params": b_params.to_dict(), "decision": asdict(b_decision)},
        "history": history,
        "provenance": provenance,
        "timings_s": timings,
        "decision_grid": grid,
        "baseline_grid": b_grid,
    }
    (out / "training_report.json").write_text(json.dumps(report, indent=2) + "\n")
    plot_report(out / "report", report, test_sets, gru_dec, base_dec)
    return report


def plot_report(folder: Path, report: dict, test_sets: list[FrameSet], gru_dec: list, base_dec: list) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(parents=True, exist_ok=True)
    h = report["history"]
    fig, ax = plt.subplots(figsize=(6, 3.5))
    ax.plot(h["train_loss"], label="train")
    ax.plot(h["val_loss"], label="validation")
    ax.set_xlabel("epoch")
    ax.set_ylabel("BCE per pad-frame")
    ax.legend()
    ax.set_title("GRU training")
    fig.tight_layout()
    fig.savefig(folder / "training_loss.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(1, 2, figsize=(9, 3.5))
    for ax, key, title in zip(axes, ("onset", "offset"), ("onset delay", "offset delay"), strict=True):
        for name, decs in (("gru", gru_dec), ("baseline", base_dec)):
            vals = _delays(test_sets, decs, key)
            if vals.size:
                ax.hist(vals, bins=30, alpha=0.6, label=f"{name} (median {np.median(vals):.1f} ms)")
        ax.set_xlabel(f"{title} [ms]")
        ax.legend(fontsize=8)
    fig.suptitle("held-out trials")
    fig.tight_layout()
    fig.savefig(folder / "delays.png", dpi=110)
    plt.close(fig)

    idx = [k for k, fs in enumerate(test_sets) if fs.labels.any()][:3]
    if idx:
        fig, axes = plt.subplots(len(idx), 1, figsize=(9, 2.4 * len(idx)), squeeze=False)
        for ax, k in zip(axes[:, 0], idx, strict=True):
            tl = detection_timeline(test_sets[k], gru_dec[k])
            tb = detection_timeline(test_sets[k], base_dec[k])
            ax.fill_between(tl["stamp"], 0, tl["truth"], color="0.85", step="post", label="truth slip")
            ax.plot(tl["stamp"], tl["p"], lw=0.8, label="GRU p (max pad)")
            ax.step(tl["stamp"], tl["slip"] * 1.05, where="post", lw=1.2, label="GRU flag")
            ax.step(tb["stamp"], tb["slip"] * 1.1, where="post", lw=1.0, ls="--", label="baseline flag")
            ax.set_ylim(-0.05, 1.2)
            ax.set_title(f"{test_sets[k].trial.scenario} seed {test_sets[k].trial.seed}", fontsize=9)
        axes[0, 0].legend(fontsize=7, loc="upper left")
        axes[-1, 0].set_xlabel("sensor time [s]")
        fig.tight_layout()
        fig.savefig(folder / "examples.png", dpi=110)
        plt.close(fig)


def _delays(sets: list[FrameSet], decs: list, key: str) -> np.ndarray:
    from rsc_slip_detector.metrics import score_trial

    out = []
    for fs, dec in zip(sets, decs, strict=True):
        s = score_trial(fs.stamp, np.array([d.slip for d in dec]), fs.trial.truth_t, fs.trial.truth_slip,
                        t_start=fs.trial.score_start)
        out += s.onset_delays if key == "onset" else s.offset_delays
    return np.asarray(out) * 1e3
