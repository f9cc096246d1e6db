"""The no-slip pools (dataset.QUIET_SPLITS) and ``rsc tune-detector``: a decision retuned on
minutes of no-slip time, the weights untouched."""

from __future__ import annotations

import json

import pytest
import torch
from rsc_experiments.dataset import QUIET_SPLITS, SPLIT_OFFSET, specs
from rsc_experiments.generator import draw
from rsc_experiments.training_run import PLANS, RunPlan, build_sets, run_training

from rsc_experiments import detector_cli
from rsc_experiments import training_run as tr
from rsc_sensing.pze_features import FeatureConfig
from rsc_slip_detector.gru import GruSlipDetector
from rsc_slip_detector.train import TrainConfig, sequence_probabilities, tune_decision

TINY = RunPlan(n_train=6, n_val=4, n_test=4, train=TrainConfig(epochs=1, hidden_size=16, num_layers=1))


@pytest.mark.parametrize("split", sorted(QUIET_SPLITS))
def test_a_quiet_pool_is_the_no_slip_draws_of_its_split_from_seeds_no_other_split_uses(split):
    gen_split, offset = QUIET_SPLITS[split]
    pool = specs("gen", split, 12, 0)
    assert pool == specs("gen", split, 12, 0), "the same command gives the same trials"
    assert len(pool) == 12 and len({s.seed for s in pool}) == 12
    for s in pool:
        assert s.source == "gen" and s.scenario == gen_split
        assert draw(s.seed, gen_split).factors["load"] == "none"
        assert offset <= s.seed < offset + 500_000
    # The draws it skipped were designed to slip: the pool is the split's no-slip part.
    skipped = set(range(offset, pool[-1].seed)) - {s.seed for s in pool}
    assert skipped and all(draw(k, gen_split).factors["load"] != "none" for k in skipped)
    # Never a seed of the mixed splits (up to 100 000 trials of any base seed below 1000).
    for name, off in SPLIT_OFFSET.items():
        assert not any(off <= s.seed < off + 101_000 for s in pool), name
    assert specs("gen", split, 3, 7)[0].seed >= offset + 7


def test_a_quiet_pool_needs_the_generator():
    with pytest.raises(ValueError, match=r"quiet_val.*needs source 'gen'"):
        specs("sim", "quiet_val", 3, 0)
    with pytest.raises(ValueError, match="quiet_test"):
        specs("gen", "nope", 3, 0)


@pytest.mark.parametrize("budget", ["0", "-2", "nan", "inf"])
def test_tune_detector_refuses_a_budget_that_is_not_a_positive_rate(tmp_path, capsys, budget):
    out = tmp_path / "x.pt"
    rc = detector_cli.tune_detector(["--out", str(out), "--budget", budget, "--quiet-trials", "0"])
    assert rc != 0 and not out.exists()
    assert f"--budget must be a finite number of false alarms per minute > 0, got {float(budget)}" in capsys.readouterr().err


def _tiny_model(tmp_path):
    run_training(tmp_path / "m", seed=3, source="synthetic", workers=1, progress=False, plan=TINY)
    return tmp_path / "m" / "slip_gru.pt"


def test_tune_detector_writes_the_same_weights_with_the_decision_tuned_on_the_validation_trials(tmp_path):
    model = _tiny_model(tmp_path)
    out = tmp_path / "retuned.pt"
    rc = detector_cli.tune_detector(
        [
            "--model",
            str(model),
            "--out",
            str(out),
            "--plan",
            "quick",
            "--seed",
            "3",
            "--source",
            "synthetic",
            "--quiet-trials",
            "0",
            "--budget",
            "4",
            "--workers",
            "1",
            "--json",
            str(tmp_path / "t.json"),
        ]
    )
    assert rc == 0
    a = torch.load(model, weights_only=True)
    b = torch.load(out, weights_only=True)
    assert a["version"] == b["version"] and a["state_dict"].keys() == b["state_dict"].keys()
    assert all(torch.equal(a["state_dict"][k], b["state_dict"][k]) for k in a["state_dict"])
    # The decision is the tuning rule's choice on the quick plan's validation trials.
    det = GruSlipDetector.load(model)
    sets = build_sets("synthetic", "val", PLANS["quick"].n_val, 3, det.feature_config, 1, False)
    expect, _ = tune_decision(
        [sequence_probabilities(det.net, fs).max(axis=1) for fs in sets],
        sets,
        "gru",
        warmup_frames=det.decision_config.warmup_frames,
        budget=4.0,
    )
    retuned = GruSlipDetector.load(out)
    assert retuned.decision_config == expect
    note = retuned.metadata["training"]["retuned"]
    assert note["budget_per_min"] == 4.0
    assert note["from"] == model.name and len(note["from_sha256"]) == 64
    assert note["trials"] == {"synthetic:val": PLANS["quick"].n_val}
    assert retuned.metadata["training"]["source"] == "synthetic", "the training provenance is kept"
    rep = json.loads((tmp_path / "t.json").read_text())
    assert rep["decision"]["on_threshold"] == expect.on_threshold and rep["grid"]


