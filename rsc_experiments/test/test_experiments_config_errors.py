"""Configuration errors at the experiment entry point: exit code 2 and one line that names
the problem (the graph entry points: rsc_bringup/test/test_bringup_config_errors.py)."""

from __future__ import annotations

import pytest

from rsc_common.errors import ConfigError


def test_experiment_reports_a_refused_configuration_in_one_line(monkeypatch, capsys):
    from rsc_bringup.runner import GraphError
    from rsc_experiments import experiment_cli

    def refused(*_a, **_k):
        raise GraphError("sim_bridge exited during start-up (exit code 2); last log lines:\n"
                         "pybullet build time: x\n[rsc] refused to start: parameter 'seed' = -1 is below its minimum 0")

    monkeypatch.setattr(experiment_cli, "run_online", refused)
    assert experiment_cli.experiment(["tri_asym_10N", "--trials", "1"]) == 2
    assert capsys.readouterr().err.splitlines() == [
        "rsc experiment: sim_bridge: parameter 'seed' = -1 is below its minimum 0"]

    def bad_scenario(*_a, **_k):
        raise ConfigError("controlled_trials.yaml: unknown key 'bench.dampnig' (did you mean 'damping'?)")

    monkeypatch.setattr(experiment_cli, "controlled_trials", bad_scenario)
    assert experiment_cli.experiment(["controlled_trials", "--trials", "1"]) == 2
    assert capsys.readouterr().err.splitlines() == [
        "rsc experiment: controlled_trials.yaml: unknown key 'bench.dampnig' (did you mean 'damping'?)"]

    def broken(*_a, **_k):
        raise GraphError("pze_stream failed (exit code -11); last log lines:\n(no log)")

    monkeypatch.setattr(experiment_cli, "run_online", broken)
    with pytest.raises(GraphError):  # not a configuration error: it stays a failure with its details
        experiment_cli.experiment(["tri_asym_10N", "--trials", "1"])


def test_experiment_set_reaches_the_graph_and_is_refused_where_there_is_none(monkeypatch, capsys):
    """``--set NODE.PARAM=VALUE`` goes to every trial's graph (after ``--model``); a malformed one
    or one given to a run without the graph is refused in one line, before any trial."""
    from rsc_experiments import experiment_cli

    seen = {}

    def online(name, configs, seeds, work_dir, **kw):
        seen["overrides"] = kw["overrides"]
        return {"experiment": name}, {}

    monkeypatch.setattr(experiment_cli, "run_online", online)
    monkeypatch.setattr(experiment_cli, "_write_json", lambda *_a: None)
    assert experiment_cli.experiment(["tri_asym_10N", "--trials", "1", "--model", "m.pt",
                                      "--set", "internal_force_controller.reslip_margin=0"]) == 0
    assert seen["overrides"][0].startswith("slip_detector.model_path=") and seen["overrides"][0].endswith("m.pt")
    assert seen["overrides"][1:] == ["internal_force_controller.reslip_margin=0"]
    assert experiment_cli.experiment(["tri_asym_10N", "--trials", "1"]) == 0 and seen["overrides"] is None
    for args in (["controlled_trials"], ["tri_asym_10N", "--loop", "oracle"]):
        with pytest.raises(SystemExit) as e:
            experiment_cli.experiment([*args, "--set", "internal_force_controller.hold_time=1"])
        assert e.value.code == 2 and "--set applies to the graph loop" in capsys.readouterr().err


def test_controlled_trials_run_the_model_they_are_given(tmp_path):
    """``--model`` reaches the controlled trials' detector: a missing file is refused before
    any trial runs, and the figures name the model that made them."""
    from rsc_experiments.experiment import controlled_trials

    from rsc_slip_detector.gru import ModelError, default_model_path

    with pytest.raises(ModelError, match=r"missing\.pt"):
        controlled_trials([0], model_path=tmp_path / "missing.pt", progress=False)
    v1 = default_model_path().parent / "slip_gru_v1.pt"
    out = controlled_trials([0], model_path=v1, progress=False)
    assert out["model"] == str(v1) and out["recall"] == 1.0
    assert controlled_trials([0], detector="baseline", progress=False).get("model") is None


def test_the_held_out_split_choices_are_the_generators_splits_that_train_nothing(capsys):
    """``--split`` of ``eval detector`` and ``experiment generated`` was listed by hand in
    each command; both now take the generator's splits less train and val, and a split of
    generated trials is refused with the other sources, naming the split."""
    from rsc_experiments.dataset import HELD_OUT_SPLITS, SPLIT_OFFSET
    from rsc_experiments.detector_cli import eval_detector
    from rsc_experiments.generator import SPLITS

    assert set(SPLIT_OFFSET) == set(SPLITS)
    assert HELD_OUT_SPLITS == tuple(s for s in SPLITS if s not in ("train", "val")) == ("test", "ood", "family")
    for split in ("ood", "family"):
        assert eval_detector(["--split", split, "--source", "sim"]) == 2
        assert f"--split {split} needs --source gen" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        eval_detector(["--split", "train"])
