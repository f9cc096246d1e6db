"""``./rsc`` commands that train, combine, tune and evaluate the slip detector on simulated trials:
train-detector, ensemble-detector, tune-detector, eval detector, eval tradeoff."""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import sys
import time
from dataclasses import asdict
from pathlib import Path

from rsc_common.errors import exits_on_config_error, report
from rsc_experiments.dataset import HELD_OUT_SPLITS
from rsc_slip_detector.cli import write_json


def _root() -> Path:
    return Path(os.environ.get("RSC_ROOT", Path.cwd()))


@exits_on_config_error("rsc train-detector")
def train_detector(argv: list[str]) -> int:
    """Generate simulator trials, train the GRU slip detector, tune, evaluate, write model + report."""
    from rsc_experiments.training_run import DEFAULT_PLAN, PLANS, run_training

    ap = argparse.ArgumentParser(prog="rsc train-detector", description=train_detector.__doc__)
    ap.add_argument("--quick", action="store_true", help="small run for CI (a few minutes on 2 cores)")
    ap.add_argument("--plan", choices=sorted(PLANS), help="trial counts and training settings "
                    f"(default: quick with --quick, else {DEFAULT_PLAN}, the shipped default model's recipe)")
    ap.add_argument("--out", help="output folder (default: the package's models/ for a full run, "
                    "build/train-detector-quick for --quick)")
    ap.add_argument("--seed", type=int, default=0, help="draws the trials (and seeds the training, "
                    "unless --train-seed is given)")
    ap.add_argument("--train-seed", type=int, help="seeds the weights' initialization and the batch order "
                    "alone: the same trials (--cache) train a model of another seed (default: --seed)")
    ap.add_argument("--source", choices=("gen", "sim", "synthetic"), default="gen",
                    help="trials: drawn by the generator (simulated), the shipped scenarios, or synthetic signals")
    ap.add_argument("--workers", type=int, default=2, help="processes generating trials")
    ap.add_argument("--cache", help="folder caching the generated trial features (reused when identical)")
    args = ap.parse_args(argv)
    out = Path(args.out) if args.out else (
        _root() / "build" / "train-detector-quick" if args.quick else _root() / "rsc_slip_detector" / "models"
    )
    t0 = time.perf_counter()
    rep = run_training(out, quick=args.quick, seed=args.seed, source=args.source, workers=args.workers,
                       cache=Path(args.cache) if args.cache else None, plan_name=args.plan,
                       train_seed=args.train_seed)
    summary = {
        "out": str(out),
        "wall_s": time.perf_counter() - t0,
        **{f"{name}_{det}": ev[det].get("summary") for name, ev in rep.get("evaluations", {}).items()
           for det in ("gru", "baseline")},
        "model_bytes": rep["model"]["bytes"],
    }
    print(json.dumps(summary, indent=2))
    return 0


#: The metadata that describes a model's inputs: ensemble members must agree on all of it.
_INPUT_METADATA = ("feature_config", "channel_names", "joint_names", "architecture", "pad_load", "load_norm",
                   "noise_floor")