def test_tune_detector_adds_the_no_slip_pool_of_the_generator(tmp_path, monkeypatch, capsys):
    """The gen path without simulating: build_sets answers synthetic trials and records
    what it was asked for, so the pool's split, size and seed are checked."""
    model = _tiny_model(tmp_path)
    asked = []
    cfg = FeatureConfig()

    def fake(source, split, count, seed, config, workers, progress, cache=None):
        asked.append((source, split, count, seed))
        kind = "test" if split == "quiet_val" else "val"
        return build_sets("synthetic", kind, min(count, 2), seed, config or cfg, 1, False)

    monkeypatch.setattr(tr, "build_sets", fake)
    rc = detector_cli.tune_detector(
        [
            "--model",
            str(model),
            "--out",
            str(tmp_path / "r.pt"),
            "--plan",
            "quick",
            "--quiet-trials",
            "7",
            "--seed",
            "2",
            "--workers",
            "1",
        ]
    )
    assert rc == 0
    plan = PLANS["quick"]
    assert asked == [("gen", "val", plan.n_val, 2), ("sim", "val", plan.n_val_shipped, 2), ("gen", "quiet_val", 7, 2)]
    assert "warning:" in capsys.readouterr().err, "a few seconds of no-slip time are not minutes"
    note = GruSlipDetector.load(tmp_path / "r.pt").metadata["training"]["retuned"]
    assert note["trials"]["gen:quiet_val"] == 7


def test_tune_detector_refuses_what_it_cannot_do_naming_it(tmp_path, capsys):
    model = _tiny_model(tmp_path)
    assert (
        detector_cli.tune_detector(
            ["--model", str(model), "--out", str(model), "--source", "synthetic", "--quiet-trials", "0"]
        )
        != 0
    )
    assert "is the model being retuned" in capsys.readouterr().err
    assert (
        detector_cli.tune_detector(["--model", str(model), "--out", str(tmp_path / "x.pt"), "--source", "synthetic"])
        != 0
    )
    assert "--quiet-trials 300 needs --source gen" in capsys.readouterr().err
    assert (
        detector_cli.tune_detector(
            ["--model", str(tmp_path / "missing.pt"), "--out", str(tmp_path / "x.pt"), "--quiet-trials", "0"]
        )
        != 0
    )
    assert "does not exist" in capsys.readouterr().err
    assert not (tmp_path / "x.pt").exists()



def _answer_with_synthetic_sets(monkeypatch, pool: str, pool_from: str, shift: int = 0) -> list:
    """Answer every set a training run asks for with synthetic trials, the no-slip pool
    ``pool`` with synthetic no-slip trials of split ``pool_from`` (seeds shifted by
    ``shift``), so that nothing is simulated; return the list of what was asked."""
    real = tr.build_sets
    asked: list = []

    def fake(source, split, count, seed, config, workers, progress, cache=None):
        asked.append((source, split, count))
        if split == pool:
            sets = [fs for fs in real("synthetic", pool_from, 8 * count, seed + shift, config, 1, False)
                    if not fs.labels.any()]
            assert len(sets) >= count
            return sets[:count]
        return real("synthetic", split, count, seed, config, 1, False)

    monkeypatch.setattr(tr, "build_sets", fake)
    return asked


def _same_weights(run_a, run_b) -> bool:
    a = torch.load(run_a / "slip_gru.pt", weights_only=True)["state_dict"]
    b = torch.load(run_b / "slip_gru.pt", weights_only=True)["state_dict"]
    return all(torch.equal(a[k], b[k]) for k in a)


def test_a_plan_with_a_no_slip_pool_tunes_on_it_but_trains_as_without(tmp_path, monkeypatch):
    """``n_val_quiet``: the pool enters the decision's tuning only, so the weights are those
    of the same plan without it (the training's validation loss does not see it), and the
    provenance counts it. A source without the generator's pool is refused. Every set
    asked for is answered with synthetic trials (the pool: synthetic no-slip trials), so
    nothing is simulated."""
    from dataclasses import replace

    quiet = replace(TINY, n_val_quiet=3)
    with pytest.raises(ValueError, match="needs source 'gen'"):
        run_training(tmp_path / "x", seed=3, source="synthetic", workers=1, progress=False, plan=quiet)
    asked = _answer_with_synthetic_sets(monkeypatch, "quiet_val", "test")
    without = run_training(tmp_path / "a", seed=3, source="gen", workers=1, progress=False, plan=TINY)
    assert ("gen", "quiet_val", 3) not in asked
    with_pool = run_training(tmp_path / "b", seed=3, source="gen", workers=1, progress=False, plan=quiet)
    assert asked.count(("gen", "quiet_val", 3)) == 1
    assert _same_weights(tmp_path / "a", tmp_path / "b"), "the pool must not enter the training"
    assert with_pool["provenance"]["trials"]["val_quiet"] == 3 and "val_quiet" not in without["provenance"]["trials"]
    minutes = [[g["no_slip_trials_minutes"] or 0.0 for g in r["decision_grid"]] for r in (without, with_pool)]
    assert min(minutes[1]) > max(minutes[0]), "the tuning counted the pool's no-slip time"


