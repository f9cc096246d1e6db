"""Closed-loop experiments: trials of the whole graph against the simulator, and reports.

A closed-loop trial starts the ``closed_loop`` graph (one process per node, resolved as
``ros2 run`` does) with the scenario, seed and controller configuration of the trial,
watches it from a probe node (:class:`GraphCollector`), waits for the simulator to end
the scenario, stops every node and checks the exit codes, and scores the trial with
:func:`rsc_bringup.metrics.trial_metrics`.

Configurations (the issue's and the paper's):

- ``integrated``: this graph, progressive internal-force regulation.
- ``uniform``: the same graph, the parallel-jaw baseline (equal closing torque).
- ``off``: no reaction (tau_base only).
- ``prototype``: the paper's deployment: slip states reach the controller in 300 ms chunks
  100 ms after each chunk closes (100-400 ms late), one high-magnitude internal-force step
  per slip event.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from rsc_bringup.collector import GraphCollector
from rsc_bringup.graph import GraphSpec, NodeSpec, load_graph
from rsc_bringup.metrics import TrialTrace, summarize, trial_metrics
from rsc_bringup.runner import GraphRunner

ONLINE_SCENARIOS = ("sym2_intermediate_20N", "distal2_2to6N", "tri_asym_10N")
CONFIGS: dict[str, dict[str, Any]] = {
    "integrated": {"mode": "internal_force"},
    "uniform": {"mode": "uniform"},
    "off": {"mode": "off"},
    "prototype": {"mode": "internal_force", "prototype": True},
}
#: Prototype emulation (paper, "Implementation and latencies").
PROTOTYPE_CHUNK = 0.3  # [s] recording chunk
PROTOTYPE_TRANSMISSION = 0.1  # [s]
PROTOTYPE_STEP = 12.0  # [N] the single high-magnitude internal-force step


@dataclass
class TrialResult:
    scenario: str
    seed: int
    config: str
    metrics: dict[str, Any]
    trace: TrialTrace
    series: dict[str, np.ndarray]
    hops_ms: dict[str, list[float]]
    compute_ms: dict[str, list[float]]
    exit_codes: dict[str, int]
    wall_s: float
    bag: Path | None = None
    collector: Any = None  # the raw observations (rsc_bringup.collector.Collected)


def trial_graph(scenario: str, seed: int, config: str, record: Path | None = None,
                overrides: list[str] | None = None) -> GraphSpec:
    """The closed-loop graph of one trial."""
    if config not in CONFIGS:
        raise ValueError(f"unknown configuration {config!r}; choose from {sorted(CONFIGS)}")
    cfg = CONFIGS[config]
    g = load_graph("closed_loop").with_overrides(
        [f"sim_bridge.scenario={scenario}", f"sim_bridge.seed={seed}", f"internal_force_controller.mode={cfg['mode']}",
         # the probe (and the recorder) must see the trial from t = 0
         "sim_bridge.wait_for_observer=true"]
    )
    ctrl = g.node("internal_force_controller")
    if cfg.get("prototype"):
        ctrl.parameters.update({"single_step": True, "step_size": PROTOTYPE_STEP,
                                # bursts arrive up to 400 ms apart: not a stale input
                                "watchdog_timeout": PROTOTYPE_CHUNK + PROTOTYPE_TRANSMISSION + 0.2})
        ctrl.remappings["slip/state"] = "slip/state_delayed"
        # Commands answer slip states up to 400 ms old (their sensor stamps): the lockstep
        # bridge must count them for its sync, or it would wait for answers that cannot come.
        g.node("sim_bridge").parameters["sync_slack"] = PROTOTYPE_CHUNK + PROTOTYPE_TRANSMISSION + 0.1
        g.nodes.append(NodeSpec("rsc_bringup", "latency_emulator", "latency_emulator",
                                parameters={"chunk_period": PROTOTYPE_CHUNK, "transmission_delay": PROTOTYPE_TRANSMISSION}))
    if record is not None:
        # Log times on the wall clock, as `ros2 bag record` does by default: sim time is 0
        # until the first /clock, which would reorder the bag's first messages.
        g.nodes.append(NodeSpec("rsc_bringup", "recorder", "recorder",
                                parameters={"output": str(record), "use_sim_time": False}))
    if overrides:
        g = g.with_overrides(overrides)
    return g


def run_trial_graph(scenario: str, seed: int, config: str, work_dir: Path, record: Path | None = None,
                    overrides: list[str] | None = None, timeout: float = 600.0,
                    kill: tuple[str, float] | None = None) -> TrialResult:
    """Run one closed-loop trial as separate processes; see the module docstring.

    ``kill = (node, sim_time)`` SIGKILLs that node once the simulation passes sim_time
    (fault injection); its exit code is then not required to be 0.
    """
    g = trial_graph(scenario, seed, config, record, overrides)
    t0 = time.monotonic()
    runner = GraphRunner(g, work_dir, isolate=True)
    killed: tuple[str, ...] = ()
    try:
        # The collector subscribes before any node starts: no ground truth is missed.
        col = runner.start(before_launch=GraphCollector)
        runner.wait_connected(120.0)
        if record is not None:
            from rsc_bringup.recorder_node import GRAPH_TOPICS

            runner.wait_subscribed("recorder", [t for t, _, _ in GRAPH_TOPICS])
        if kill is not None:
            runner.run(until=lambda: bool(col.c.bench_t) and col.c.bench_t[-1] >= kill[1], timeout=timeout)
            runner.kill(kill[0])
            killed = (kill[0],)
        runner.run(timeout=timeout)
        # Let the last messages in flight arrive.
        runner.run(timeout=0.3)
    finally:
        runner.stop()
    runner.check_exit_codes(killed=killed)
    tr = col.trace(time_step=float(g.node("sim_bridge").parameters.get("time_step", 0.001)))
    return TrialResult(scenario, seed, config, trial_metrics(tr), tr, col.series(), col.hop_timing_ms(),
                       col.compute_ms(), runner.exit_codes, time.monotonic() - t0, record, col.c)


KEYS = ("travel_mm", "time_to_arrest_ms", "reaction_latency_ms", "displacement_during_reaction_mm",
        "reaction_to_stop_ms", "induced_rotation_deg", "induced_off_axis_mm", "induced_net_force_N", "peak_normal_force_N",
        "onset_delay_ms", "offset_delay_ms", "false_alarms")


def summarize_config(results: list[TrialResult]) -> dict[str, Any]:
    out: dict[str, Any] = {k: summarize([r.metrics[k] for r in results]) for k in KEYS}
    out["arrested"] = float(np.mean([bool(r.metrics["arrested"]) for r in results])) if results else float("nan")
    out["max_torque_violation_Nm"] = max((r.metrics["max_torque_violation_Nm"] for r in results), default=0.0)
    hops: dict[str, list[float]] = {}
    comp: dict[str, list[float]] = {}
    for r in results:
        for k, v in r.hops_ms.items():
            hops.setdefault(k, []).extend(v)
        for k, v in r.compute_ms.items():
            comp.setdefault(k, []).extend(v)
    out["hop_wall_ms"] = {k: summarize(v) for k, v in hops.items()}
    out["compute_ms"] = {k: summarize(v) for k, v in comp.items()}
    out["wall_s_per_trial"] = summarize([r.wall_s for r in results])
    out["trials"] = [{"seed": r.seed, **{k: r.metrics[k] for k in (*KEYS, "arrested", "max_torque_violation_Nm")}}
                     for r in results]
    return out


def run_online(scenario: str, configs: list[str], seeds: list[int], work_dir: Path,
               progress: bool = True) -> tuple[dict[str, Any], dict[str, list[TrialResult]]]:
    """Every (configuration, seed) trial of an online scenario; JSON-ready summary."""
    from tqdm import tqdm

    results: dict[str, list[TrialResult]] = {c: [] for c in configs}
    jobs = [(c, s) for c in configs for s in seeds]
    for c, s in tqdm(jobs, desc=scenario, unit="trial", disable=not progress):
        results[c].append(run_trial_graph(scenario, s, c, work_dir / f"{c}_{s}"))
    return online_summary(scenario, seeds, results, "graph: one process per node, lockstep simulation"), results


def online_summary(scenario: str, seeds: list[int], results: dict[str, list[Any]], mode: str) -> dict[str, Any]:
    """JSON-ready summary of an online scenario's trials per configuration (graph or oracle)."""
    summary: dict[str, Any] = {
        "experiment": scenario,
        "mode": mode,
        "seeds": seeds,
        "configurations": {c: summarize_config(r) for c, r in results.items()},
    }
    if "integrated" in results and "uniform" in results:
        ind_i = summary["configurations"]["integrated"]["induced_off_axis_mm"]["median"]
        ind_u = summary["configurations"]["uniform"]["induced_off_axis_mm"]["median"]
        rot_i = summary["configurations"]["integrated"]["induced_rotation_deg"]["median"]
        rot_u = summary["configurations"]["uniform"]["induced_rotation_deg"]["median"]
        summary["induced_motion_ratio_integrated_vs_uniform"] = {
            "off_axis": ind_i / ind_u if ind_u else float("nan"),
            "rotation": rot_i / rot_u if rot_u else float("nan"),
        }
    return summary


