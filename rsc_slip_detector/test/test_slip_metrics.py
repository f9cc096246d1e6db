"""Scoring that cannot hide a failure: stuck flags, flag-on time without slip, per-pad
false alarms (rsc_slip_detector.metrics, module docstring = the spec)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rsc_slip_detector.metrics import TOLERANCE, aggregate, score_trial

T_START = 0.2
DT = 0.0016  # decision hop [s]
TRUTH_DT = 0.001


def grid(duration: float = 2.0) -> tuple[np.ndarray, np.ndarray]:
    return np.arange(0.0, duration, DT), np.arange(0.0, duration, TRUTH_DT)


def test_flag_stuck_on_from_the_first_frame_on_a_no_slip_trial_is_a_false_alarm_and_stuck():
    dt, t = grid()
    s = score_trial(dt, np.ones_like(dt, bool), t, np.zeros_like(t, bool), "manipulation_no_slip", t_start=T_START)
    # Before: the run started before t_start and was dropped (0 false alarms, nothing seen).
    assert s.events == 0 and s.false_alarms >= 1
    assert s.stuck_from_start is True
    assert s.flag_on_no_slip_fraction == pytest.approx(1.0)
    assert s.flag_on_no_slip_s == pytest.approx(dt[-1] - T_START)
    assert s.scored_s == pytest.approx(s.duration) and s.duration == pytest.approx(dt[-1] - T_START)
    rep = aggregate([s], "x")
    assert rep["false_alarms"] >= 1 and rep["false_alarms_per_min"] > 0
    assert rep["stuck_trials"] == 1 and rep["flag_on_no_slip_fraction"] == pytest.approx(1.0)
    assert rep["per_scenario"]["manipulation_no_slip"]["stuck_trials"] == 1


def test_flag_stuck_on_through_a_slip_event_matches_it_but_is_reported_stuck():
    dt, t = grid()
    truth = (t >= 1.0) & (t < 1.2)
    s = score_trial(dt, np.ones_like(dt, bool), t, truth, "tri_asym_10N", t_start=T_START)
    assert s.events == 1 and s.detected == 1 and s.false_alarms == 0  # recall 1 ...
    assert s.onset_delays[0] == pytest.approx(T_START - 1.0)  # ... on since t_start (clipped)
    assert s.stuck_from_start is True
    outside = s.duration - (0.199 + 2 * TOLERANCE)
    assert s.outside_events_s == pytest.approx(outside, abs=2 * DT)
    assert s.flag_on_no_slip_fraction == pytest.approx(1.0, abs=1e-6)  # ... but on everywhere else
    rep = aggregate([s], "x")
    assert rep["recall"] == 1.0 and rep["stuck_trials"] == 1 and rep["flag_on_no_slip_fraction"] > 0.9


def test_a_correct_detection_is_on_without_slip_for_almost_no_time():
    dt, t = grid()
    truth = (t >= 1.0) & (t < 1.2)
    flag = (dt >= 1.008) & (dt < 1.23)  # 8 ms late on, 30 ms late off: inside the windows
    s = score_trial(dt, flag, t, truth, t_start=T_START)
    assert s.detected == 1 and s.false_alarms == 0 and s.stuck_from_start is False
    assert s.flag_on_no_slip_s == pytest.approx(0.0, abs=1e-9)
    assert s.flag_on_no_slip_fraction == pytest.approx(0.0, abs=1e-9)
    assert s.flag_on_s == pytest.approx(0.2224, abs=2 * DT)


def test_a_run_still_on_at_t_start_is_clipped_one_over_before_is_ignored():
    dt, t = grid()
    no_slip = np.zeros_like(t, bool)
    before = score_trial(dt, dt < 0.15, t, no_slip, t_start=T_START)  # off by t_start: ignored
    assert before.false_alarms == 0 and before.flag_on_s == 0.0 and before.stuck_from_start is False
    straddle = score_trial(dt, dt < 0.3, t, no_slip, t_start=T_START)  # on at t_start until 0.3 s
    assert straddle.false_alarms == 1 and straddle.stuck_from_start is False
    assert straddle.flag_on_no_slip_s == pytest.approx(0.3 - T_START, abs=DT)
    # It matches an event that starts within the tolerance of its end.
    truth = (t >= 0.33) & (t < 0.5)
    m = score_trial(dt, dt < 0.3, t, truth, t_start=T_START)
    assert m.detected == 1 and m.false_alarms == 0 and m.onset_delays[0] == pytest.approx(T_START - 0.33)


def test_stuck_needs_the_flag_on_at_t_start_and_more_than_90_percent_on():
    dt, t = grid()
    no_slip = np.zeros_like(t, bool)
    late = score_trial(dt, dt >= 0.25, t, no_slip, t_start=T_START)  # on for 97 % but not at t_start
    assert late.stuck_from_start is False and late.flag_on_no_slip_fraction > 0.9
    short = score_trial(dt, dt < 1.5, t, no_slip, t_start=T_START)  # on at t_start, 72 %
    assert short.stuck_from_start is False
    chatter = score_trial(dt, (np.arange(dt.size) % 50) != 49, t, no_slip, t_start=T_START)  # off 1 frame in 50
    assert chatter.stuck_from_start is True and chatter.false_alarms > 10


@settings(max_examples=40, deadline=None)
@given(st.floats(0.3, 1.6), st.floats(0.02, 0.3), st.floats(0.0, 1.0))
def test_flag_on_time_splits_into_in_window_and_no_slip_time(onset, length, cut):
    dt, t = grid()
    truth = (t >= onset) & (t < onset + length)
    flag = dt >= T_START + cut * (dt[-1] - T_START)
    s = score_trial(dt, flag, t, truth, t_start=T_START)
    assert 0.0 <= s.flag_on_no_slip_s <= s.flag_on_s <= s.scored_s + 1e-9
    assert 0.0 <= s.outside_events_s <= s.scored_s + 1e-9
    assert s.flag_on_no_slip_s <= s.outside_events_s + 1e-9
    windows = s.scored_s - s.outside_events_s
    assert s.flag_on_s - s.flag_on_no_slip_s <= windows + 1e-9
    assert s.flag_on_no_slip_fraction is not None and 0.0 <= s.flag_on_no_slip_fraction <= 1.0 + 1e-9


def test_per_pad_false_alarms_are_counted_on_the_pad_that_does_not_slip():
    dt, t = grid()
    names = ["a", "b", "c"]
    speed = np.zeros((t.size, 3))
    speed[(t >= 1.0) & (t < 1.2), 0] = 0.01  # pad a slips
    prob = np.zeros((dt.size, 3))
    prob[(dt >= 1.005) & (dt < 1.22), 0] = 0.9  # a: a correct run
    prob[(dt >= 1.005) & (dt < 1.22), 1] = 0.9  # b: on during a's slip, b does not slip
    prob[(dt >= 0.5) & (dt < 0.52), 1] = 0.7  # b: a spurious blip
    prob[(dt >= 0.7) & (dt < 0.72), 2] = 0.55  # c: below the on threshold
    prob[dt < 0.3, 2] = 0.95  # c: on from the start, still on at t_start: clipped, counted
    grasp = prob.max(axis=1) >= 0.6
    s = score_trial(dt, grasp, t, (speed > 1e-3).any(axis=1), t_start=T_START, pad_probability=prob,
                    on_threshold=0.6, pad_names=names, pad_truth=speed, pad_truth_t=t)
    assert s.false_alarms_per_pad == {"a": 0, "b": 2, "c": 1}
    # The grasp-level score is unchanged by the per-pad arguments.
    plain = score_trial(dt, grasp, t, (speed > 1e-3).any(axis=1), t_start=T_START)
    assert plain.false_alarms_per_pad is None
    assert (plain.events, plain.detected, plain.false_alarms) == (s.events, s.detected, s.false_alarms)
    # Per-pad labels on the decision stamps (bool) give the same counts.
    labels = np.zeros((dt.size, 3), bool)
    labels[(dt >= 1.0) & (dt < 1.2), 0] = True
    s2 = score_trial(dt, grasp, t, (speed > 1e-3).any(axis=1), t_start=T_START, pad_probability=prob,
                     on_threshold=0.6, pad_names=names, pad_truth=labels)
    assert s2.false_alarms_per_pad == s.false_alarms_per_pad
    rep = aggregate([s, s2], "x")
    assert rep["false_alarms_per_pad"] == {"a": 0, "b": 4, "c": 2}
    assert "false_alarms_per_pad" not in aggregate([plain], "x")
    with pytest.raises(ValueError, match="on_threshold"):
        score_trial(dt, grasp, t, (speed > 1e-3).any(axis=1), pad_probability=prob, pad_truth=labels)
    with pytest.raises(ValueError, match="pad_truth must have shape"):
        score_trial(dt, grasp, t, (speed > 1e-3).any(axis=1), pad_probability=prob, on_threshold=0.6,
                    pad_truth=labels[:, :2])


def _setting(recall, fa_no_slip, on_fraction, onset_p95=5.0, name=""):
    return {"params": {"name": name}, "report": {
        "recall": recall, "false_alarms_per_min": 0.0, "false_alarms_per_min_no_slip_trials": fa_no_slip,
        "flag_on_no_slip_fraction": on_fraction, "onset_delay_ms": {"p95": onset_p95}, "offset_delay_ms": {"median": 1.0}}}


def test_tuning_never_picks_a_setting_whose_flag_stays_on_without_slip():
    """The tuning rule (train.pick_setting): a setting with full recall but its flag on 30 %
    of the no-slip time (a stuck flag matches every event) loses to a quiet one."""
    from rsc_slip_detector.train import pick_setting

    stuck = _setting(1.0, 0.0, 0.30, onset_p95=-500.0, name="stuck")
    storm = _setting(1.0, 12.0, 0.001, name="storm")
    quiet = _setting(0.95, 0.5, 0.001, onset_p95=9.0, name="quiet")
    best = _setting(0.995, 0.2, 0.002, onset_p95=12.0, name="best")
    assert pick_setting([stuck, storm, quiet, best])["params"]["name"] == "best"
    assert pick_setting([stuck, storm, quiet])["params"]["name"] == "quiet"
    # Nothing quiet: fewest false alarms first, then the least flag-on time.
    assert pick_setting([stuck, storm])["params"]["name"] == "stuck"
    assert pick_setting([_setting(1.0, 3.0, 0.2, name="a"), _setting(1.0, 3.0, 0.05, name="b")])["params"]["name"] == "b"


def test_the_tuning_rule_keeps_to_the_false_alarm_budget_it_is_given():
    """``budget``: the most false alarms a minute of no-slip trials a setting may give; the
    flag-on limit stays. A budget of 5 takes the better recall at 3 a minute, the default (1)
    does not; a setting over budget is never taken while one within it exists."""
    from rsc_slip_detector.train import FALSE_ALARM_BUDGET_PER_MIN, pick_setting

    strict = _setting(0.60, 0.8, 0.001, name="strict")
    loose = _setting(0.85, 3.0, 0.002, name="loose")
    stuck = _setting(0.99, 2.0, 0.30, name="stuck")
    over = _setting(0.95, 6.0, 0.003, name="over")
    grid = [strict, loose, stuck, over]
    assert FALSE_ALARM_BUDGET_PER_MIN == 1.0
    assert pick_setting(grid)["params"]["name"] == "strict"
    assert pick_setting(grid, budget=5.0)["params"]["name"] == "loose"
    assert pick_setting(grid, budget=10.0)["params"]["name"] == "over"
    assert pick_setting(grid, budget=0.5)["params"]["name"] == "strict", "nothing within: fewest false alarms"
    for bad in (0.0, -1.0, float("nan"), float("inf")):
        with pytest.raises(ValueError, match=r"false-alarm budget must be a finite number of false alarms per minute > 0"):
            pick_setting(grid, budget=bad)


def test_event_travel_is_kept_per_event_and_binned():
    from rsc_slip_detector.factors import per_event_travel

    t = np.arange(0.0, 2.0, 0.001)
    speed = np.zeros_like(t)
    speed[(t >= 0.5) & (t < 0.51)] = 0.002  # 2 mm/s for 10 ms: 20 um
    speed[(t >= 1.0) & (t < 1.5)] = 0.01  # 10 mm/s for 0.5 s: 5 mm
    slipping = speed > 0.001
    dec_t = np.arange(0.0, 2.0, 0.0016)
    flag = (dec_t >= 1.004) & (dec_t < 1.6)  # the long slip flagged 4 ms late, the short one missed
    s = score_trial(dec_t, flag, t, slipping, t_start=0.2, truth_speed=speed)
    assert s.events == 2 and s.detected == 1
    np.testing.assert_allclose(s.event_travel, [18e-6, 4.99e-3], rtol=0.02)  # trapezoid over the slipping samples
    assert s.event_onset_delay[0] is None and abs(s.event_onset_delay[1] - 0.0048) < 1e-9  # missed, detected

    bins = per_event_travel([s, s])
    assert bins["0.01-0.05 mm"] == {"events": 2, "recall": 0.0, "onset_median_ms": None, "onset_p95_ms": None}
    assert bins[">= 1 mm"]["events"] == 2 and bins[">= 1 mm"]["recall"] == 1.0
    assert abs(bins[">= 1 mm"]["onset_median_ms"] - 4.8) < 1e-6
    assert set(bins) == {"0.01-0.05 mm", ">= 1 mm"}


def test_truth_speed_of_the_wrong_shape_is_refused():
    t = np.arange(0.0, 1.0, 0.001)
    with pytest.raises(ValueError, match="truth_speed"):
        score_trial(t, np.zeros_like(t, bool), t, np.zeros_like(t, bool), truth_speed=np.zeros(3))


def test_the_false_alarm_rate_of_no_slip_trials_carries_its_minutes_and_an_exact_upper_bound():
    """A rate from a minute of data is no evidence for a budget of 1 a minute: the report
    gives the no-slip minutes, the count and the 95 % (Poisson) upper bound beside it."""
    from rsc_slip_detector.metrics import rate_upper_bound

    assert rate_upper_bound(0, 1.5) == pytest.approx(-np.log(0.05) / 1.5)  # exact for 0 events: 2.0 a minute
    assert rate_upper_bound(3, 10.0) == pytest.approx(0.7754, abs=1e-3)  # chi2(0.95, 8) / 2 / 10
    assert rate_upper_bound(10, 10.0) > 1.0 > rate_upper_bound(0, 3.1)
    assert rate_upper_bound(0, 0.0) is None
    dt, t = grid()
    quiet = score_trial(dt, np.zeros_like(dt, bool), t, np.zeros_like(t, bool), "gen:x", t_start=T_START)
    alarm = (dt > 1.0) & (dt < 1.02)
    noisy = score_trial(dt, alarm, t, np.zeros_like(t, bool), "gen:x", t_start=T_START)
    truth = (t > 1.0) & (t < 1.3)
    slipping = score_trial(dt, (dt > 1.005) & (dt < 1.3), t, truth, "gen:x", t_start=T_START)
    rep = aggregate([quiet, noisy, slipping], "x")
    minutes = (quiet.duration + noisy.duration) / 60.0
    assert rep["no_slip_trials"] == 2 and rep["no_slip_trials_false_alarms"] == 1
    assert rep["no_slip_trials_minutes"] == pytest.approx(minutes)
    assert rep["false_alarms_per_min_no_slip_trials"] == pytest.approx(1 / minutes)
    assert rep["false_alarms_per_min_no_slip_trials_upper95"] == pytest.approx(rate_upper_bound(1, minutes))
    assert rep["false_alarms_per_min_no_slip_trials_upper95"] > 50.0  # one alarm in 3.6 s bounds nothing
    none = aggregate([slipping], "x")
    assert none["no_slip_trials"] == 0 and none["false_alarms_per_min_no_slip_trials"] is None
    assert none["false_alarms_per_min_no_slip_trials_upper95"] is None


def test_per_factor_groups_a_count_factor_per_value_and_every_trial_once():
    """Knocks (0-3, mostly 0) were one tertile group "0..3" of every trial: the report could
    not tell trials with knocks from those without."""
    from rsc_slip_detector.factors import _groups

    knocks = [0] * 70 + [1] * 20 + [2] * 7 + [3] * 3
    groups = dict(_groups(knocks))
    assert sorted(groups) == ["0", "1", "2", "3"]
    assert [len(groups[k]) for k in ("0", "1", "2", "3")] == [70, 20, 7, 3]
    rng = np.random.default_rng(0)
    grip = list(rng.uniform(2.0, 12.0, 90))
    tertiles = _groups(grip)
    assert len(tertiles) == 3 and all(25 <= len(m) <= 35 for _, m in tertiles)
    assert sorted(k for _, m in tertiles for k in m) == list(range(90)), "every trial in exactly one group"
    assert [lab for lab, _ in _groups(["quad_box", "tri", None, "tri"])] == ["quad_box", "tri"]
