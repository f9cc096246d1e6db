"""Trial metrics follow DESIGN.md's definitions on constructed traces."""

from __future__ import annotations

import math

import numpy as np
import pytest
from rsc_experiments.metrics import TrialTrace, set_trial_context, summarize, trial_metrics


def _trace(onset=0.5, stop=0.8, speed=0.02, react=0.52, det=(0.505, 0.82), dt=0.001, T=1.5):
    t = np.arange(0.0, T, dt)
    v = np.where((t >= onset) & (t < stop), speed, 0.0)
    disp = np.cumsum(v) * dt
    slip_t = np.arange(0.0, T, 0.002)
    flag = (slip_t >= det[0]) & (slip_t < det[1])
    return TrialTrace(
        t=t, slipping=v > 1e-3, displacement=disp, axial_speed=v, off_axis=np.zeros_like(t),
        rotation_deg=np.where(t > react, 0.5, 0.0), normal_forces=np.full((t.size, 3), 8.0),
        traction=np.zeros_like(t), slip_t=slip_t, slip_flag=flag, react_t=react, react_applied_t=react,
    )


def test_delays_travel_and_arrest():
    m = trial_metrics(_trace())
    assert m["onset_delay_ms"] == pytest.approx(6.0, abs=1.01)
    assert m["offset_delay_ms"] == pytest.approx(21.0, abs=2.01)
    assert m["arrested"] is True
    assert m["time_to_arrest_ms"] == pytest.approx(300.0, abs=1.5)
    assert m["travel_mm"] == pytest.approx(6.0, abs=0.05)
    assert m["reaction_latency_ms"] == pytest.approx(20.0, abs=1e-6)
    assert m["displacement_during_reaction_mm"] == pytest.approx(5.6, abs=0.05)
    assert m["induced_rotation_deg"] == pytest.approx(0.5)
    assert math.isnan(m["induced_net_force_N"])  # no force data in this trace
    assert m["false_alarms"] == 0


def test_reslips_after_the_arrest_are_counted_with_their_travel():
    tr = _trace()
    assert trial_metrics(tr)["reslip_events"] == 0
    assert trial_metrics(tr)["travel_after_arrest_mm"] == pytest.approx(0.0, abs=1e-9)
    # Held from 0.8 s, then the object slips again twice, 10 ms at 5 mm/s each (0.05 mm).
    v = tr.axial_speed.copy()
    for a in (1.0, 1.25):
        v[(tr.t >= a) & (tr.t < a + 0.01)] = 0.005
    tr.axial_speed, tr.slipping, tr.displacement = v, v > 1e-3, np.cumsum(v) * 0.001
    m = trial_metrics(tr)
    assert m["reslip_events"] == 2
    assert m["travel_mm"] == pytest.approx(6.0, abs=0.05)  # the first event's travel, unchanged
    assert m["travel_after_arrest_mm"] == pytest.approx(0.1, abs=0.011)
    # No slip at all: nothing to count, no travel defined.
    quiet = _trace(speed=0.0, det=(5.0, 5.0))
    m = trial_metrics(quiet)
    assert m["reslip_events"] == 0 and math.isnan(m["travel_after_arrest_mm"])


def test_induced_net_force_is_measured_from_the_reaction_on():
    tr = _trace()
    f = np.zeros((tr.t.size, 3))
    f[tr.t > 0.6, 0] = 2.0  # a sideways push that starts after the reaction
    f[tr.t < 0.3, 1] = 5.0  # an earlier disturbance that must not count
    tr.net_force_perp = f
    assert trial_metrics(tr)["induced_net_force_N"] == pytest.approx(2.0)


def test_never_arrested_and_false_alarm():
    tr = _trace(stop=10.0, det=(0.2, 0.25))
    m = trial_metrics(tr)
    assert m["arrested"] is False and math.isnan(m["time_to_arrest_ms"])
    assert m["false_alarms"] == 1


def test_summarize_ignores_nan():
    s = summarize([1.0, 2.0, float("nan"), 3.0])
    assert s["median"] == 2.0 and s["n"] == 3
    assert math.isnan(summarize([])["median"])