@exits_on_config_error("rsc ensemble-detector")
def ensemble_detector(argv: list[str]) -> int:
    """Combine GRU models of one recipe, trained on the same trials with other training seeds, into one model
    file (version 6: a pad's probability is the mean of the members'); retune its decision with tune-detector."""
    from rsc_slip_detector.gru import GruSlipDetector, ModelError, SlipGRUEnsemble, save_model

    ap = argparse.ArgumentParser(prog="rsc ensemble-detector", description=ensemble_detector.__doc__)
    ap.add_argument("models", nargs="+", help="the members' model files (version 5, whole hand; 2 or more)")
    ap.add_argument("--out", required=True, help="model file to write (decision: the first member's)")
    args = ap.parse_args(argv)
    name = "rsc ensemble-detector"
    paths = [Path(m) for m in args.models]
    out = Path(args.out)
    if len(paths) < 2:
        return report(name, ValueError(f"an ensemble needs 2 or more models, got {len(paths)}"))
    if any(out.resolve() == p.resolve() for p in paths if p.exists()):
        return report(name, ValueError(f"--out {out} is one of the members; write a new file"))
    try:
        dets = [GruSlipDetector.load(p) for p in paths]
    except ModelError as exc:
        return report(name, exc)
    shas = [hashlib.sha256(p.read_bytes()).hexdigest() for p in paths]
    first = dets[0].metadata
    for k in range(1, len(paths)):
        p, d = paths[k], dets[k]
        if shas[k] in shas[:k]:
            return report(name, ValueError(f"{p} is the same file as an earlier member: the same weights twice"))
        # Compared as read: a file written before a setting existed stores none (its default).
        if d.feature_config != dets[0].feature_config:
            return report(name, ValueError(
                f"{p}: its feature_config {d.feature_config.to_dict()!r} differs from {paths[0]}'s "
                f"{dets[0].feature_config.to_dict()!r}"))
        for key in _INPUT_METADATA:
            if key != "feature_config" and d.metadata.get(key) != first.get(key):
                return report(name, ValueError(f"{p}: its {key} {d.metadata.get(key)!r} differs from "
                                               f"{paths[0]}'s {first.get(key)!r}"))
    try:
        net = SlipGRUEnsemble([d.net for d in dets])
    except ModelError as exc:
        return report(name, ValueError(f"{exc} (members in the order given: {', '.join(map(str, paths))})"))
    members = []
    for p, d, sha in zip(paths, dets, shas, strict=True):
        t = d.metadata.get("training", {})
        members.append({"file": str(p), "sha256": sha, "decision": asdict(d.decision_config),
                        "train_seed": (t.get("train_config") or {}).get("seed"),
                        **{k: t[k] for k in ("plan", "seed", "best_val_loss", "git_commit", "created_utc") if k in t}})
    training = {**first.get("training", {}), "member_training": members,
                "ensemble_created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    decision = dets[0].decision_config
    try:
        sha = save_model(out, net, dets[0].feature_config, first["channel_names"], first["joint_names"], decision,
                         training, pad_load=True, input_ranges=first.get("input_ranges"))
    except ModelError as exc:
        return report(name, exc)
    print(json.dumps({"model": str(out), "sha256": sha, "bytes": out.stat().st_size, "members": members,
                      "decision": asdict(decision)}, indent=2))
    return 0


#: Below this much no-slip time a tuned false-alarm budget of 1 a minute means little.
MIN_QUIET_MINUTES = 5.0


@exits_on_config_error("rsc tune-detector")
def tune_detector(argv: list[str]) -> int:
    """Retune a GRU model's decision (hysteresis) on validation trials plus a no-slip pool: same weights, new file."""
    from rsc_experiments.training_run import DEFAULT_PLAN, PLANS, build_sets, quiet_spec, validation_specs
    from rsc_slip_detector.evaluation import make_detector
    from rsc_slip_detector.gru import ModelError, save_model
    from rsc_slip_detector.train import (
        FALSE_ALARM_BUDGET_PER_MIN,
        check_budget,
        matched_budget,
        sequence_probabilities,
        tune_decision,
    )

    ap = argparse.ArgumentParser(prog="rsc tune-detector", description=tune_detector.__doc__)
    ap.add_argument("--model", help="GRU model file to retune (default: the shipped one)")
    ap.add_argument("--out", required=True, help="model file to write (the same weights, the retuned decision)")
    ap.add_argument("--plan", choices=sorted(PLANS), default=DEFAULT_PLAN,
                    help=f"whose validation trials to tune on (default {DEFAULT_PLAN}, the shipped default's recipe)")
    ap.add_argument("--quiet-trials", type=int, default=300,
                    help="no-slip draws (~2 s each, split quiet_val) added to the tuning (default 300, ~10 min)")
    budget = ap.add_mutually_exclusive_group()
    budget.add_argument("--budget", type=float, default=None,
                        help="false alarms per minute of no-slip trials the decision may give on the tuning trials "
                             f"(default {FALSE_ALARM_BUDGET_PER_MIN:g}, the issue's target; a lab that prefers earlier "
                             "detection to fewer brief squeezes gives more)")
    budget.add_argument("--match", metavar="MODEL",
                        help="the budget is the false alarms per minute this other model gives at its own decision "
                             "on the same tuning trials: compare two models at one measured false-alarm rate")
    ap.add_argument("--seed", type=int, default=0, help="base seed of the trials (the training run's --seed)")
    ap.add_argument("--source", choices=("gen", "sim", "synthetic"), default="gen",
                    help="validation trials: the generator's (default, as the shipped default was trained), the "
                         "shipped scenarios' or synthetic signals (the no-slip pool is the generator's: --quiet-trials 0)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cache", help="folder caching the generated trial features (train-detector's --cache)")
    ap.add_argument("--json", help="write the tuning report (chosen setting, its validation figures, the grid) here")
    args = ap.parse_args(argv)
    if args.quiet_trials < 0:
        return report("rsc tune-detector", ValueError(f"--quiet-trials must be >= 0, got {args.quiet_trials}"))
    if args.budget is None and args.match is None:
        args.budget = FALSE_ALARM_BUDGET_PER_MIN
    if args.budget is not None:
        try:
            check_budget(args.budget, "--budget")
        except ValueError as exc:
            return report("rsc tune-detector", exc)
    if args.quiet_trials and args.source != "gen":
        return report("rsc tune-detector", ValueError(
            f"--quiet-trials {args.quiet_trials} needs --source gen (the no-slip pool is drawn by the generator); "
            "give --quiet-trials 0"))
    try:
        det = make_detector("gru", args.model, None)
        ref = make_detector("gru", args.match, None) if args.match else None
    except ValueError as exc:  # a missing or malformed model file (ModelError)
        return report("rsc tune-detector", exc)
    if ref is not None and ref.feature_config != det.feature_config:
        return report("rsc tune-detector", ValueError(
            f"--match {args.match} reads other features ({ref.feature_config.to_dict()}) than --model "
            f"({det.feature_config.to_dict()})"))
    out = Path(args.out)
    src = Path(det.path)
    if out.resolve() == src.resolve():
        return report("rsc tune-detector", ValueError(f"--out {out} is the model being retuned; write a new file"))
    plan = PLANS[args.plan]
    fcfg = det.feature_config
    specs_ = validation_specs(plan, args.source, args.seed)
    if args.quiet_trials:
        specs_.append(quiet_spec(plan, args.seed, args.quiet_trials))
    sets = [fs for spec in specs_
            for fs in build_sets(*spec, fcfg, args.workers, True, Path(args.cache) if args.cache else None)]
    matched = None
    if ref is not None:
        try:
            args.budget, ref_scores = matched_budget([sequence_probabilities(ref.net, fs).max(axis=1) for fs in sets],
                                                     sets, ref.decision_config, f"--match {args.match}")
        except ValueError as exc:
            return report("rsc tune-detector", ValueError(f"{exc}; give --budget"))
        matched = {"model": Path(ref.path).name, "sha256": hashlib.sha256(Path(ref.path).read_bytes()).hexdigest(),
                   "decision": asdict(ref.decision_config), "validation": ref_scores}
    p = [sequence_probabilities(det.net, fs).max(axis=1) for fs in sets]
    decision, grid = tune_decision(p, sets, "gru", warmup_frames=det.decision_config.warmup_frames,
                                   budget=args.budget)
    chosen = next(g for g in grid if g["decision"] == asdict(decision))  # its row, scored by the tuning
    minutes = chosen["no_slip_trials_minutes"] or 0.0
    if minutes < MIN_QUIET_MINUTES:
        print(f"rsc tune-detector: warning: {minutes:.1f} min of no-slip validation trials; a false-alarm budget "
              "of 1 a minute needs more (--quiet-trials)", file=sys.stderr)
    meta = det.metadata
    note = {"from": src.name, "from_sha256": hashlib.sha256(src.read_bytes()).hexdigest(),
            "from_decision": asdict(det.decision_config), "plan": args.plan, "seed": args.seed, "source": args.source,
            "budget_per_min": args.budget, **({"budget_matched_to": matched} if matched else {}),
            "trials": {f"{source}:{split}": n for source, split, n, _ in specs_},
            "no_slip_minutes": minutes, "created_utc": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())}
    training = {**meta.get("training", {}), "retuned": note}
    if "ensemble" in meta and "member_training" in meta["ensemble"]:
        training["member_training"] = meta["ensemble"]["member_training"]
    try:
        sha = save_model(out, det.net, fcfg, meta["channel_names"], meta["joint_names"], decision, training,
                         pad_load=det.uses_load, input_ranges=meta.get("input_ranges"))
    except ModelError as exc:
        return report("rsc tune-detector", exc)
    result = {"model": str(out), "sha256": sha, "decision": asdict(decision), "validation": chosen,
              "retuned": note, "grid": grid}
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(json.dumps(result, indent=2) + "\n")
    print(json.dumps({k: result[k] for k in ("model", "decision", "validation")}, indent=2))
    return 0


