"""``./rsc sim`` and ``./rsc bench sim``: run a scenario (core, no ROS), record it, benchmark."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

import numpy as np

from rsc_common.errors import exits_on_config_error
from rsc_sim_bridge import messages as M
from rsc_sim_bridge.scenarios import list_scenarios
from rsc_sim_bridge.sim import Simulation


@exits_on_config_error("rsc sim")
def sim(argv: list[str]) -> int:
    """Run a simulator scenario headless (lockstep, no ROS), optionally recording an MCAP bag."""
    ap = argparse.ArgumentParser(prog="rsc sim", description=sim.__doc__)
    ap.add_argument("--scenario", help=f"scenario name ({', '.join(list_scenarios())}) or YAML path")
    ap.add_argument("--seed", type=int, default=0, help="seed of every random draw (default 0)")
    ap.add_argument("--duration", type=float, default=None, help="[s] simulated time (default: the scenario's)")
    ap.add_argument("--record", type=Path, default=None, help="bag folder to write (rosbag2 layout, MCAP)")
    ap.add_argument("--start", type=float, default=0.0, help="[s] record from this simulated time on")
    ap.add_argument(
        "--topics", nargs="*", default=None, help=f"topics to record (default all: {[t for t, _, _ in M.TOPICS]})"
    )
    ap.add_argument("--every", nargs="*", default=[], metavar="TOPIC=N", help="record one step in N for a topic")
    ap.add_argument("--realtime", action="store_true", help="pace the run with the wall clock")
    ap.add_argument("--gui", action="store_true", help="open the PyBullet GUI")
    ap.add_argument("--list", action="store_true", help="list the shipped scenarios and exit")
    args = ap.parse_args(argv)
    if args.list:
        print("\n".join(list_scenarios()))
        return 0
    if not args.scenario:
        ap.error("--scenario is required")
    every: dict[str, int] = {}
    for item in args.every:
        topic, _, n = item.partition("=")
        if not n.isdigit() or int(n) < 1:
            ap.error(f"--every expects TOPIC=N with N >= 1, got {item!r}")
        every[topic] = int(n)
    # A bad scenario (ConfigError, a ValueError), a value the physics refuses, a missing
    # URDF: one line and exit code 2 (exits_on_config_error).
    try:
        simu = Simulation(args.scenario, args.seed, gui=args.gui)
    except ValueError as exc:
        print(f"rsc sim: {' '.join(str(exc).split())}", file=sys.stderr)
        return 2
    recorder = None
    if args.record is not None:
        from rsc_sim_bridge.recording import SimRecorder

        try:
            recorder = SimRecorder(args.record, simu.scenario.name, simu.seed, args.topics, every)
        except ValueError as exc:
            print(f"rsc sim: {exc}", file=sys.stderr)
            return 2
    duration = args.duration if args.duration is not None else simu.duration
    n = round(duration / simu.dt)
    onset = None
    last_slip = None
    wall0 = time.perf_counter()
    try:
        for k in range(n):
            out = simu.step()
            if out.slipping and out.t > simu.release_end:
                onset = out.t if onset is None else onset
                last_slip = out.t
            if recorder is not None and out.t >= args.start:
                recorder.record(out)
            if args.realtime:
                lag = (k + 1) * simu.dt - (time.perf_counter() - wall0)
                if lag > 0:
                    time.sleep(lag)
    except KeyboardInterrupt:
        print("rsc sim: interrupted, closing the bag", file=sys.stderr)
    finally:
        if recorder is not None:
            recorder.close()
        simu.close()
    wall = time.perf_counter() - wall0
    summary = {
        "scenario": simu.scenario.name,
        "seed": simu.seed,
        "variables": simu.scenario.variables,
        "simulated_s": round(simu.t, 6),
        "wall_s": round(wall, 3),
        "slip_onset_s": onset,
        "slip_last_s": last_slip,
        "displacement_m": round(float(out.displacement), 6),
        "bag": str(args.record) if args.record is not None else None,
    }
    print(json.dumps(summary, indent=2))
    return 0


@exits_on_config_error("rsc bench sim")
def bench(argv: list[str]) -> int:
    """Benchmark the simulator: simulated seconds per wall second, tactile synthesis on, headless."""
    ap = argparse.ArgumentParser(prog="rsc bench sim", description=bench.__doc__)
    ap.add_argument("--json", type=Path, default=None, help="write the results to this JSON file")
    ap.add_argument("--scenario", default="tri_asym_10N")
    ap.add_argument("--duration", type=float, default=2.0, help="[s] simulated time per measurement")
    ap.add_argument("--no-node", action="store_true", help="measure the core only (no ROS node)")
    args = ap.parse_args(argv)
    import os

    res: dict = {
        "scenario": args.scenario,
        "duration_s": args.duration,
        "time_step_s": 0.001,
        "tactile": True,
        "headless": True,
        "cpu_count": os.cpu_count(),
        "load_average_1min_before": os.getloadavg()[0],
    }
    # Core, lockstep: as fast as possible, deterministic.
    with Simulation(args.scenario, 0) as s:
        n = round(args.duration / s.dt)
        w0, c0 = time.perf_counter(), time.process_time()
        for _ in range(n):
            s.step()
        wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    res["core"] = {"realtime_factor": args.duration / wall, "cpu_realtime_factor": args.duration / cpu, "wall_s": wall}
    if not args.no_node:
        from rsc_sim_bridge.sim_bridge_node import bench_node

        res["node"] = bench_node(args.scenario, args.duration)
        res["realtime_factor"] = {
            "lockstep": res["node"]["lockstep"]["realtime_factor"],
            "realtime_capacity": res["node"]["realtime"]["capacity_factor"],
        }
    else:
        res["realtime_factor"] = {
            "lockstep": res["core"]["realtime_factor"],
            "realtime_capacity": res["core"]["realtime_factor"],
        }
    res["load_average_1min_after"] = os.getloadavg()[0]
    res["target"] = 3.0
    res["meets_target"] = bool(min(res["realtime_factor"].values()) >= 3.0)
    text = json.dumps(res, indent=2, default=lambda o: float(o) if isinstance(o, np.floating) else str(o))
    print(text)
    if args.json is not None:
        args.json.write_text(text + "\n", encoding="utf-8")
    return 0
