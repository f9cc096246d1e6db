"""``rsc bench graph`` on a short slice of the closed-loop bag: it runs and reports its keys.

Behaviour only: whatever the machine's load, the command plays the slice into the five
product nodes and prints the documented JSON. No figure is asserted (a benchmark prints
numbers; see DESIGN.md).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from rsc_bringup.bench_graph import (
    ALONE,
    ALONE_LAYOUTS,
    CMD,
    FEATURES,
    MODEL,
    PRIME_ROOM_NS,
    RAW,
    SLIP,
    _capacity,
    alone_graph_spec,
    alone_layouts,
    bench_graph_spec,
    cdr_stamp_ns,
    expected_features,
    judge,
    load_recording,
    merge_repeats,
    parse_modes,
)
from rsc_bringup.graph import LOCKSTEP_ONLY

ROOT = Path(__file__).resolve().parents[2]
BAG = ROOT / "bags" / "closed_loop_tri_asym_10N_seed0"


def test_recording_slice_is_in_play_order_with_chunks_due_after_their_samples() -> None:
    rec = load_recording(BAG, start=0.1, duration=0.05)
    assert np.all(np.diff(rec.due_ns) >= 0)
    # Stamped from 0.1 s: shifted by whole seconds to leave room for the priming before it.
    assert rec.shift_s == 2 and rec.first_stamp_ns >= PRIME_ROOM_NS
    assert min(cdr_stamp_ns(b) for b in rec.raw) == rec.first_stamp_ns
    assert set(rec.counts) == {RAW, "/joint_states", "/tactile/pzr/frames", "/hand/torque_base"}
    assert rec.counts[RAW] == 50 and rec.pze_samples == 500
    # A chunk of 10 samples at 10 kHz is due 1 ms after its stamp (sample 0).
    i = int(rec.chunk_index[0])
    assert rec.due_ns[i] - cdr_stamp_ns(rec.raw[i]) == 1_000_000
    assert expected_features(500) == (500 - 64) // 16 + 1
    assert CMD == "/hand/torque_command"


def test_the_bench_graph_runs_the_nodes_as_a_hand_would_not_as_lockstep() -> None:
    """No simulator, no /clock, the nodes' own QoS and pairing budgets: the lockstep graph's
    30 s waits would queue frames behind a late input instead of deciding them late."""
    g = bench_graph_spec()
    assert "sim_bridge" not in [n.name for n in g.nodes] and not g.use_sim_time
    for n in g.nodes:
        bad = [k for k in n.parameters if k.startswith("qos_overrides.") or k in LOCKSTEP_ONLY or k == "use_sim_time"]
        assert not bad, (n.name, bad)


def test_the_fused_bench_graph_has_no_pze_stream_and_a_raw_input_detector() -> None:
    g = bench_graph_spec(fused=True)
    assert "pze_stream" not in [n.name for n in g.nodes] and "/tactile/pze/features" not in g.connections
    det = next(n for n in g.nodes if n.name == "slip_detector")
    assert det.parameters["pze_input"] == "raw"
    assert [n.name for n in bench_graph_spec().nodes if n.name != "pze_stream"] == [n.name for n in g.nodes]


def test_fused_mode_runs_the_four_processes_with_every_slip_state_answered(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    cmd = [sys.executable, "-m", "rsc_bringup.cli", "bench", "graph", "--bag", str(BAG), "--rates", "0.5",
           "--modes", "fused", "--start", "0.3", "--duration", "0.3", "--json", str(out),
           "--log-dir", str(tmp_path / "logs")]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=os.environ.copy(), timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    run = json.loads(out.read_text())["runs"]["fused"]["0.5"]
    assert "error" not in run, run.get("error")
    assert set(run["cpu_s"]) == {"slip_detector", "contact_estimator", "grasp_model", "internal_force_controller",
                                 "player"}
    assert run["topics"]["features"] == {"expected": None, "received": None, "dropped": None}
    assert set(run["hops_ms"]) == {"slip_states"}
    # The frames made inside the detector: one slip state per hop of the slice's samples.
    slips = run["topics"]["slip_states"]
    assert slips["expected"] == expected_features(3000) and slips["received"] > 0
    assert run["topics"]["commands"]["received"] > 0
    assert all(code == 0 for code in run["exit_codes"].values()), run["exit_codes"]


def test_bench_graph_command_runs_and_prints_the_documented_keys(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    env = os.environ.copy()
    cmd = [sys.executable, "-m", "rsc_bringup.cli", "bench", "graph", "--bag", str(BAG), "--rates", "1",
           "--modes", "processes", "--start", "0.3", "--duration", "0.3", "--json", str(out),
           "--log-dir", str(tmp_path / "logs"), "--repeats", "2"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    printed = json.loads(proc.stdout)
    report = json.loads(out.read_text())
    assert printed == report
    for key in ("bag", "slice", "rates", "modes", "machine", "runs", "capacity_factor", "targets"):
        assert key in report, key
    assert report["rates"] == [1.0] and report["modes"] == ["processes"]
    assert report["machine"]["speed_ms_before"] > 0 and report["machine"]["speed_ms_after"] > 0
    assert report["slice"]["messages"]["tactile/pze/raw"] == 300
    run = report["runs"]["processes"]["1"]
    assert "error" not in run, run.get("error")
    for key in ("achieved_rate", "max_lateness_ms", "latency_ms", "hops_ms", "p99_ratio_to_x1", "topics",
                "commands_total", "commands_fallback", "cpu_s", "cpu_percent", "play_wall_s", "priming_attempts", "ok",
                "exit_codes"):
        assert key in run, key
    assert set(run["latency_ms"]) == {"p50", "p95", "p99", "max", "n"}
    assert set(run["topics"]) == {"features", "slip_states", "contacts", "commands", "grasp_models"}
    feats = run["topics"]["features"]
    assert feats["expected"] == expected_features(3000)
    assert feats["dropped"] == max(0, feats["expected"] - feats["received"])
    assert run["topics"]["contacts"]["expected"] == report["slice"]["messages"]["tactile/pzr/frames"]
    assert set(run["cpu_s"]) == {"pze_stream", "slip_detector", "contact_estimator", "grasp_model",
                                 "internal_force_controller", "player"}
    assert all(code == 0 for code in run["exit_codes"].values()), run["exit_codes"]
    # Something went through the whole graph: slip states came back and drove commands.
    assert run["topics"]["slip_states"]["received"] > 0 and run["topics"]["commands"]["received"] > 0
    assert run["p99_ratio_to_x1"] == 1.0 or (run["latency_ms"]["n"] == 0 and run["p99_ratio_to_x1"] is None)
    assert report["capacity_factor"]["processes"] in (0.0, 1.0)
    assert "capacity factor" in proc.stderr
    # Two runs of x1, each with its own logs; the entry is the worse one, ok only if both were.
    assert report["repeats"] == 2 and run["repeats"] == 2 and len(run["repeat_p99_ms"]) == 2
    assert run["ok"] == (run["repeats_ok"] == 2)
    assert run["latency_ms"]["p99"] == max(p for p in run["repeat_p99_ms"] if p is not None)
    assert {d.name for d in (tmp_path / "logs").iterdir()} == {"processes_x1_r1", "processes_x1_r2"}


def test_repeats_merge_into_the_worst_run_and_hold_a_rate_only_if_every_run_held_it() -> None:
    def run(p99: float, dropped: int = 0) -> dict:
        return judge({"rate": 1.0, "latency_ms": {"p99": p99}, "topics": {"commands": {"dropped": dropped}}})

    lucky = merge_repeats([run(4.0), run(180.0, dropped=200), run(5.0)])
    assert not lucky["ok"] and lucky["repeats_ok"] == 2 and lucky["repeats"] == 3
    assert lucky["latency_ms"]["p99"] == 180.0 and lucky["repeat_dropped"] == [0, 200, 0]
    # A run that is not ok is worse than a higher p99 that is (a drop at a low p99).
    dropped = merge_repeats([run(9.5), run(3.0, dropped=1)])
    assert dropped["latency_ms"]["p99"] == 3.0 and not dropped["ok"]
    held = merge_repeats([run(4.0), run(9.0)])
    assert held["ok"] and held["repeats_ok"] == 2 and held["latency_ms"]["p99"] == 9.0
    broken = merge_repeats([run(4.0), {"rate": 1.0, "error": "graph failed"}])
    assert "error" in broken and not broken["ok"] and broken["repeat_p99_ms"] == [4.0, None]
    assert _capacity({"0.5": held, "1": lucky}) == 0.5


def test_alone_modes_parse_and_each_graph_holds_its_one_node_with_its_inputs() -> None:
    assert parse_modes("alone") == [f"alone:{k}" for k in ALONE]
    assert parse_modes("fused, alone:grasp_model,fused") == ["fused", "alone:grasp_model"]
    for bad in ("alone:nope", "lockstep", ""):
        with pytest.raises(ValueError):
            parse_modes(bad)
    for name, (node, pze_input, inputs, output, driver) in ALONE.items():
        g = alone_graph_spec(name)
        assert [n.name for n in g.nodes] == [node] and driver in inputs
        assert g.connections == [*inputs, output]
        if pze_input is not None:
            assert g.nodes[0].parameters.get("pze_input", "features") == pze_input
    for names in ALONE_LAYOUTS.values():
        assert set(names) <= set(ALONE)


def test_a_recording_of_upstream_outputs_is_due_at_its_stamps() -> None:
    rec = load_recording(BAG, start=0.3, duration=0.1, topics=(SLIP, MODEL, "/hand/torque_base"), needs=SLIP)
    assert set(rec.counts) == {SLIP, MODEL, "/hand/torque_base"} and rec.counts[SLIP] > 0
    assert all(d == cdr_stamp_ns(b) for d, b in zip(rec.due_ns.tolist(), rec.raw, strict=True))
    assert rec.chunk_index.size == 0 and rec.pze_samples == 0
    with pytest.raises(ValueError, match="cannot play"):
        load_recording(BAG, topics=(CMD,))
    with pytest.raises(ValueError, match="no /tactile/pze/features message"):
        load_recording(BAG, start=0.3, duration=0.1, topics=(MODEL,), needs=FEATURES)


def test_alone_layouts_take_the_slowest_node_and_add_up_the_cpu() -> None:
    runs, capacity = {}, {}
    for i, name in enumerate(ALONE_LAYOUTS["fused"]):
        runs[f"alone:{name}"] = {"1": {"cpu_percent": {name: 10.0 * (i + 1), "player": 99.0}}}
        capacity[f"alone:{name}"] = 2.0 if i else 1.0
    out = alone_layouts(runs, capacity)
    assert set(out) == {"fused"}  # the split layout's pze_stream and features detector did not run
    assert out["fused"]["capacity_factor"] == 1.0 and out["fused"]["cpu_percent"] == {"1": 100.0}


def test_alone_mode_times_each_output_from_the_input_that_drove_it(tmp_path: Path) -> None:
    out = tmp_path / "bench.json"
    cmd = [sys.executable, "-m", "rsc_bringup.cli", "bench", "graph", "--bag", str(BAG), "--rates", "0.5",
           "--modes", "alone:grasp_model,alone:internal_force_controller", "--start", "0.3", "--duration", "0.3",
           "--json", str(out), "--log-dir", str(tmp_path / "logs")]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=os.environ.copy(), timeout=600)
    assert proc.returncode == 0, proc.stderr[-3000:]
    report = json.loads(out.read_text())
    assert "alone_layouts" not in report
    for mode, topic, node in (("alone:grasp_model", "grasp_model", "grasp_model"),
                              ("alone:internal_force_controller", "hand_torque_command", "internal_force_controller")):
        run = report["runs"][mode]["0.5"]
        assert "error" not in run, run.get("error")
        assert set(run["topics"]) == {topic} and set(run["cpu_s"]) == {node, "player"}
        t = run["topics"][topic]
        assert t["expected"] > 0 and 0 < t["received"] <= t["expected"]
        assert t["dropped"] == t["expected"] - t["received"]
        # Every output counted was timed from its driving input, after it.
        assert run["latency_ms"]["n"] == t["received"] and run["latency_ms"]["p50"] > 0
        assert all(code == 0 for code in run["exit_codes"].values()), run["exit_codes"]


def test_the_machine_speed_figure_is_the_best_of_its_repeats_of_a_fixed_workload(monkeypatch) -> None:
    """machine_speed_ms times one fixed workload and keeps the fastest repeat: a host that
    slows the VM makes it larger, an interruption of one repeat does not."""
    import rsc_bringup.bench_graph as bg

    ticks = iter([0.0, 0.050, 1.0, 1.020, 2.0, 2.090])  # three repeats: 50, 20, 90 ms
    monkeypatch.setattr(bg.time, "perf_counter", lambda: next(ticks))
    monkeypatch.setattr(bg, "SPEED_ITERATIONS", 3)
    assert bg.machine_speed_ms() == 20.0