@exits_on_config_error("rsc eval detector")
def eval_detector(argv: list[str]) -> int:
    """Evaluate a slip detector (gru or baseline) on held-out simulated trials; JSON report."""
    ap = argparse.ArgumentParser(prog="rsc eval detector", description=eval_detector.__doc__)
    ap.add_argument("--json", help="write the report here")
    ap.add_argument("--detector", choices=("gru", "baseline"), default="gru")
    ap.add_argument("--model", help="GRU model file (default: the shipped one)")
    ap.add_argument("--baseline", help="baseline JSON (default: the shipped one)")
    ap.add_argument("--trials", type=int, default=60, help="held-out trials")
    ap.add_argument("--seed", type=int, default=0, help="base seed (test split: seed + 2000000 + k, ood: + 3000000)")
    ap.add_argument("--source", choices=("gen", "sim", "synthetic"), default="gen",
                    help="generated trials (default), the shipped scenarios, or synthetic signals")
    ap.add_argument("--split", choices=(*HELD_OUT_SPLITS, "quiet_test"), default="test",
                    help="gen: the training distribution on new seeds, the held-out families and ranges, the "
                         "held-out families with training-range factors, or no-slip draws of the training "
                         "distribution (quiet_test: minutes of no-slip time, for the false-alarm rate)")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--cache", help="folder caching the generated trial features (train-detector's --cache: the "
                                    "same held-out trials are reused)")
    args = ap.parse_args(argv)
    from rsc_experiments.training_run import build_sets
    from rsc_slip_detector.evaluation import evaluate, make_detector

    try:
        det = make_detector(args.detector, args.model, args.baseline)
    except ValueError as exc:  # a missing or malformed model / baseline file (ModelError)
        return report("rsc eval detector", exc)
    if args.split != "test" and args.source != "gen":
        return report("rsc eval detector", ValueError(f"--split {args.split} needs --source gen"))
    sets = build_sets(args.source, args.split, args.trials, args.seed, det.feature_config, args.workers, True,
                      Path(args.cache) if args.cache else None)
    rep, _ = evaluate(det, sets, progress=True, with_operating_points=True)
    rep["source"] = args.source
    rep["split"] = args.split
    rep["seed"] = args.seed
    write_json(args.json, rep)
    return 0


