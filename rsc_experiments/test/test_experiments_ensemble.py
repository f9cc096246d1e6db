"""``rsc ensemble-detector`` (models of one recipe, other training seeds, combined into one
file) and ``rsc tune-detector --match`` (a decision tuned at the false-alarm rate another
model gives on the same trials)."""

from __future__ import annotations

import hashlib
from dataclasses import asdict, replace

import numpy as np
import pytest
import torch
from rsc_experiments.training_run import PLANS, RunPlan, build_sets, run_training, validation_specs

from rsc_experiments import detector_cli
from rsc_slip_detector.detector import DecisionConfig
from rsc_slip_detector.gru import GruSlipDetector, default_model_path, save_model
from rsc_slip_detector.train import (
    TrainConfig,
    matched_budget,
    no_slip_false_alarms_per_min,
    score_sets,
    sequence_probabilities,
    tune_decision,
)

#: Version 5 networks (whole hand, load-normalized, over the noise floor), a few seconds each.
TINY_V5 = RunPlan(n_train=6, n_val=4, n_test=4, train=TrainConfig(epochs=1, hidden_size=16, num_layers=1,
                                                                    per_pad=False, load_norm=True, noise_floor=True))


@pytest.fixture(scope="module")
def members(tmp_path_factory):
    """Two models of one recipe on the same synthetic trials, training seeds 3 and 4."""
    root = tmp_path_factory.mktemp("members")
    paths = []
    for seed in (3, 4):
        run_training(root / f"s{seed}", seed=3, source="synthetic", workers=1, progress=False, plan=TINY_V5,
                     train_seed=seed)
        paths.append(root / f"s{seed}" / "slip_gru.pt")
    return paths


def test_ensemble_detector_writes_the_mean_of_its_members_with_their_provenance(members, tmp_path, capsys):
    out = tmp_path / "ens.pt"
    assert detector_cli.ensemble_detector([*map(str, members), "--out", str(out)]) == 0
    blob = torch.load(out, weights_only=True)
    assert blob["version"] == 6 and len(blob["state_dicts"]) == 2
    a, b = (GruSlipDetector.load(p) for p in members)
    ens = GruSlipDetector.load(out)
    assert ens.decision_config == a.decision_config, "the first member's decision until retuned"
    info = ens.metadata["ensemble"]["member_training"]
    assert [m["file"] for m in info] == [str(p) for p in members]
    assert [m["sha256"] for m in info] == [hashlib.sha256(p.read_bytes()).hexdigest() for p in members]
    assert [m["train_seed"] for m in info] == [3, 4]
    assert ens.metadata["training"]["source"] == "synthetic"
    assert ens.metadata["input_ranges"] == a.metadata["input_ranges"], "the members' training ranges, kept"
    fs = build_sets("synthetic", "val", 2, 3, ens.feature_config, 1, False)[0]
    pa, pb = sequence_probabilities(a.net, fs), sequence_probabilities(b.net, fs)
    assert np.abs(pa - pb).max() > 1e-3, "two seeds give two models"
    np.testing.assert_allclose(sequence_probabilities(ens.net, fs), (pa + pb) / 2, atol=1e-6)


def test_ensemble_detector_refuses_what_it_cannot_combine_naming_it(members, tmp_path, capsys):
    out = tmp_path / "ens.pt"

    def refused(argv, message):
        assert detector_cli.ensemble_detector(argv) != 0
        assert message in capsys.readouterr().err
        assert not out.exists()

    refused([str(members[0]), "--out", str(out)], "an ensemble needs 2 or more models, got 1")
    refused([str(members[0]), str(members[0]), "--out", str(out)], "the same weights twice")
    refused([*map(str, members), "--out", str(members[1])], "is one of the members")
    refused([str(members[0]), str(tmp_path / "none.pt"), "--out", str(out)], "does not exist")
    # Another recipe: the shipped per-pad model reads other inputs.
    per_pad = default_model_path().parent / "slip_gru_per_pad.pt"
    refused([str(members[0]), str(per_pad), "--out", str(out)], "its architecture")