def run_online_oracle(scenario: str, configs: list[str], seeds: list[int],
                      progress: bool = True) -> tuple[dict[str, Any], dict[str, list[Any]]]:
    """The same trials in the oracle loop (:mod:`rsc_bringup.core_loop`)."""
    from tqdm import tqdm

    from rsc_bringup.core_loop import ORACLE_CONFIGS, OracleConfig, run_oracle_trial

    bad = [c for c in configs if c not in ORACLE_CONFIGS]
    if bad:
        raise ValueError(f"the oracle loop runs {sorted(ORACLE_CONFIGS)}, not {bad} (the prototype's chunked "
                         "delivery is emulated in the graph only)")
    results: dict[str, list[Any]] = {c: [] for c in configs}
    for c, s in tqdm([(c, s) for c in configs for s in seeds], desc=f"{scenario} (oracle)", unit="trial",
                     disable=not progress):
        results[c].append(run_oracle_trial(scenario, s, OracleConfig(mode=ORACLE_CONFIGS[c])))
    cfg = OracleConfig()
    mode = (f"oracle: in-process cores, true contacts, true slip {cfg.detection_delay * 1e3:g} ms late, "
            f"control every {cfg.period * 1e3:g} ms")
    return online_summary(scenario, seeds, results, mode), results


