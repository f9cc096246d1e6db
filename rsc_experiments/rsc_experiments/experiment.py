"""Closed-loop experiments: trials of the whole graph against the simulator, and reports.

A closed-loop trial starts the ``closed_loop`` graph (one process per node, resolved as
``ros2 run`` does) with the scenario, seed and controller configuration of the trial,
watches it from a probe node (:class:`GraphCollector`), waits for the simulator to end
the scenario, stops every node and checks the exit codes, and scores the trial with
:func:`rsc_experiments.metrics.trial_metrics`.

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

from rsc_bringup.graph import PZE_INPUTS, GraphSpec, NodeSpec, as_fused, as_streamed, load_graph
from rsc_bringup.launch_description import recorder_node
from rsc_bringup.runner import GraphError, GraphRunner
from rsc_experiments.collector import GraphCollector
from rsc_experiments.metrics import TrialTrace, set_trial_context, summarize, trial_metrics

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
    collector: Any = None  # the raw observations (rsc_experiments.collector.Collected)
    timing: dict[str, Any] | None = None  # clock, real-time factor, delivery, watchdog, wall latency
    log_dir: Path | None = None  # the node logs and the parameter file of the trial


TIME_MODES = ("lockstep", "realtime")


def time_overrides(time_mode: str, real_time_factor: float = 1.0) -> list[str]:
    """Graph overrides of a time mode: lockstep as configured, or the simulator on the wall clock."""
    if time_mode not in TIME_MODES:
        raise ValueError(f"time mode must be one of {TIME_MODES}, got {time_mode!r}")
    if not real_time_factor > 0:
        raise ValueError(f"real-time factor must be > 0, got {real_time_factor!r}")
    if time_mode == "lockstep":
        return []
    return ["sim_bridge.time_mode=realtime", "sim_bridge.sync_period=0.0",
            f"sim_bridge.real_time_factor={float(real_time_factor)}"]


#: The nodes' wall-clock budgets at their defaults (a test checks them against the nodes). In
#: a slow-motion realtime run (x F < 1) each is scaled by 1 / F, so that it spans the sensor
#: time it spans on a hand at x1: a 50 ms watchdog is five grasp-model periods at x1 but 1.25
#: at x0.25, where one late model tripped it; a 5 ms joint-state wait is five joint-state
#: periods at x1 but 1.25 at x0.25.
WALL_BUDGETS: dict[tuple[str, str], float] = {
    ("slip_detector", "effort_wait"): 0.01,
    ("contact_estimator", "joint_wait"): 0.005,
    ("internal_force_controller", "model_wait"): 0.02,
    ("internal_force_controller", "watchdog_timeout"): 0.05,
}


def slow_motion_budgets(g: GraphSpec, real_time_factor: float) -> GraphSpec:
    """``WALL_BUDGETS`` scaled by 1 / F where F < 1 and the graph does not set them itself."""
    if real_time_factor >= 1.0:
        return g
    for (node, param), default in WALL_BUDGETS.items():
        params = g.node(node).parameters
        params.setdefault(param, default / real_time_factor)
    return g


def trial_graph(scenario: str, seed: int, config: str, record: Path | None = None,
                overrides: list[str] | None = None, time_mode: str = "lockstep",
                real_time_factor: float = 1.0, pze_input: str = "features") -> GraphSpec:
    """The closed-loop graph of one trial (``pze_input: raw``: without pze_stream,
    :func:`rsc_bringup.graph.as_fused`; a recorded trial then keeps the feature topic)."""
    if pze_input not in PZE_INPUTS:
        raise ValueError(f"pze_input must be one of {PZE_INPUTS}, got {pze_input!r}")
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
    if pze_input == "raw":
        g = as_fused(g, publish_features=record is not None)
    if record is not None:
        g.node("sim_bridge").parameters["observers"] = 2  # the probe and the recorder
        g.nodes.append(recorder_node(str(record), g))
    if time_mode == "realtime":
        g = slow_motion_budgets(as_streamed(g), real_time_factor)
    overrides = [*time_overrides(time_mode, real_time_factor), *(overrides or [])]
    if overrides:
        g = g.with_overrides(overrides)
    if time_mode == "realtime":
        # On the wall clock the nodes need no /clock: their decisions use sensor stamps,
        # their watchdogs arrival times; 1 kHz /clock callbacks in six processes cost CPU.
        g.use_sim_time = False
    return g


def run_trial_graph(scenario: str, seed: int, config: str, work_dir: Path, record: Path | None = None,
                    overrides: list[str] | None = None, timeout: float = 600.0,
                    kill: tuple[str, float] | None = None, time_mode: str = "lockstep",
                    real_time_factor: float = 1.0, prefixes: dict[str, str] | None = None,
                    pze_input: str = "features") -> TrialResult:
    """Run one closed-loop trial as separate processes; see the module docstring.

    ``kill = (node, sim_time)`` SIGKILLs that node once the simulation passes sim_time
    (fault injection); its exit code is then not required to be 0. ``prefixes`` maps node
    names to a command prefix (``ip netns exec hand``: that node on another host).
    """
    g = trial_graph(scenario, seed, config, record, overrides, time_mode, real_time_factor, pze_input)
    for name, prefix in (prefixes or {}).items():
        g.node(name).prefix = prefix
    t0 = time.monotonic()
    runner = GraphRunner(g, work_dir, isolate=True)
    killed: tuple[str, ...] = ()
    try:
        # The collector subscribes before any node starts; the simulator's first step waits
        # for its ground-truth reader (wait_for_observer), opened once its other readers are
        # matched: no message of the trial is missed.
        col = runner.start(before_launch=GraphCollector)
        runner.wait_connected(120.0)
        if record is not None:
            from rsc_bag.recorder_node import GRAPH_TOPICS

            runner.wait_subscribed("recorder", [t for t, _, _ in GRAPH_TOPICS])
        why = runner.run(until=col.observing, timeout=60.0)
        if why != "condition met":
            raise GraphError(f"the experiment's probe is not matched to the graph's publishers ({why})")
        col.observe_bench()
        if kill is not None:
            runner.run(until=lambda: bool(col.c.bench_t) and col.c.bench_t[-1] >= kill[1], timeout=timeout)
            runner.kill(kill[0])
            killed = (kill[0],)
        runner.run(timeout=timeout)
        # The simulator has stopped; wait for the slip states and controller cycles of its last
        # chunks, still in flight (beside a CPU hog they can lag by 100 ms and more). A killed
        # node may never deliver them: then a short bound.
        runner.run(until=col.drained, timeout=30.0 if kill is None else 3.0)
    finally:
        runner.stop()
    runner.check_exit_codes(killed=killed)
    bridge = g.node("sim_bridge").parameters
    dt = float(bridge.get("time_step", 0.001))
    tr = set_trial_context(col.trace(time_step=dt), col.c.status_t, col.c.status_alpha,
                           g.node("internal_force_controller").parameters, scenario, seed)
    figures = bridge_log_figures(runner.log_dir / "sim_bridge.log")
    # The bench protocol (fixture release at ~0.3 s) starts as much later as the bench was
    # held for the graph: the watchdog while held is the graph coming up, not a fault.
    released = 0.3 + (figures["bench_held_ms"] or 0.0) * 1e-3
    timing = {
        "clock": "wall (simulator realtime)" if bridge.get("time_mode") == "realtime" else "lockstep (sim waits for the graph)",
        "real_time_factor_requested": float(bridge.get("real_time_factor", 1.0)) if bridge.get("time_mode") == "realtime" else None,
        "real_time_factor_achieved": col.realtime_factor(),
        "delivery": col.delivery(dt),
        "watchdog_s_after_release": col.watchdog_s(after=released),
        "sensor_to_command_wall_ms": col.sensor_to_command_ms(),
        **figures,
    }
    return TrialResult(scenario, seed, config, trial_metrics(tr), tr, col.series(), col.hop_timing_ms(),
                       col.compute_ms(), runner.exit_codes, time.monotonic() - t0, record, col.c, timing,
                       runner.log_dir)


def bridge_log_figures(log: Path) -> dict[str, float | None]:
    """What the bridge reported at the end of a realtime run (achieved factor, schedule
    slips, bench held for the graph), parsed from its log; None where absent."""
    import re

    out: dict[str, float | None] = {"bridge_achieved_factor": None, "schedule_slipped_ms": None,
                                    "schedule_slips": None, "bench_held_ms": None}
    try:
        text = log.read_text(errors="replace")
    except OSError:
        return out
    m = re.search(r"achieved x([0-9.]+), schedule slipped (\d+) ms in (\d+) slips, bench held (\d+) ms", text)
    if m:
        out.update(bridge_achieved_factor=float(m[1]), schedule_slipped_ms=float(m[2]),
                   schedule_slips=float(m[3]), bench_held_ms=float(m[4]))
    return out


def percentiles(values: list[float]) -> dict[str, float]:
    """p50 / p95 / p99 / max of the finite values (NaN when none), with n."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], float)
    if v.size == 0:
        return {"p50": float("nan"), "p95": float("nan"), "p99": float("nan"), "max": float("nan"), "n": 0}
    return {"p50": float(np.percentile(v, 50)), "p95": float(np.percentile(v, 95)),
            "p99": float(np.percentile(v, 99)), "max": float(v.max()), "n": int(v.size)}


