"""The whole RSC graph, one process per node, closed loop against the lockstep simulator.

Each test runs a real trial: sim_bridge, pze_stream, slip_detector, contact_estimator,
grasp_model and internal_force_controller as separate processes over DDS, observed by a
probe node, then stopped with SIGINT and their exit codes checked.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from rsc_experiments.experiment import run_trial_graph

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


def test_killing_the_detector_holds_the_grip_and_the_respawned_detector_rejoins(tmp_path):
    """kill -9 of the detector after the reaction: the controller's watchdog trips and says
    so, the reinforcement is held (the safe state: commands stay tau_base + increment, within
    the hand's limits), the runner respawns the detector and the loop comes back (a status
    with fresh inputs after the trip); the object stays held."""
    kill_at = 1.3  # [s] sim time, after the reaction to the traction step
    # A sync wait shorter than the detector's restart (>1 s: torch): the bridge must stop
    # waiting for the dead loop, so sim time goes on and the watchdog sees the death.
    # Open loop at x0.05 until the loop answers again (then lockstep resumes): the rest of the
    # trial, 1.7 s of sim time, may last 34 s of wall. The graph's 0.25 left 6.8 s, and x0.1
    # 17 s, which was not enough beside a busy loop on both cores: the respawn (torch import)
    # took 14 s there and the new process received nothing in the 3.7 s left. Idle, it takes ~6 s.
    r = run_trial_graph(SCENARIO, 0, "integrated", tmp_path, kill=("slip_detector", kill_at),
                        overrides=["sim_bridge.duration=3.0", "sim_bridge.sync_timeout=0.3",
                                   "sim_bridge.lost_real_time_factor=0.05"])
    others = {n: c for n, c in r.exit_codes.items() if n != "slip_detector"}
    assert all(c == 0 for c in others.values()), others
    assert r.metrics["max_torque_violation_Nm"] == 0.0
    c = r.collector
    st = np.asarray(c.status_t)
    wd = np.asarray(c.status_watchdog, bool)
    alpha = np.asarray(c.status_alpha)
    trips = np.flatnonzero(wd & (st >= kill_at))
    assert trips.size, "the watchdog never tripped after the detector died"
    before = alpha[(st < kill_at) & (st > kill_at - 0.01)]
    assert before.size and before.max() > 0.5, "no reinforcement at the kill: the test would prove nothing"
    # Held: the first stale statuses keep the alpha built before the kill (no drop to 0).
    held = alpha[trips[:20]]
    assert held.min() >= 0.9 * before.max(), f"reinforcement dropped at the trip: {held.min():.2f} N"
    # The stale commands are tau_base + that increment, not tau_base.
    base = {round(t, 6): e for t, e in zip(c.base_t, c.base_effort, strict=True)}
    t_trip = st[trips[0]]
    stale = [(t, e) for t, e in zip(c.cmd_t, c.cmd_effort, strict=True) if t_trip <= t <= t_trip + 0.2]
    matched = [(e, base[round(t, 6)]) for t, e in stale if round(t, 6) in base]
    assert matched, "no command during the stale period answers a seen tau_base"
    assert all(np.abs(e - b).max() > 1e-3 for e, b in matched), "a stale command fell back to tau_base"
    # Respawned and back: a status with fresh inputs after the trip, and no dropped object.
    assert "[rsc runner] slip_detector exited with code -9; respawning" in (tmp_path / "slip_detector.log").read_text()
    assert np.any(~wd & (st > t_trip)), "the loop never came back after the detector was respawned"
    tr = r.trace
    i = int(np.searchsorted(tr.t, kill_at))
    assert float(np.max(np.abs(tr.displacement[i:] - tr.displacement[i]))) < 2e-3