def test_a_plan_with_a_no_slip_training_pool_trains_on_it(tmp_path, monkeypatch):
    """``n_train_quiet``: the training pool ("quiet_train") is added to the training split,
    so the weights differ from those of the same plan without it and the provenance counts
    it; a source without the generator is refused, naming the pool. The whole-hand model: the
    per-pad one trains on touching pads only, which synthetic no-slip trials have none of."""
    from dataclasses import replace

    hand = replace(TINY, train=replace(TINY.train, per_pad=False))
    pooled = replace(hand, n_train_quiet=3)
    with pytest.raises(ValueError, match=r"n_train_quiet 3.*needs source 'gen'"):
        run_training(tmp_path / "x", seed=3, source="synthetic", workers=1, progress=False, plan=pooled)
    asked = _answer_with_synthetic_sets(monkeypatch, "quiet_train", "train", shift=11)
    without = run_training(tmp_path / "a", seed=3, source="gen", workers=1, progress=False, plan=hand)
    assert ("gen", "quiet_train", 3) not in asked
    with_pool = run_training(tmp_path / "b", seed=3, source="gen", workers=1, progress=False, plan=pooled)
    assert asked.count(("gen", "quiet_train", 3)) == 1
    assert not _same_weights(tmp_path / "a", tmp_path / "b"), "the pool must enter the training"
    assert with_pool["provenance"]["trials"]["train"] == without["provenance"]["trials"]["train"] + 3
    assert with_pool["provenance"]["trials"]["train_quiet"] == 3 and "train_quiet" not in without["provenance"]["trials"]


def test_the_no_slip_plan_trains_on_one_pool_and_tunes_on_another():
    plan = PLANS["hand-norm-floor-all-noslip"]
    base = PLANS["hand-norm-floor-all"]
    assert plan.n_train_quiet and plan.n_val_quiet and plan.train == base.train
    train = {s.seed for s in specs("gen", "quiet_train", 50, 0)}
    val = {s.seed for s in specs("gen", "quiet_val", 50, 0)}
    test = {s.seed for s in specs("gen", "quiet_test", 50, 0)}
    assert not (train & val) and not (train & test) and not (val & test)


def test_a_plan_that_fixes_the_decision_ships_it_and_reports_the_tuning_rules_beside(tmp_path, monkeypatch):
    """``decision``: the shipped model carries the plan's hysteresis, not the tuning rule's;
    the report names the source, keeps the rule's setting and scores it on every held-out
    set (``n_test_quiet`` adds the held-out no-slip pool to them). Without a fixed decision
    the model ships the rule's, with the same weights."""
    from dataclasses import replace

    from rsc_slip_detector.detector import DecisionConfig

    fixed = DecisionConfig(on_threshold=0.55, off_threshold=0.35, min_on_frames=4, min_off_frames=3, warmup_frames=3)
    with pytest.raises(ValueError, match=r"n_test_quiet 3\): it needs source 'gen'"):
        run_training(tmp_path / "x", seed=3, source="synthetic", workers=1, progress=False,
                     plan=replace(TINY, n_test_quiet=3))
    asked = _answer_with_synthetic_sets(monkeypatch, "quiet_test", "test", shift=5)
    tuned = run_training(tmp_path / "a", seed=3, source="gen", workers=1, progress=False, plan=TINY)
    planned = run_training(tmp_path / "b", seed=3, source="gen", workers=1, progress=False,
                           plan=replace(TINY, decision=fixed, n_test_quiet=3))
    assert asked.count(("gen", "quiet_test", 3)) == 1
    assert _same_weights(tmp_path / "a", tmp_path / "b")
    rule = DecisionConfig(**tuned["model"]["tuned_decision"])
    assert rule != fixed, "the test needs a fixed decision the rule does not choose"
    assert GruSlipDetector.load(tmp_path / "a" / "slip_gru.pt").decision_config == rule
    assert tuned["model"]["decision_source"] == "tuned" and tuned["model"]["decision"] == tuned["model"]["tuned_decision"]
    assert GruSlipDetector.load(tmp_path / "b" / "slip_gru.pt").decision_config == fixed
    assert planned["model"]["decision_source"] == "plan" and DecisionConfig(**planned["model"]["decision"]) == fixed
    assert DecisionConfig(**planned["model"]["tuned_decision"]) == rule
    assert set(planned["evaluations"]) == set(tuned["evaluations"]) | {"quiet_test"}
    quiet = planned["evaluations"]["quiet_test"]["gru"]
    assert quiet["no_slip_trials_minutes"] > 0 and quiet["events"] == 0
    for name, ev in planned["evaluations"].items():
        at_rule = ev["gru"]["at_tuned_decision"]
        assert DecisionConfig(**at_rule["decision"]) == rule, name
        # The rule's setting scored on the fixed model equals the tuned model's own figures.
        own = tuned["evaluations"].get(name, {}).get("gru")
        if own is not None:
            assert at_rule["recall"] == own["recall"], name
            assert at_rule["false_alarms_per_min_no_slip"] == own["at_tuned_decision"]["false_alarms_per_min_no_slip"]
