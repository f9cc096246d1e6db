"""Lockstep is load-independent: a trial beside a busy loop on both cores gives the trial run idle.

Both runs are the whole graph as processes. What must hold (issue 11): nothing the loop
depends on is lost (no sync timeout, no pairing decided by a wait budget), and the object
follows the same trajectory. Not asserted: bit-for-bit equality (the runs agree to ~1e-9 m;
README "What falls short").
"""

from __future__ import annotations

import numpy as np
from rsc_experiments.experiment import run_trial_graph

from rsc_common.testing import cpu_hog

SCENARIO = "tri_asym_10N"


def _logs(work) -> str:
    return "\n".join(p.read_text(errors="replace") for p in work.glob("*.log"))


def test_a_lockstep_trial_beside_a_cpu_hog_follows_the_idle_trajectory(tmp_path):
    idle = run_trial_graph(SCENARIO, 0, "integrated", tmp_path / "idle")
    with cpu_hog():
        loaded = run_trial_graph(SCENARIO, 0, "integrated", tmp_path / "loaded")
    for r, work in ((idle, tmp_path / "idle"), (loaded, tmp_path / "loaded")):
        assert all(c == 0 for c in r.exit_codes.values()), r.exit_codes
        text = _logs(work)
        assert " 0 sync timeouts" in text, text[-3000:]
        assert "effort late" not in text and "without a grasp model stamped after it" not in text, text[-3000:]
        assert r.metrics["arrested"] and r.metrics["max_torque_violation_Nm"] == 0.0
    a, b = idle.collector, loaded.collector
    assert a.bench_t == b.bench_t and len(a.bench_t) == 2000  # every ground-truth step, both runs
    pos_a, pos_b = np.asarray(a.bench_pos), np.asarray(b.bench_pos)
    assert np.max(np.abs(pos_a - pos_b)) < 1e-6, np.max(np.abs(pos_a - pos_b))  # [m]
    assert abs(idle.metrics["travel_mm"] - loaded.metrics["travel_mm"]) < 1e-3
