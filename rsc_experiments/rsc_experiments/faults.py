"""Fault experiment: kill -9 one node of the closed loop mid-slip; does the object stay held?

Each trial runs the ``closed_loop`` graph (one process per node, the runner respawns a
dead node, ``respawn`` in the graph file) on a scenario with a slip, SIGKILLs one node once
the simulation passes ``kill_at`` (sim time), and scores:

- ``travel_mm``: object travel along the traction axis from the slip onset (ground truth)
  to the end of the trial: what a dropped object shows (tens of mm), not only the travel
  until the first arrest;
- ``travel_after_kill_mm``: travel from the kill to the end;
- ``max_torque_violation_Nm``: how far any torque command went beyond the hand's URDF
  limits (0 = every command within them);
- ``respawns``: how many times the runner restarted a node; ``rejoined_after_s``: sim
  time from the kill to the first controller status with fresh inputs (watchdog clear)
  after it, i.e. the whole loop back (NaN if it never came back);
- ``sync_timeouts`` / ``open_loop_s``: the lockstep bridge's waits that timed out and the
  sim time it then ran open loop at ``lost_real_time_factor`` (as a hand would).

The safe states that make this work are the controller's (stale inputs: the
reinforcement is held ``stale_hold``, then decays slowly) and the hand driver's (the
bridge: commands stop -> the last increment is held ``command_hold``, then released over
``command_release``).
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import numpy as np

from rsc_experiments.experiment import run_trial_graph

#: The nodes a fault is injected into (the simulator is the hand: not killed).
FAULT_NODES = ("pze_stream", "slip_detector", "contact_estimator", "grasp_model", "internal_force_controller")


def fault_figures(result: Any, kill_at: float | None) -> dict[str, Any]:
    """The figures of one fault trial (see the module docstring)."""
    tr = result.trace
    onset = result.metrics.get("truth_onset_s")
    disp = tr.displacement
    out: dict[str, Any] = {}
    if onset is not None and np.isfinite(onset):
        i0 = int(np.searchsorted(tr.t, onset))
        out["travel_mm"] = float(np.max(np.abs(disp[i0:] - disp[i0]))) * 1e3
    else:
        out["travel_mm"] = 0.0
    if kill_at is not None:
        ik = min(int(np.searchsorted(tr.t, kill_at)), len(tr.t) - 1)
        out["travel_after_kill_mm"] = float(np.max(np.abs(disp[ik:] - disp[ik]))) * 1e3
        col = result.collector
        st = np.asarray(col.status_t, float)
        wd = np.asarray(col.status_watchdog, bool)
        order = np.argsort(st, kind="stable")
        st, wd = st[order], wd[order]
        keep = st > kill_at
        st, wd = st[keep], wd[keep]
        # The loop is back at the first status (by stamp) with fresh inputs after the last
        # one with the watchdog active, or after the last gap of > 50 ms (a dead
        # controller publishes nothing); NaN if the watchdog is still active at the end.
        rejoined = float("nan")
        if st.size:
            gaps = np.flatnonzero(np.diff(np.concatenate([[kill_at], st])) > 0.05)
            last_bad = max(int(np.flatnonzero(wd)[-1]) if wd.any() else -1, int(gaps[-1]) - 1 if gaps.size else -1)
            if last_bad + 1 < st.size:
                rejoined = float(st[last_bad + 1] - kill_at) if last_bad >= 0 else 0.0
        out["rejoined_after_s"] = rejoined
    else:
        out["travel_after_kill_mm"] = float("nan")
        out["rejoined_after_s"] = float("nan")
    out["max_torque_violation_Nm"] = float(result.metrics["max_torque_violation_Nm"])
    out["peak_normal_force_N"] = float(result.metrics["peak_normal_force_N"])
    out["first_arrest_travel_mm"] = result.metrics.get("travel_mm")
    out.update(bridge_fault_figures(result))
    return out


def bridge_fault_figures(result: Any) -> dict[str, Any]:
    """Respawns (node logs) and the bridge's sync timeouts and open-loop time (its log)."""
    log_dir = Path(result.log_dir) if getattr(result, "log_dir", None) else None
    out: dict[str, Any] = {"respawns": {}, "sync_timeouts": None, "open_loop_s": None}
    if log_dir is None:
        return out
    for log in sorted(log_dir.glob("*.log")):
        n = log.read_text(errors="replace").count("[rsc runner]")
        if n:
            out["respawns"][log.stem] = n
    try:
        text = (log_dir / "sim_bridge.log").read_text(errors="replace")
    except OSError:
        return out
    m = re.search(r"(\d+) sync timeouts", text)
    if m:
        out["sync_timeouts"] = int(m[1])
    m = re.search(r"([0-9.]+) s open loop after sync timeouts", text)
    if m:
        out["open_loop_s"] = float(m[1])
    return out


def run_faults(work_dir: Path, nodes: tuple[str, ...] = FAULT_NODES, scenario: str = "tri_asym_10N", seed: int = 0,
               kill_at: float = 1.1, duration: float = 6.0, baseline: bool = True,
               overrides: list[str] | None = None, progress: bool = True) -> dict[str, Any]:
    """One trial per node in ``nodes`` (plus a no-fault baseline); JSON-ready summary."""
    unknown = [n for n in nodes if n not in FAULT_NODES]
    if unknown:
        raise ValueError(f"cannot inject a fault into {unknown}; choose from {list(FAULT_NODES)}")
    if not 0.0 < kill_at < duration:
        raise ValueError(f"kill_at must be within the trial (0, {duration}) s, got {kill_at}")
    over = [f"sim_bridge.duration={float(duration)}", *(overrides or [])]
    rows: dict[str, Any] = {}
    cases: list[str | None] = ([None] if baseline else []) + list(nodes)
    for node in cases:
        label = node or "no fault"
        if progress:
            print(f"[faults] {scenario} seed {seed}: {label}", flush=True)
        d = Path(work_dir) / (node or "baseline")
        res = run_trial_graph(scenario, seed, "integrated", d, overrides=over,
                              kill=(node, kill_at) if node else None)
        row = fault_figures(res, kill_at if node else None)
        row["wall_s"] = res.wall_s
        rows[label] = row
        if progress:
            print(f"[faults]   travel {row['travel_mm']:.2f} mm, after the kill {row['travel_after_kill_mm']:.2f} mm, "
                  f"rejoined after {row['rejoined_after_s']:.3f} s (sim), torque violation "
                  f"{row['max_torque_violation_Nm']:.3g} N m, respawns {row['respawns']}", flush=True)
    return {
        "scenario": scenario, "seed": seed, "kill_at_s": kill_at, "duration_s": duration,
        "clock": "lockstep until the fault; after a sync timeout the bridge runs open loop at "
                 "lost_real_time_factor (wall clock) until commands answer again",
        "target": "travel <= 2 mm and every command within the hand's limits, for every kill",
        "trials": rows,
        "met": all(r["travel_mm"] <= 2.0 and r["max_torque_violation_Nm"] <= 1e-9 for r in rows.values()),
    }