def timing_summary(results: list[TrialResult]) -> dict[str, Any]:
    """Real-time figures of a configuration's trials (JSON-ready)."""
    rows = [r.timing for r in results if r.timing]
    if not rows:
        return {}
    delivery: dict[str, dict[str, float]] = {}
    for t in rows:
        for topic, d in t["delivery"].items():
            acc = delivery.setdefault(topic, {"expected": 0.0, "received": 0.0, "missing": 0.0})
            for k in acc:
                acc[k] += d[k]
    return {
        "clock": rows[0]["clock"],
        "real_time_factor_requested": rows[0]["real_time_factor_requested"],
        "real_time_factor_achieved": summarize([t["real_time_factor_achieved"] for t in rows]),
        "bridge_achieved_factor": [t["bridge_achieved_factor"] for t in rows],
        "schedule_slipped_ms": [t["schedule_slipped_ms"] for t in rows],
        "bench_held_ms": [t["bench_held_ms"] for t in rows],
        "delivery": delivery,
        "watchdog_s_after_release": [t["watchdog_s_after_release"] for t in rows],
        "sensor_to_command_wall_ms": percentiles([x for t in rows for x in t["sensor_to_command_wall_ms"]]),
        "hop_wall_ms": {k: percentiles([x for r in results for x in r.hops_ms.get(k, [])])
                        for k in ("pze_stream", "slip_detector", "controller")},
    }


