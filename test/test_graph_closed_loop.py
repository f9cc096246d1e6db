"""The whole RSC graph, one process per node, closed loop against the lockstep simulator.

Each test runs a real trial: sim_bridge, pze_stream, slip_detector, contact_estimator,
grasp_model and internal_force_controller as separate processes over DDS, observed by a
probe node, then stopped with SIGINT and their exit codes checked.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from rsc_bringup.experiment import run_trial_graph
from rsc_description import default_hand

SCENARIO = "tri_asym_10N"


@pytest.fixture(scope="module")
def integrated(tmp_path_factory):
    return run_trial_graph(SCENARIO, 0, "integrated", tmp_path_factory.mktemp("integrated"))


@pytest.fixture(scope="module")
def uniform(tmp_path_factory):
    return run_trial_graph(SCENARIO, 0, "uniform", tmp_path_factory.mktemp("uniform"))


def test_graph_detects_and_arrests_slip_within_torque_limits(integrated):
    m = integrated.metrics
    assert all(code == 0 for code in integrated.exit_codes.values()), integrated.exit_codes
    assert math.isfinite(m["truth_onset_s"]), "the bench never made the object slip: nothing was tested"
    assert math.isfinite(m["onset_delay_ms"]), "the slip was not detected"
    assert m["arrested"], f"slip not arrested: {m}"
    assert integrated.trace.react_applied_t is not None, "the controller never reacted"
    assert m["max_torque_violation_Nm"] == 0.0
    # The probe saw the whole trial, from the first physics step (wait_for_observer).
    t = integrated.trace.t
    assert t[0] <= 0.0011 and np.all(np.diff(t) > 0) and np.allclose(np.diff(t), 0.001)
    # Every command stayed inside the actuator box, joint by joint.
    lo, hi = default_hand().torque_limits()
    cmds = np.asarray(integrated.collector.cmd_effort)
    assert cmds.shape[0] > 100 and cmds.shape[1] == lo.size
    assert np.all(cmds >= lo) and np.all(cmds <= hi)


def test_internal_force_disturbs_the_object_clearly_less_than_uniform(integrated, uniform):
    mi, mu = integrated.metrics, uniform.metrics
    assert all(code == 0 for code in uniform.exit_codes.values()), uniform.exit_codes
    assert integrated.trace.react_applied_t is not None and uniform.trace.react_applied_t is not None
    # The uniform squeeze pushes the object sideways and turns it; the internal forces do not.
    assert mi["induced_off_axis_mm"] < 0.5 * mu["induced_off_axis_mm"], (mi, mu)
    assert mi["induced_rotation_deg"] < 0.5 * mu["induced_rotation_deg"], (mi, mu)


def test_killing_the_detector_falls_back_to_tau_base(tmp_path):
    kill_at = 1.3  # [s] sim time, after the reaction to the traction step
    r = run_trial_graph(SCENARIO, 0, "integrated", tmp_path, kill=("slip_detector", kill_at))
    others = {n: c for n, c in r.exit_codes.items() if n != "slip_detector"}
    assert all(c == 0 for c in others.values()), others
    assert r.metrics["max_torque_violation_Nm"] == 0.0
    c = r.collector
    timeout = 0.05  # the controller's default watchdog_timeout [s]
    # The controller's status says why, within the timeout (+ one watchdog period + transport).
    trips = [t for t, w in zip(c.status_t, c.status_watchdog, strict=True) if w and t >= kill_at]
    assert trips, "the watchdog never tripped after the detector died"
    # After the timeout every command is tau_base itself: it carries the stamp of the
    # tau_base it answers (no fresh slip state left to stamp it with) and its efforts.
    base = {round(t, 6): e for t, e in zip(c.base_t, c.base_effort, strict=True)}
    assert len(c.cmd_t) == len(c.cmd_effort), "some torque commands were malformed"
    late = [(t, e) for t, e in zip(c.cmd_t, c.cmd_effort, strict=True) if t >= kill_at + timeout + 0.02]
    assert len(late) > 50, "too few commands after the watchdog timeout"
    matched = [(t, e, base[round(t, 6)]) for t, e in late if round(t, 6) in base]
    # The probe may miss a few tau_base messages under load, never most of them.
    assert len(matched) >= 0.9 * len(late), f"only {len(matched)} of {len(late)} commands answer a seen tau_base"
    for t, e, b in matched:
        np.testing.assert_array_equal(e, b, err_msg=f"command at {t:.4f} s is not tau_base")