TRADEOFF_CONFIGS: tuple[tuple[int, int, tuple[float, ...]], ...] = (
    (32, 8, (30.0, 400.0, 700.0, 1300.0, 2500.0)),  # 312 Hz bins: the 30-300 Hz band would be empty
    (64, 8, (30.0, 300.0, 600.0, 1200.0, 2500.0)),
    (64, 16, (30.0, 300.0, 600.0, 1200.0, 2500.0)),
    (64, 32, (30.0, 300.0, 600.0, 1200.0, 2500.0)),
    (128, 16, (30.0, 300.0, 600.0, 1200.0, 2500.0)),
    (128, 32, (30.0, 300.0, 600.0, 1200.0, 2500.0)),
    (256, 64, (30.0, 300.0, 600.0, 1200.0, 2500.0)),
)


@exits_on_config_error("rsc eval tradeoff")
def eval_tradeoff(argv: list[str]) -> int:
    """Measure onset/offset delay and false alarms versus FFT window and hop (baseline + small GRUs)."""
    ap = argparse.ArgumentParser(prog="rsc eval tradeoff", description=eval_tradeoff.__doc__)
    ap.add_argument("--json", help="write the result here")
    ap.add_argument("--train-trials", type=int, default=60, help="GRU training trials per configuration")
    ap.add_argument("--val-trials", type=int, default=20)
    ap.add_argument("--test-trials", type=int, default=40)
    ap.add_argument("--epochs", type=int, default=8)
    ap.add_argument("--no-gru", action="store_true", help="baseline only")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--source", choices=("sim", "synthetic"), default="sim")
    ap.add_argument("--workers", type=int, default=2)
    args = ap.parse_args(argv)
    import torch

    from rsc_description.hand import JOINT_NAMES
    from rsc_experiments.dataset import generate, specs
    from rsc_sensing.pad_load import LOAD_FEATURES
    from rsc_sensing.pze_features import FeatureConfig
    from rsc_slip_detector.baseline import BaselineSlipDetector
    from rsc_slip_detector.detector import DecisionConfig
    from rsc_slip_detector.evaluation import evaluate, tune_baseline
    from rsc_slip_detector.gru import GruSlipDetector
    from rsc_slip_detector.pairing import PZR_LAG
    from rsc_slip_detector.train import TrainConfig, sequence_probabilities, train_gru, tune_decision
    from rsc_slip_detector.trials import frame_dataset

    torch.set_num_threads(1)
    t0 = time.perf_counter()
    raw = {split: generate(specs(args.source, split, n, args.seed), workers=args.workers, desc=f"{split} trials")
           for split, n in (("train", 0 if args.no_gru else args.train_trials), ("val", args.val_trials),
                            ("test", args.test_trials))}
    rows = []
    for window, hop, edges in TRADEOFF_CONFIGS:
        cfg = FeatureConfig(window_samples=window, hop_samples=hop, band_edges_hz=edges)
        sets = {k: [frame_dataset(tr, cfg) for tr in v] for k, v in raw.items()}
        row: dict = {"window_samples": window, "hop_samples": hop, "window_ms": cfg.window_s * 1e3,
                     "hop_ms": cfg.hop_s * 1e3, "band_edges_hz": list(edges)}
        params, dec, _ = tune_baseline(cfg, sets["val"])
        rep, _ = evaluate(BaselineSlipDetector(cfg, params, dec), sets["test"])
        row["baseline"] = _brief(rep)
        if not args.no_gru:
            net, _hist = train_gru(sets["train"], sets["val"], cfg, len(JOINT_NAMES),
                                  TrainConfig(epochs=args.epochs, seed=args.seed), progress=True)
            p_val = [sequence_probabilities(net, fs).max(axis=1) for fs in sets["val"]]
            gdec, _ = tune_decision(p_val, sets["val"], "gru")
            meta = {"feature_config": cfg.to_dict(), "channel_names": list(BaselineSlipDetector(cfg).channel_names),
                    "joint_names": list(JOINT_NAMES),
                    "architecture": {"input_size": net.gru.input_size, "hidden_size": net.gru.hidden_size,
                                     "num_layers": net.gru.num_layers, "output_size": net.head.out_features},
                    "decision": {k: getattr(gdec, k) for k in DecisionConfig.__dataclass_fields__},
                    "pad_load": {"features": list(LOAD_FEATURES), "lag": PZR_LAG}}
            rep, _ = evaluate(GruSlipDetector(net, meta), sets["test"])
            row["gru"] = _brief(rep)
        rows.append(row)
        print(json.dumps(row), flush=True)
    result = {"configs": rows, "source": args.source, "seed": args.seed,
              "trials": {k: len(v) for k, v in raw.items()}, "gru_epochs": None if args.no_gru else args.epochs,
              "wall_s": time.perf_counter() - t0,
              "note": "baseline tuned and GRU trained per configuration on the train/val splits; scored on test"}
    write_json(args.json, result)
    return 0


def _brief(rep: dict) -> dict:
    return {
        "onset_delay_ms": {k: rep["onset_delay_ms"][k] for k in ("median", "p95")},
        "offset_delay_ms": {"median": rep["offset_delay_ms"]["median"]},
        "recall": rep["recall"],
        "false_alarms_per_min": rep["false_alarms_per_min"],
        "compute_ms_per_frame": rep.get("compute_ms_per_frame", {}),
    }


if __name__ == "__main__":
    sys.exit(train_detector(sys.argv[1:]))