KEYS = ("travel_mm", "time_to_arrest_ms", "reaction_latency_ms", "displacement_during_reaction_mm",
        "reaction_to_stop_ms", "induced_rotation_deg", "induced_off_axis_mm", "induced_net_force_N", "peak_normal_force_N",
        "onset_delay_ms", "offset_delay_ms", "false_alarms", "nominal_grip_N", "over_squeeze",
        "peak_pad_normal_force_N", "reslip_events", "travel_after_arrest_mm")


def summarize_config(results: list[TrialResult]) -> dict[str, Any]:
    out: dict[str, Any] = {k: summarize([r.metrics[k] for r in results]) for k in KEYS}
    out["arrested"] = float(np.mean([bool(r.metrics["arrested"]) for r in results])) if results else float("nan")
    out["alpha_at_limit_without_slip"] = (float(np.mean([bool(r.metrics["alpha_at_limit_without_slip"])
                                                         for r in results])) if results else float("nan"))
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
    out["timing"] = timing_summary(results)
    out["trials"] = [{"seed": r.seed, **{k: r.metrics[k] for k in (*KEYS, "arrested", "alpha_at_limit_without_slip",
                                                                    "failure_reason", "max_torque_violation_Nm")}}
                     for r in results]
    return out


def run_online(scenario: str, configs: list[str], seeds: list[int], work_dir: Path,
               progress: bool = True, time_mode: str = "lockstep",
               real_time_factor: float = 1.0,
               overrides: list[str] | None = None,
               pze_input: str = "features") -> tuple[dict[str, Any], dict[str, list[TrialResult]]]:
    """Every (configuration, seed) trial of an online scenario; JSON-ready summary."""
    from tqdm import tqdm

    time_overrides(time_mode, real_time_factor)  # validate before starting anything
    results: dict[str, list[TrialResult]] = {c: [] for c in configs}
    jobs = [(c, s) for c in configs for s in seeds]
    for c, s in tqdm(jobs, desc=f"{scenario} ({time_mode})", unit="trial", disable=not progress):
        results[c].append(run_trial_graph(scenario, s, c, work_dir / f"{time_mode}_{c}_{s}", time_mode=time_mode,
                                          real_time_factor=real_time_factor, overrides=overrides,
                                          pze_input=pze_input))
    mode = ("graph: one process per node, lockstep simulation" if time_mode == "lockstep" else
            f"graph: one process per node, simulator on the wall clock x{real_time_factor:g}")
    if pze_input == "raw":
        mode += "; slip_detector on the raw PzE (pze_input raw), no pze_stream"
    return online_summary(scenario, seeds, results, mode), results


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
    """The same trials in the oracle loop (:mod:`rsc_experiments.core_loop`)."""
    from tqdm import tqdm

    from rsc_experiments.core_loop import ORACLE_CONFIGS, OracleConfig, run_oracle_trial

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


def controlled_trials(seeds: list[int], detector: str = "gru", progress: bool = True,
                      model_path: Path | None = None) -> dict[str, Any]:
    """The paper's controlled trials: predefined traction and grip trajectories, detection
    offline on the recorded PzE (as in the paper), scored like the closed-loop trials.
    ``model_path``: the GRU's model file (default: the shipped default model).

    The grasp reaction time of each trial is its predefined one (t_step + delay).
    """
    from tqdm import tqdm

    from rsc_experiments.sim_trials import trial_from_record
    from rsc_sim_bridge.scenarios import load_scenario
    from rsc_sim_bridge.sim import run_trial
    from rsc_slip_detector.evaluation import make_detector, run_detector
    from rsc_slip_detector.gru import default_model_path
    from rsc_slip_detector.trials import frame_dataset

    # Resolved once: the file the figures name is the file that was loaded.
    model = (model_path or default_model_path()) if detector == "gru" else None
    det = make_detector(detector, model_path=model)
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
    if model is not None:
        out["model"] = str(model)
    for k in ("onset_delay_ms", "offset_delay_ms", "reaction_to_stop_ms", "displacement_during_reaction_mm",
              "travel_mm", "false_alarms"):
        out[k] = summarize([r[k] for r in rows])
    out["recall"] = float(np.mean([np.isfinite(r["onset_delay_ms"]) for r in rows])) if rows else float("nan")
    out["trials"] = rows
    return out
