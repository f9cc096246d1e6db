"""Configuration errors at the graph entry points: exit code 2 and one line on stderr naming
the culprit, never a traceback (the experiment entry point: rsc_experiments/test)."""

from __future__ import annotations

import os
import re
import subprocess
from pathlib import Path

import pytest
import yaml

from rsc_bringup.graph import check_parameters, declared_parameters, load_graph, parse_graph
from rsc_common.errors import ConfigError

ROOT = Path(__file__).resolve().parents[2]


def _rsc(*args: str, timeout: float = 90.0) -> subprocess.CompletedProcess:
    return subprocess.run([str(ROOT / "rsc"), *args], capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, "RSC_TRACEBACK": ""})


def _one_line(proc: subprocess.CompletedProcess) -> str:
    lines = [ln for ln in proc.stderr.splitlines() if not ln.startswith("pybullet build time:")]
    assert proc.returncode == 2, f"exit code {proc.returncode}:\n{proc.stderr}"
    assert len(lines) == 1 and "Traceback" not in proc.stderr, proc.stderr
    return lines[0]


@pytest.mark.parametrize(
    ("args", "expected"),
    [
        (["--set", "sim_bridge.sceanrio=distal2_2to6N"],
         "rsc graph run: graph 'closed_loop': node sim_bridge (rsc_sim_bridge/sim_bridge): unknown parameter "
         "'sceanrio' (did you mean 'scenario'?)"),
        (["--set", "internal_force_controller.alpah_rate=150"],
         "rsc graph run: graph 'closed_loop': node internal_force_controller "
         "(rsc_controller/internal_force_controller): unknown parameter 'alpah_rate' (did you mean 'alpha_rate'?)"),
        (["--set", "sim_brige.scenario=x"],
         "rsc graph run: graph 'closed_loop' has no node 'sim_brige' (did you mean 'sim_bridge'?); nodes: "),
        (["--set", "sim_bridge"], "rsc graph run: --set 'sim_bridge' is not of the form node.param=value"),
        (["--set", "sim_bridge.seed=[1"], "rsc graph run: --set 'sim_bridge.seed=[1': the value is not valid YAML"),
    ],
    ids=["unknown_param", "unknown_param_controller", "unknown_node", "malformed", "bad_value_yaml"],
)
def test_graph_run_refuses_a_bad_set_before_starting_anything(args, expected, tmp_path):
    proc = _rsc("graph", "run", "closed_loop", *args, "--log-dir", str(tmp_path / "logs"))
    assert _one_line(proc).startswith(expected), proc.stderr
    assert not (tmp_path / "logs").exists()  # nothing was started


def test_graph_run_and_show_refuse_a_bad_graph_file(tmp_path):
    bad = tmp_path / "bad.yaml"
    bad.write_text("name: x\nnodes: [\n")
    line = _one_line(_rsc("graph", "run", str(bad)))
    assert re.match(r"rsc graph run: .*bad\.yaml: not valid YAML: line \d+, column \d+", line), line
    typo = tmp_path / "typo.yaml"
    typo.write_text(yaml.safe_dump({"name": "typo", "nodes": [
        {"package": "rsc_controller", "executable": "internal_force_controller", "paramters": {"mode": "off"}}]}))
    line = _one_line(_rsc("graph", "show", str(typo)))
    assert line.startswith("rsc graph show: ") and "node #0 has unknown keys ['paramters'] (did you mean 'parameters'?)" in line
    line = _one_line(_rsc("graph", "run", "closed_lop"))
    assert line.startswith("rsc graph run: no graph 'closed_lop' (did you mean 'closed_loop'?)"), line


def test_graph_run_reports_a_node_that_refuses_its_configuration(tmp_path):
    """The node's own check (here: its scenario file has a typo) ends the graph with the
    node's one line and exit code 2."""
    src = (ROOT / "rsc_sim_bridge" / "rsc_sim_bridge" / "scenarios" / "sym2_intermediate_20N.yaml").read_text()
    scenario = tmp_path / "typo.yaml"
    scenario.write_text(src.replace("  damping: 150.0", "  dampnig: 150.0", 1))
    graph = tmp_path / "one.yaml"
    graph.write_text(yaml.safe_dump({"name": "one", "nodes": [
        {"package": "rsc_sim_bridge", "executable": "sim_bridge", "required": True,
         "parameters": {"scenario": str(scenario), "tactile": False}}]}))
    proc = _rsc("graph", "run", str(graph), "--log-dir", str(tmp_path / "logs"), "--connect-timeout", "60")
    line = _one_line(proc)
    assert line.startswith("rsc graph run: sim_bridge: parameter 'scenario'"), line
    assert "unknown key 'bench.dampnig' (did you mean 'damping'?)" in line


def test_check_parameters_reads_every_node_table_and_accepts_the_shipped_graphs():
    for pkg, exe, name in (("rsc_sim_bridge", "sim_bridge", "scenario"), ("rsc_sensing", "pze_stream", "hop_samples"),
                           ("rsc_controller", "internal_force_controller", "alpha_rate")):
        declared = declared_parameters(pkg, exe)
        assert declared is not None and name in declared
    assert declared_parameters("rsc_nothing", "nobody") is None  # unknown: the node checks itself
    for name in ("closed_loop", "detection"):
        check_parameters(load_graph(name))
    g = parse_graph({"name": "q", "nodes": [{"package": "rsc_sensing", "executable": "pze_stream", "parameters": {
        "use_sim_time": True, "qos_overrides./tactile/pze/raw.subscription.depth": 10, "hop_samples": 16}}]})
    check_parameters(g)
    with pytest.raises(ConfigError, match=r"unknown parameter 'hop_sample' \(did you mean 'hop_samples'\?\)"):
        check_parameters(g.with_overrides(["pze_stream.hop_sample=3"]))
