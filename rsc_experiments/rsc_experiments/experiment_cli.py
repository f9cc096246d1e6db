"""``rsc experiment`` and ``rsc demo``: closed-loop trials, JSON figures and a report folder."""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np

from rsc_bringup.cli import needs_simulator
from rsc_bringup.graph_cli import refusal_in
from rsc_common.errors import exits_on_config_error
from rsc_experiments import report
from rsc_experiments.dataset import HELD_OUT_SPLITS
from rsc_experiments.experiment import (
    CONFIGS,
    ONLINE_SCENARIOS,
    TIME_MODES,
    controlled_trials,
    run_online,
    run_online_oracle,
    run_trial_graph,
    timing_summary,
)


def _clean(x: Any) -> Any:
    """JSON-safe: NaN/inf -> None, numpy scalars -> Python."""
    if isinstance(x, dict):
        return {str(k): _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return float(x) if math.isfinite(float(x)) else None
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _write_json(path: Path | None, data: dict[str, Any]) -> None:
    text = json.dumps(_clean(data), indent=2)
    if path is None:
        print(text)
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text + "\n")
    print(f"[rsc] wrote {path}")


def _refused(prog: str, exc: Exception) -> int | None:
    """A trial's node refused its configuration (exit code 2): one line, exit code 2."""
    why = refusal_in(str(exc))
    if why is None:
        return None
    print(f"{prog}: {why}", file=sys.stderr, flush=True)
    return 2


@needs_simulator
@exits_on_config_error("rsc experiment")
def experiment(argv: list[str]) -> int:
    """Run a paper experiment: controlled_trials or an online closed-loop scenario."""
    ap = argparse.ArgumentParser(prog="rsc experiment", description=experiment.__doc__)
    ap.add_argument("name", choices=["controlled_trials", "faults", "generated", *ONLINE_SCENARIOS],
                    help="faults: kill -9 each node of the closed loop at --kill-at (sim time) on tri_asym_10N; "
                         "generated: the integrated loop on draws of the detector's trial generator (--split)")
    ap.add_argument("--split", choices=HELD_OUT_SPLITS, default="ood",
                    help="generated: the training distribution on new seeds, held-out families and ranges, or the "
                         "held-out families with training-range factors")
    ap.add_argument("--json", type=Path, default=None, help="write the figures here (default: stdout)")
    ap.add_argument("--trials", type=int, default=None,
                    help="trials per configuration (default: 20 for controlled_trials, 3 online)")
    ap.add_argument("--seed", type=int, default=0, help="first seed (trial i uses seed + i)")
    ap.add_argument("--configs", nargs="+", default=None, choices=sorted(CONFIGS),
                    help="default: prototype integrated uniform (graph), integrated uniform off (oracle)")
    ap.add_argument("--detector", choices=["gru", "baseline"], default="gru", help="controlled_trials only")
    ap.add_argument("--work-dir", type=Path, default=Path("build/experiments"), help="node logs of every trial")
    ap.add_argument("--loop", choices=["graph", "oracle"], default="graph",
                    help="graph: every node its own process (the measurement); oracle: the cores in one process "
                         "with true contacts and the true slip flag 6 ms late (the control method's upper bound)")
    ap.add_argument("--time", choices=TIME_MODES, default="lockstep",
                    help="graph loop: lockstep (the simulator waits for the graph: deterministic) or realtime "
                         "(the simulator on the wall clock, as a hand: the graph must keep up)")
    ap.add_argument("--real-time-factor", type=float, default=1.0, help="realtime: sim seconds per wall second")
    ap.add_argument("--pze-input", choices=("features", "raw"), default="features",
                    help="online graph loop: features (pze_stream and slip_detector, default) or raw (slip_detector "
                         "featurizes the raw PzE in its own process: one process fewer, no feature topic)")
    ap.add_argument("--kill-at", type=float, default=1.1, help="faults: sim time of the kill [s]")
    ap.add_argument("--duration", type=float, default=6.0,
                    help="faults: trial duration [s] (long enough for the node to restart and rejoin)")
    ap.add_argument("--nodes", nargs="+", default=None, help="faults: the nodes to kill (default: every product node)")
    ap.add_argument("--model", type=Path, default=None,
                    help="controlled_trials and the graph loop: the slip detector's GRU model file (default: the shipped one), e.g. "
                         "rsc_slip_detector/models/slip_gru_general.pt")
    ap.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                    help="the graph loop (online scenarios, generated): a node parameter for every trial, e.g. "
                         "internal_force_controller.reslip_margin=0 (repeatable)")
    a = ap.parse_args(argv)
    if a.set and (a.name in ("controlled_trials", "faults") or a.loop == "oracle"):
        ap.error("--set applies to the graph loop: an online scenario or generated (not controlled_trials, faults "
                 "or --loop oracle)")
    graph_overrides = [*([f"slip_detector.model_path={a.model.resolve()}"] if a.model else []), *a.set] or None
    if not a.real_time_factor > 0:
        ap.error("--real-time-factor must be > 0")
    if a.time != "lockstep" and a.loop != "graph":
        ap.error("--time realtime applies to --loop graph")
    n = a.trials if a.trials is not None else (20 if a.name == "controlled_trials" else 3)
    if n < 1:
        ap.error("--trials must be >= 1")
    seeds = list(range(a.seed, a.seed + n))
    t0 = time.monotonic()
    from rsc_common.processes import DirInUse

    try:
        if a.name == "faults":
            from rsc_experiments.faults import FAULT_NODES, run_faults

            try:
                data = run_faults(a.work_dir / "faults", tuple(a.nodes or FAULT_NODES), seed=a.seed, kill_at=a.kill_at,
                                  duration=a.duration)
            except ValueError as exc:
                ap.error(str(exc))
        elif a.name == "controlled_trials":
            data = controlled_trials(seeds, a.detector, model_path=a.model)
        elif a.name == "generated":
            from rsc_experiments.generated import run_generated

            data, _ = run_generated(a.split, seeds, a.work_dir / "generated", config=(a.configs or ["integrated"])[0],
                                    overrides=graph_overrides)
        elif a.loop == "oracle":
            try:
                data, _ = run_online_oracle(a.name, a.configs or ["integrated", "uniform", "off"], seeds)
            except ValueError as exc:
                ap.error(str(exc))
        else:
            from rsc_bringup.runner import GraphError

            try:
                data, _ = run_online(a.name, a.configs or ["prototype", "integrated", "uniform"], seeds,
                                     a.work_dir / a.name, time_mode=a.time, real_time_factor=a.real_time_factor,
                                     overrides=graph_overrides, pze_input=a.pze_input)
            except GraphError as exc:
                code = _refused("rsc experiment", exc)
                if code is None:
                    raise
                return code
    except DirInUse as exc:  # another run on the same --work-dir: its files would mix with ours
        print(f"rsc experiment: {exc}", file=sys.stderr, flush=True)
        return 2
    data["wall_s"] = time.monotonic() - t0
    data["paper"] = report.PAPER
    _write_json(a.json, data)
    return 0