def test_tune_detector_matches_the_false_alarm_rate_of_another_model(members, tmp_path, capsys):
    ens = tmp_path / "ens.pt"
    assert detector_cli.ensemble_detector([*map(str, members), "--out", str(ens)]) == 0
    out = tmp_path / "tuned.pt"
    common = ["--plan", "quick", "--seed", "3", "--source", "synthetic", "--quiet-trials", "0", "--workers", "1"]
    # The first member at its own decision gives no false alarm on these trials: nothing to match.
    assert detector_cli.tune_detector(["--model", str(ens), "--out", str(out), "--match", str(members[0]),
                                       *common]) != 0
    assert "it gives none on these trials; give --budget" in capsys.readouterr().err and not out.exists()
    # At a low threshold it errs.
    first = GruSlipDetector.load(members[0])
    ref = tmp_path / "ref.pt"
    save_model(ref, first.net, first.feature_config, first.channel_names, first.joint_names,
               DecisionConfig(0.1, 0.05, 1, 1, 3), first.metadata["training"])
    assert detector_cli.tune_detector(["--model", str(ens), "--out", str(out), "--match", str(ref), *common]) == 0
    a, e = GruSlipDetector.load(ref), GruSlipDetector.load(ens)
    sets = build_sets("synthetic", "val", PLANS["quick"].n_val, 3, a.feature_config, 1, False)
    fa = no_slip_false_alarms_per_min(score_sets([sequence_probabilities(a.net, fs).max(axis=1) for fs in sets],
                                                 sets, a.decision_config, "gru"))
    assert fa > 0, "a budget of 0 would be refused: the test needs a reference that errs"
    expect, _ = tune_decision([sequence_probabilities(e.net, fs).max(axis=1) for fs in sets], sets, "gru",
                              warmup_frames=e.decision_config.warmup_frames, budget=fa)
    tuned = GruSlipDetector.load(out)
    assert tuned.decision_config == expect
    assert torch.load(out, weights_only=True)["version"] == 6
    note = tuned.metadata["training"]["retuned"]
    assert note["budget_per_min"] == pytest.approx(fa)
    assert note["budget_matched_to"]["model"] == ref.name
    assert note["budget_matched_to"]["decision"]["on_threshold"] == a.decision_config.on_threshold
    assert tuned.metadata["ensemble"]["member_training"] == e.metadata["ensemble"]["member_training"]
    with pytest.raises(SystemExit):
        detector_cli.tune_detector(["--model", str(ens), "--out", str(out), "--match", str(ref), "--budget", "2",
                                    *common])
    assert "not allowed with argument" in capsys.readouterr().err


def test_a_plan_of_several_members_trains_them_as_separate_runs_would_and_ships_their_ensemble(members, tmp_path):
    """members=2: the networks of training seeds 3 and 4 (bit for bit those of two runs with
    --train-seed 3 and 4 on the same trials), in one version 6 file whose decision is the
    tuning rule's at the false alarms member 0 gives at the plan's decision."""
    low = DecisionConfig(0.1, 0.05, 1, 1, 3)  # member 0 errs at it on these trials: a usable budget
    plan = replace(TINY_V5, members=2, decision=low)
    rep = run_training(tmp_path / "ens", seed=3, source="synthetic", workers=1, progress=False, plan=plan,
                       train_seed=3)
    path = tmp_path / "ens" / "slip_gru.pt"
    blob = torch.load(path, weights_only=True)
    assert blob["version"] == 6
    for got, alone in zip(blob["state_dicts"], members, strict=True):
        want = torch.load(alone, weights_only=True)["state_dict"]
        assert got.keys() == want.keys() and all(torch.equal(got[k], want[k]) for k in want)
    ens = GruSlipDetector.load(path)
    assert [m["train_seed"] for m in ens.metadata["ensemble"]["member_training"]] == [3, 4]
    assert ens.metadata["training"]["members"] == 2 and ens.metadata["training"]["train_config"]["seed"] == 3
    sets = [fs for spec in validation_specs(plan, "synthetic", 3) for fs in build_sets(*spec, ens.feature_config, 1,
                                                                                        False)]
    first = GruSlipDetector.load(members[0])
    budget, _ = matched_budget([sequence_probabilities(first.net, fs).max(axis=1) for fs in sets], sets, low)
    expect, _ = tune_decision([sequence_probabilities(ens.net, fs).max(axis=1) for fs in sets], sets, "gru",
                              warmup_frames=3, budget=budget)
    assert ens.decision_config == expect
    m = rep["model"]
    assert m["decision_source"] == "matched" and m["decision"] == asdict(expect)
    assert m["matched"]["budget_per_min"] == pytest.approx(budget) and m["matched"]["member_decision"] == asdict(low)
    assert [x["train_seed"] for x in m["members"]] == [3, 4]
    assert rep["evaluations"]["test"]["gru"]["summary"]["trials"] == TINY_V5.n_test


def test_a_plan_of_several_members_needs_a_decision_and_networks_that_combine():
    with pytest.raises(ValueError, match="needs its decision"):
        replace(TINY_V5, members=2)
    with pytest.raises(ValueError, match="members must be 1 to 8, got 9"):
        replace(TINY_V5, members=9, decision=DecisionConfig())
    with pytest.raises(ValueError, match="only whole-hand networks over the noise floor"):
        replace(TINY_V5, members=2, decision=DecisionConfig(), train=replace(TINY_V5.train, noise_floor=False))
    assert PLANS["hand-norm-floor-all-noslip-x3"].members == 3