def controlled_trials(seeds: list[int], detector: str = "gru", progress: bool = True) -> dict[str, Any]:
    """The paper's controlled trials: predefined traction and grip trajectories, detection
    offline on the recorded PzE (as in the paper), scored like the closed-loop trials.

    The grasp reaction time of each trial is its predefined one (t_step + delay).
    """
    from tqdm import tqdm

    from rsc_sim_bridge.scenarios import load_scenario
    from rsc_sim_bridge.sim import run_trial
    from rsc_slip_detector.evaluation import make_detector, run_detector
    from rsc_slip_detector.sim_trials import trial_from_record
    from rsc_slip_detector.trials import frame_dataset

    det = make_detector(detector)
    rows = []
    for seed in tqdm(seeds, desc="controlled_trials", unit="trial", disable=not progress):
        rec = run_trial("controlled_trials", seed=seed)
        fs = frame_dataset(trial_from_record(rec), det.feature_config)
        dec = run_detector(det, fs)
        axis = np.asarray(load_scenario("controlled_trials", seed).data["bench"]["axis"], float)
        axis /= np.linalg.norm(axis)
        pos = np.asarray(rec.object_position)
        rel = pos - pos[0]
        react = float(rec.variables["t_step"] + rec.variables["delay"])
        # Truth is scored from the traction step on (the grasp closes on a held object before).
        t = np.asarray(rec.t)
        slipping = np.asarray(rec.slipping, bool) & (t >= float(rec.variables["t_step"]) - 0.05)
        tr = TrialTrace(
            t=t, slipping=slipping, displacement=np.asarray(rec.displacement),
            axial_speed=np.asarray(rec.object_velocity) @ axis,
            off_axis=np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1),
            rotation_deg=np.zeros_like(t), normal_forces=np.asarray(rec.pad_normal_force),
            traction=np.asarray(rec.traction_force), slip_t=fs.stamp,
            slip_flag=np.array([d.slip for d in dec], bool), react_t=react, react_applied_t=react,
        )
        m = trial_metrics(tr)
        rows.append({"seed": seed, "variables": dict(rec.variables), **m})
    out: dict[str, Any] = {"experiment": "controlled_trials", "detector": detector, "seeds": seeds,
                           "mode": "simulator core, predefined trajectories, offline detection"}
    for k in ("onset_delay_ms", "offset_delay_ms", "reaction_to_stop_ms", "displacement_during_reaction_mm",
              "travel_mm", "false_alarms"):
        out[k] = summarize([r[k] for r in rows])
    out["recall"] = float(np.mean([np.isfinite(r["onset_delay_ms"]) for r in rows])) if rows else float("nan")
    out["trials"] = rows
    return out
