"""Trial metrics follow DESIGN.md's definitions on constructed traces."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rsc_bringup.metrics import TrialTrace, summarize, trial_metrics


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
    from rsc_bringup.metrics import reaction_index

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
