"""``rsc eval stress``: conditions set on top of held-out draws, scored per condition."""

import json

import numpy as np
import pytest
from rsc_experiments.stress import CONDITIONS, main, overrides, run_battery, stress_trial

from rsc_slip_detector.evaluation import make_detector


def test_a_condition_sets_or_multiplies_on_top_of_the_draw():
    base = {"pze.amp_noise": 0.002, "pzr.noise": 0.4, "object.friction": 0.5}
    out = overrides(base, "amp_noise_x10")
    assert out["pze.amp_noise"] == pytest.approx(0.02) and out["pzr.noise"] == 0.4 and out["object.friction"] == 0.5
    assert overrides(base, "pzr_offset_x10")["pzr.offset_spread"] == 3.0
    assert overrides({}, "hum_x20")["pze.hum_amplitude"] == pytest.approx(20 * 4e-4)  # the simulator's default
    assert overrides(base, "base") == base and base == {"pze.amp_noise": 0.002, "pzr.noise": 0.4, "object.friction": 0.5}


def test_the_same_draw_under_a_condition_differs_only_by_it():
    """Draw 0 of the test split as drawn and with 3 kPa PzR offsets: the same PzE, truth and
    efforts, and PzR frames that differ (so the condition reached the simulator)."""
    det = make_detector("gru", None, None)
    (a,) = stress_trial((2_000_000, "test", "base", (det.feature_config,)))
    (b,) = stress_trial((2_000_000, "test", "pzr_offset_x10", (det.feature_config,)))
    assert b.trial.info["condition"] == "pzr_offset_x10"
    np.testing.assert_array_equal(a.trial.truth_slip, b.trial.truth_slip)
    np.testing.assert_array_equal(a.log_energy, b.log_energy)
    assert np.abs(a.trial.pzr - b.trial.pzr).max() > 1.0


def test_the_battery_reports_every_condition_and_refuses_unknown_ones(tmp_path, capsys):
    det = make_detector("gru", None, None)
    with pytest.raises(ValueError, match="unknown condition"):
        run_battery(det, 1, conditions=["base", "nope"])
    with pytest.raises(ValueError, match="--split"):
        run_battery(det, 1, split="train")
    out = tmp_path / "stress.json"
    assert main(["--draws", "1", "--conditions", "base,pzr_lag_x6", "--workers", "1", "--json", str(out)]) == 0
    rep = json.loads(out.read_text())
    assert list(rep["conditions"]) == ["base", "pzr_lag_x6"] and rep["clock"] == "sensor time"
    for row in rep["conditions"].values():
        assert row["trials"] == 1 and row["stuck_trials"] == 0
    assert rep["conditions"]["pzr_lag_x6"]["overrides"] == CONDITIONS["pzr_lag_x6"]
    assert main(["--draws", "0"]) != 0 and "--draws" in capsys.readouterr().err


def test_a_compared_model_is_scored_on_the_same_trials(tmp_path):
    """--compare scores a second model on the same simulations: the shipped model compared
    with itself gives its own rows, and a model reading other features (the mains notch)
    is featurized for its own layout."""
    import dataclasses

    from rsc_experiments.stress import _rows

    det = make_detector("gru", None, None)
    rep = run_battery(det, 1, conditions=["hum_x20"], workers=1, compare={"same": det})
    assert rep["compare"]["same"] == rep["conditions"]
    notched = make_detector("gru", None, None)
    notched.feature_config = dataclasses.replace(det.feature_config, mains_notch=True)
    (plain, notch) = stress_trial((2_000_000, "test", "hum_x20", (det.feature_config, notched.feature_config)))
    assert np.abs(plain.log_energy - notch.log_energy)[:, :, 0].max() > 0.5  # the hum in the lowest band, once
    assert _rows(det, ["hum_x20"], [plain], 1) == run_battery(det, 1, conditions=["hum_x20"], workers=1)["conditions"]


def test_every_condition_lies_beyond_the_training_ranges():
    """The battery tests what the training never drew: each condition is outside the
    generator's training range for every draw it is set on (a wider training must move it)."""
    from rsc_experiments.generator import TRAIN_RANGES as T

    from rsc_sim_bridge.pze import PzeParams
    from rsc_sim_bridge.pzr import PzrParams

    c, pzr = CONDITIONS, PzrParams()
    assert c["pzr_offset_x10"]["pzr.offset_spread"] > T["pzr_offset_kpa"][1]
    assert c["pzr_noise_x5"]["pzr.noise"] > pzr.noise * T["pzr_noise"][1]
    assert c["pzr_gain_x6"]["pzr.gain_spread"] > T["pzr_gain_spread"][1]
    assert c["pzr_lag_x6"]["pzr.lag"] > 1e-3 * T["pzr_lag_ms"][1]
    assert c["amp_noise_x10"]["pze.amp_noise"][1] * T["amp_noise"][0] >= T["amp_noise"][1]
    assert c["hum_x20"]["pze.hum_amplitude"][1] * T["hum_amplitude"][0] >= T["hum_amplitude"][1]
    assert c["pze_clip_50mV"]["pze.full_scale"] < PzeParams().full_scale  # the training never clips
    for key in ("pze.texture_gain", "pze.stickslip_gain", "pze.incipient_gain"):
        assert c["weak_signal_x0.25"][key][1] * T["pze_gain"][1] <= T["pze_gain"][0]
        assert c["strong_signal_x4"][key][1] * T["pze_gain"][0] >= T["pze_gain"][1]


def test_the_noise_level_check_is_counted_per_condition():
    """A model without training ranges counts nothing (None); one whose ranges lie far below
    the simulated noise reports every trial, one whose ranges hold it reports none."""
    import copy

    from rsc_experiments.stress import _rows, level_flagged

    det = make_detector("gru", None, None)
    (fs,) = stress_trial((2_000_000, "test", "base", (det.feature_config,)))
    assert level_flagged(det, fs) is None and _rows(det, ["base"], [fs], 1)["base"]["level_check_trials"] is None
    c, b = det.feature_config.num_channels, det.feature_config.num_bands
    for (lo, hi), expect in (((-30.0, -29.0), True), ((-30.0, 10.0), False)):
        ranged = copy.copy(det)
        ranged.metadata = {**det.metadata, "input_ranges": {"noise_level": {
            "low": [[lo] * b] * c, "high": [[hi] * b] * c, "settle_frames": 100}}}
        assert level_flagged(ranged, fs) is expect
        assert _rows(ranged, ["base"], [fs], 1)["base"]["level_check_trials"] == int(expect)
