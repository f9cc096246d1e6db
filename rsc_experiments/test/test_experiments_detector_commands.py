"""Training pipeline (seeded, reproducible, writes model + report + plots) and the bench command."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import torch
from rsc_experiments.training_run import RunPlan, run_training

from rsc_slip_detector.gru import GruSlipDetector
from rsc_slip_detector.train import TrainConfig

ROOT = Path(os.environ.get("RSC_ROOT", Path(__file__).resolve().parents[2]))
TINY = RunPlan(n_train=6, n_val=4, n_test=4, train=TrainConfig(epochs=1, hidden_size=16, num_layers=1))


def test_training_is_seeded_reproducible_and_writes_model_report_and_plots(tmp_path):
    reps = []
    for name in ("a", "b"):
        reps.append(run_training(tmp_path / name, seed=3, source="synthetic", workers=1, progress=False, plan=TINY))
    a = torch.load(tmp_path / "a" / "slip_gru.pt", weights_only=True)
    b = torch.load(tmp_path / "b" / "slip_gru.pt", weights_only=True)
    for k in a["state_dict"]:
        assert torch.equal(a["state_dict"][k], b["state_dict"][k]), k
    assert reps[0]["gru"]["onset_delay_ms"] == reps[1]["gru"]["onset_delay_ms"]
    for f in ("slip_gru.pt", "baseline.json", "training_report.json", "report/training_loss.png", "report/delays.png"):
        assert (tmp_path / "a" / f).is_file(), f
    rep = json.loads((tmp_path / "a" / "training_report.json").read_text())
    for d in ("gru", "baseline"):
        assert rep[d]["detector"] == d
        assert {"median", "p95"} <= set(rep[d]["onset_delay_ms"]) and "median" in rep[d]["offset_delay_ms"]
        assert "recall" in rep[d] and "false_alarms_per_min" in rep[d]
    assert rep["provenance"]["seed"] == 3 and rep["timings_s"]["total_s"] > 0
    det = GruSlipDetector.load(tmp_path / "a" / "slip_gru.pt")
    assert det.metadata["training"]["source"] == "synthetic"
    assert det.metadata["per_pad"]["own_joint"], "training makes per-pad models (version 3) by default"
    # The training's noise-level ranges, for the node's check: one (low, high) per pad and band.
    lv = det.metadata["input_ranges"]["noise_level"]
    low, high = np.asarray(lv["low"]), np.asarray(lv["high"])
    assert low.shape == (det.feature_config.num_channels, det.feature_config.num_bands) and np.all(high > low)


def test_a_training_seed_apart_from_the_trial_seed_trains_other_weights_on_the_same_trials(tmp_path):
    """``train_seed`` (``--train-seed``) seeds the training alone: the trials stay those of
    ``seed`` (a seed-variance study reuses the cache), the weights differ, and giving the
    trial seed as training seed is the run without it (the shipped models were trained so)."""
    same = run_training(tmp_path / "same", seed=3, train_seed=3, source="synthetic", workers=1, progress=False,
                        plan=TINY)
    other = run_training(tmp_path / "other", seed=3, train_seed=4, source="synthetic", workers=1, progress=False,
                         plan=TINY)
    default = run_training(tmp_path / "default", seed=3, source="synthetic", workers=1, progress=False, plan=TINY)
    load = {k: torch.load(tmp_path / k / "slip_gru.pt", weights_only=True)["state_dict"]
            for k in ("same", "other", "default")}
    assert all(torch.equal(load["same"][k], load["default"][k]) for k in load["default"])
    assert not all(torch.equal(load["other"][k], load["default"][k]) for k in load["default"])
    assert other["provenance"]["train_config"]["seed"] == 4 and other["provenance"]["seed"] == 3
    assert default["provenance"]["train_config"]["seed"] == 3
    assert other["provenance"]["trials"] == default["provenance"]["trials"] == same["provenance"]["trials"]


def test_the_baseline_tuning_is_reused_only_for_the_same_validation_trials(tmp_path, monkeypatch):
    """train-detector re-tuned the classical baseline at every run (~6 min that no model
    change affects). With a cache it is stored under a key of the validation trials, the
    feature configuration and the baseline's code, and tuned again when any of them differs."""
    import rsc_experiments.training_run as tr
    from rsc_experiments.training_run import build_sets, set_key, tuned_baseline

    from rsc_sensing.pze_features import FeatureConfig

    cfg = FeatureConfig()
    sets = build_sets("synthetic", "val", 3, 5, cfg, 1, False, tmp_path)
    calls = []
    real = tr.tune_baseline

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(tr, "tune_baseline", counted)
    keys = [set_key("synthetic", "val", 3, 5, cfg)]
    first = tuned_baseline(cfg, sets, keys, False, tmp_path)
    again = tuned_baseline(cfg, sets, keys, False, tmp_path)
    assert len(calls) == 1, "the second run must reuse the stored tuning"
    assert again[0] == first[0] and again[1] == first[1] and again[2] == first[2]
    other = build_sets("synthetic", "val", 3, 6, cfg, 1, False, tmp_path)
    tuned_baseline(cfg, other, [set_key("synthetic", "val", 3, 6, cfg)], False, tmp_path)
    assert len(calls) == 2, "other validation trials: tuned again"
    tuned_baseline(cfg, sets, keys, False, None)
    assert len(calls) == 3, "no cache: always tuned"


def test_bench_command_prints_per_hop_statistics(tmp_path):
    out = tmp_path / "bench.json"
    res = subprocess.run([str(ROOT / "rsc"), "bench", "detector", "--hops", "200", "--json", str(out)],
                         capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    rep = json.loads(out.read_text())
    assert {"median", "p99"} <= set(rep["per_hop_ms"]) and rep["channels"] == 12
    assert rep["per_hop_ms"]["median"] > 0 and rep["cpu_share_at_full_rate"] > 0


def test_the_default_plan_is_the_shipped_default_models_recipe():
    """A full ``train-detector`` run without --plan reproduces the default model's recipe:
    the plan, trial counts and training settings its provenance records, and the decision
    the plan fixes."""
    from dataclasses import asdict

    from rsc_experiments.training_run import DEFAULT_PLAN, PLANS

    from rsc_slip_detector.gru import GruSlipDetector, default_model_path

    det = GruSlipDetector.load(default_model_path())
    meta = det.metadata["training"]
    plan = PLANS[DEFAULT_PLAN]
    assert meta["plan"] == DEFAULT_PLAN
    assert meta["train_config"] == asdict(plan.train)
    assert meta["trials"]["train"] == plan.n_train + plan.n_train_shipped + plan.n_train_family + plan.n_train_quiet
    assert meta["trials"]["val"] == plan.n_val + plan.n_val_shipped + plan.n_val_family
    assert meta["trials"].get("val_quiet", 0) == plan.n_val_quiet
    assert meta["trials"].get("quiet_test", 0) == plan.n_test_quiet
    assert plan.decision is not None and det.decision_config == plan.decision