def test_reaction_is_the_growth_that_answers_the_onset() -> None:
    from rsc_experiments.metrics import reaction_index

    t = np.arange(0.0, 2.0, 0.002)
    alpha = np.zeros_like(t)
    alpha[(t >= 0.3) & (t < 0.32)] = np.linspace(0.2, 4.0, 10)  # an unrelated false alarm ...
    alpha[(t >= 0.32) & (t < 0.5)] = 4.0  # ... held, then it decays
    alpha[(t >= 0.5) & (t < 0.6)] = np.linspace(4.0, 0.1, 50)
    grow = (t >= 1.02) & (t < 1.1)
    alpha[grow] = np.linspace(0.5, 8.0, grow.sum())  # the reaction to the slip at 1.0 s
    active = alpha > 0
    i = reaction_index(t, alpha, active, 1.0)
    assert t[i] == pytest.approx(1.02)
    # An incipient-slip detection 20 ms before the truth onset is the reaction (negative latency).
    assert t[reaction_index(t, alpha, active, 1.04)] == pytest.approx(1.02)
    # No onset, or no growth after it: no reaction.
    assert reaction_index(t, alpha, active, None) is None
    assert reaction_index(t, alpha, active, 1.5) is None
    # Growth without a torque increment (alpha capped at 0 by the margin) is not a reaction.
    assert reaction_index(t, alpha, np.zeros_like(active), 1.0) is None


# -- grip failures: a flag stuck on squeezes the object and is not an arrest -------------------------


def _grip_trace(slip: bool, alpha_stuck: bool, T=2.0, dt=0.001, nominal=20.0, limit=40.0, cap=None):
    """A 3-pad trial: the grasp closes by 0.25 s, the fixture releases at 0.3 s, an optional
    slip 1.0-1.1 s. The controller's alpha either answers the slip only (normal) or grows
    to its limit right after t_start and stays there (a slip flag stuck on); the pads'
    normal force follows the nominal grip plus alpha."""
    t = np.arange(0.0, T, dt)
    v = np.where(slip & (t >= 1.0) & (t < 1.1), 0.02, 0.0)
    at = np.arange(0.0, T, 0.002)
    if alpha_stuck:
        alpha = np.clip((at - 0.2) * 200.0, 0.0, limit if cap is None else cap)
        slip_flag = at >= 0.0
    else:
        alpha = np.where(slip & (at >= 1.005) & (at < 1.3), np.clip((at - 1.005) * 200.0, 0.0, 15.0), 0.0)
        slip_flag = (at >= 1.005) & (at < 1.12) if slip else np.zeros_like(at, bool)
    grip = np.clip(t / 0.25, 0.0, 1.0) * nominal + np.interp(t, at, alpha)
    return TrialTrace(
        t=t, slipping=v > 1e-3, displacement=np.cumsum(v) * dt, axial_speed=v, off_axis=np.zeros_like(t),
        rotation_deg=np.zeros_like(t), normal_forces=np.outer(grip, [0.25, 0.5, 0.25]),
        traction=np.zeros_like(t), slip_t=at, slip_flag=slip_flag, react_t=1.01 if slip else None,
        react_applied_t=1.01 if slip else None, alpha_t=at, alpha=alpha, alpha_limit=limit,
        target_grip=nominal,
    )


@pytest.mark.parametrize("slip", [True, False])
def test_a_normal_trial_keeps_the_nominal_grip_and_is_arrested(slip):
    m = trial_metrics(_grip_trace(slip=slip, alpha_stuck=False))
    assert m["nominal_grip_N"] == pytest.approx(20.0)
    assert m["peak_normal_force_N"] == pytest.approx(35.0 if slip else 20.0, abs=0.5)
    assert m["peak_pad_normal_force_N"] == pytest.approx((35.0 if slip else 20.0) / 2, abs=0.3)
    assert m["over_squeeze"] == pytest.approx(1.75 if slip else 1.0, abs=0.03)  # a slip may be answered hard
    assert m["alpha_at_limit_without_slip"] is False
    assert m["arrested"] is True and m["motion_stopped"] is True and m["failure_reason"] == ""
    assert m["stuck_from_start"] is False