#: (configuration, column, time mode) of the demo's runs.
DEMO_MODES = (("integrated", "internal_force", "lockstep"), ("uniform", "uniform", "lockstep"),
              ("off", "off", "lockstep"), ("integrated", "realtime", "realtime"))


@needs_simulator
@exits_on_config_error("rsc demo")
def demo(argv: list[str]) -> int:
    """The main job: the asymmetric three-finger trial closed loop, internal_force vs uniform vs off, with report."""
    ap = argparse.ArgumentParser(prog="rsc demo", description=demo.__doc__)
    ap.add_argument("--out", type=Path, default=Path("reports/demo"), help="report folder (replaced)")
    ap.add_argument("--scenario", default="tri_asym_10N", choices=list(ONLINE_SCENARIOS))
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--real-time-factor", type=float, default=0.25,
                    help="pace of the realtime run (default 0.25: the highest factor the simulator holds beside "
                         "the graph on the 2-core development machine; x1 is measured in the README)")
    a = ap.parse_args(argv)
    if not a.real_time_factor > 0:
        ap.error("--real-time-factor must be > 0")
    out = a.out
    if out.exists():
        import shutil

        shutil.rmtree(out)
    (out / "bags").mkdir(parents=True)
    runs: dict[str, Any] = {}
    results = {}
    for config, mode, time_mode in DEMO_MODES:
        print(f"[rsc] {a.scenario} seed {a.seed}: {mode} ({time_mode}) ...", flush=True)
        r = run_trial_graph(a.scenario, a.seed, config, out / "logs" / mode, record=out / "bags" / mode,
                            time_mode=time_mode, real_time_factor=a.real_time_factor)
        results[mode] = r
        runs[mode] = (r.trace, r.series)
        m = r.metrics
        print(f"      travel {report.fmt(m['travel_mm'])} mm, arrested {report.fmt(m['arrested'])}, "
              f"reaction latency {report.fmt(m['reaction_latency_ms'], 1)} ms, "
              f"induced rotation {report.fmt(m['induced_rotation_deg'], 3)} deg, "
              f"induced off-axis {report.fmt(m['induced_off_axis_mm'], 3)} mm, wall {r.wall_s:.0f} s", flush=True)
    fig = report.plot_trial_comparison(runs, f"{a.scenario}, seed {a.seed}", out / "trial.png")
    summary = {
        "scenario": a.scenario, "seed": a.seed,
        "modes": {mode: {**r.metrics, "wall_s": r.wall_s, "bag": str(r.bag),
                         "hop_wall_ms": {k: report.summary_of(v) for k, v in r.hops_ms.items()},
                         "compute_ms": {k: report.summary_of(v) for k, v in r.compute_ms.items()},
                         "timing": timing_summary([r])}
                  for mode, r in results.items()},
    }
    _write_json(out / "results.json", summary)
    (out / "report.md").write_text(report.demo_markdown(summary, fig.name))
    print(f"[rsc] report: {out / 'report.md'}  plots: {fig}", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(demo(sys.argv[1:]))