@pytest.mark.parametrize("slip", [True, False])
def test_alpha_stuck_at_its_limit_is_a_failure_not_an_arrest(slip):
    m = trial_metrics(_grip_trace(slip=slip, alpha_stuck=True))
    # alpha was not 0 at the release: the measured grip there is inflated, the scenario's is used
    assert m["nominal_grip_N"] == pytest.approx(20.0) and m["nominal_grip_source"] == "scenario"
    assert m["peak_normal_force_N"] == pytest.approx(60.0, abs=0.5)
    assert m["over_squeeze"] == pytest.approx(3.0, abs=0.05)
    assert m["alpha_at_limit_without_slip"] is True
    assert m["motion_stopped"] is True  # the object does not move ...
    assert m["arrested"] is False  # ... but that is no arrest
    assert "alpha_at_limit_without_slip" in m["failure_reason"]
    assert ("over_squeeze" in m["failure_reason"]) is (not slip)  # over-squeeze fails only trials without slip
    assert m["stuck_from_start"] is True and m["flag_on_no_slip_fraction"] > 0.9


def test_over_squeeze_without_slip_fails_on_its_own():
    tr = _grip_trace(slip=False, alpha_stuck=True, cap=16.0)  # alpha below its limit, 36 N: 1.8 x nominal
    m = trial_metrics(tr)
    assert m["alpha_at_limit_without_slip"] is False
    assert m["over_squeeze"] == pytest.approx(1.8, abs=0.05)
    assert m["arrested"] is False and m["failure_reason"] == "over_squeeze"


def test_alpha_held_after_a_real_slip_and_the_prototype_step_are_not_failures():
    tr = _grip_trace(slip=True, alpha_stuck=False)
    at = tr.alpha_t
    # The slip drives alpha to its limit; the controller holds it 0.2 s after the flag
    # falls (1.12 s), then it decays: no failure.
    tr.alpha = np.where((at >= 1.005) & (at < 1.32), 40.0, np.where((at >= 1.32) & (at < 1.5), 20.0, 0.0))
    assert trial_metrics(tr)["alpha_at_limit_without_slip"] is False
    # Held at the limit to the end: the flag is stuck after the slip.
    tr.alpha = np.where(at >= 1.005, 40.0, 0.0)
    assert trial_metrics(tr)["alpha_at_limit_without_slip"] is True
    # ... unless the controller is the prototype, whose steps are held by design.
    set_trial_context(tr, controller={"single_step": True, "alpha_limit": 40.0})
    assert trial_metrics(tr)["alpha_at_limit_without_slip"] is False
    # A trace without controller cycles (controlled trials, oracle): measured nominal, no alpha verdict.
    m = trial_metrics(_trace())
    assert m["nominal_grip_N"] == pytest.approx(24.0) and m["nominal_grip_source"] == "measured"
    assert m["alpha_at_limit_without_slip"] is False and m["arrested"] is True


def test_trial_context_reads_the_scenario_and_the_controller_parameters():
    tr = set_trial_context(_trace(), [0.0, 0.1], [0.0, 1.0], {"alpha_limit": 25.0, "hold_time": 0.5},
                           "tri_asym_10N", 0)
    assert tr.alpha_limit == 25.0 and tr.alpha_hold == 0.5
    assert tr.release_t == pytest.approx(0.3) and tr.target_grip == pytest.approx(20.0)
    assert list(tr.alpha) == [0.0, 1.0]


def test_the_simulators_truth_and_the_scoring_share_the_slip_definition():
    """DESIGN.md: a pad slips above 1 mm/s. The simulator labels its ground truth with its
    own constant (it cannot import the detector); the scoring, the trials' labels and the
    experiment metrics use rsc_slip_detector.metrics.SLIP_SPEED."""
    from rsc_experiments import metrics
    from rsc_sim_bridge.ground_truth import SLIP_SPEED_THRESHOLD
    from rsc_slip_detector import trials
    from rsc_slip_detector.metrics import SLIP_SPEED

    assert SLIP_SPEED == SLIP_SPEED_THRESHOLD == 1e-3
    assert trials.SLIP_SPEED is SLIP_SPEED and metrics.SLIP_SPEED is SLIP_SPEED
