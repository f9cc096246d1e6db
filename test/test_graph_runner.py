"""The graph runner starts nodes as `ros2 run` would, waits for the graph, reports failures."""

from __future__ import annotations

import subprocess
import sys

import pytest

from rsc_bringup.graph import parse_graph
from rsc_bringup.runner import GraphError, GraphRunner

# Two nodes that need no model or simulator: the runner is what is under test here.
RELAY = {
    "name": "relay",
    "nodes": [
        {"package": "rsc_sensing", "executable": "pze_stream", "name": "pze_stream"},
        {"package": "rsc_bringup", "executable": "latency_emulator", "name": "delay",
         "parameters": {"chunk_period": 0.2}, "remappings": {"slip/state_delayed": "slip/late"}},
    ],
    "connections": ["/tactile/pze/raw"],
}


def test_detection_graph_connects_and_exits_cleanly(tmp_path):
    g = parse_graph(RELAY)
    with GraphRunner(g, tmp_path) as runner:
        # The connection needs a publisher too: the probe provides it.
        from rsc_common.qos import SENSOR
        from rsc_msgs.msg import PzeChunk

        runner.probe.create_publisher(PzeChunk, "tactile/pze/raw", SENSOR)
        runner.wait_connected(timeout=60.0)
        assert runner.missing() == []
        topics = dict(runner.probe.get_topic_names_and_types())
        assert "/slip/late" in topics, "remapping not applied"
        assert runner.run(timeout=0.5) == "timeout"
    assert runner.exit_codes == {"delay": 0, "pze_stream": 0}
    runner.check_exit_codes()
    assert (tmp_path / "params.yaml").is_file() and (tmp_path / "pze_stream.log").is_file()


def test_a_node_refusing_its_parameters_fails_the_graph_with_its_log(tmp_path):
    g = parse_graph(RELAY).with_overrides(["pze_stream.hop_samples=-3"])
    runner = GraphRunner(g, tmp_path)
    try:
        runner.start()
        with pytest.raises(GraphError, match=r"pze_stream exited during start-up[\s\S]*hop_samples"):
            runner.wait_connected(timeout=60.0)
    finally:
        runner.stop()


def _feed(runner: GraphRunner) -> None:
    """The probe publishes the relay's input, so that the graph can connect."""
    from rsc_common.qos import SENSOR
    from rsc_msgs.msg import PzeChunk

    runner.probe.create_publisher(PzeChunk, "tactile/pze/raw", SENSOR)


def test_a_second_runner_on_the_same_folder_is_refused_before_it_launches_anything(tmp_path):
    """Two runs on one folder overwrote each other's params.yaml: the later run's nodes
    started with the other run's parameters (session 15, two `experiment generated` runs
    gave identical figures for two models). The second runner must fail at once, leave
    the first run's parameter file as it was and start no process."""
    from rsc_common.processes import DirInUse

    first = GraphRunner(parse_graph(RELAY), tmp_path)
    other = GraphRunner(parse_graph(RELAY).with_overrides(["pze_stream.hop_samples=8"]), tmp_path)
    try:
        first.start()
        params = (tmp_path / "params.yaml").read_text()
        with pytest.raises(DirInUse, match="in use by another run"):
            other.start()
        assert other.procs == []
        assert (tmp_path / "params.yaml").read_text() == params
        _feed(first)
        first.wait_connected(timeout=60.0)
    finally:
        other.stop()
        first.stop()
    # The first run ended: the folder is free for the next.
    again = GraphRunner(parse_graph(RELAY), tmp_path)
    try:
        again.start()
        _feed(again)
        again.wait_connected(timeout=60.0)
    finally:
        again.stop()
    again.check_exit_codes()


def test_composed_mode_runs_all_nodes_in_one_process(tmp_path):
    import yaml

    graph_file = tmp_path / "relay.yaml"
    relay = dict(RELAY)
    relay["nodes"] = [dict(RELAY["nodes"][0]), {**RELAY["nodes"][1], "name": "latency_emulator"}]
    graph_file.write_text(yaml.safe_dump(relay))
    out_path = tmp_path / "composed.out"
    with open(out_path, "wb") as out:
        proc = subprocess.Popen(
            [sys.executable, "-m", "rsc_bringup.cli", "graph", "run", str(graph_file), "--composed", "--log-dir", str(tmp_path)],
            stdout=out, stderr=subprocess.STDOUT,
        )
    import rclpy
    from rclpy.context import Context
    from rclpy.node import Node

    from rsc_common.processes import stop_process, wait_for

    ctx = Context()
    rclpy.init(context=ctx)
    node = Node("composed_probe", context=ctx)
    try:
        ok = wait_for(
            lambda: {"pze_stream", "latency_emulator"} <= {n for n, _ in node.get_node_names_and_namespaces()},
            timeout=60.0,
        )
        assert ok, "composed nodes never appeared"
    finally:
        code = stop_process(proc)
        node.destroy_node()
        rclpy.try_shutdown(context=ctx)
    assert code == 0, out_path.read_text()


def test_a_dead_node_is_respawned_up_to_its_limit_and_rejoins_the_graph(tmp_path):
    """kill -9 of a node with ``respawn: 1``: the runner restarts it (a new process, back in
    the graph with its subscription); a second death exhausts the limit and fails the graph
    (unless it was killed on purpose, which is then reported as such)."""
    spec = dict(RELAY)
    spec["nodes"] = [{**RELAY["nodes"][0], "respawn": 1}, RELAY["nodes"][1]]
    g = parse_graph(spec)
    assert g.node("pze_stream").respawn == 1
    with GraphRunner(g, tmp_path) as runner:
        from rsc_common.qos import SENSOR
        from rsc_msgs.msg import PzeChunk

        runner.probe.create_publisher(PzeChunk, "tactile/pze/raw", SENSOR)
        runner.wait_connected(timeout=60.0)
        proc = next(p for p in runner.procs if p.name == "pze_stream")
        first_pid = proc.proc.pid

        def endpoints() -> set[bytes]:
            return {bytes(i.endpoint_gid) for i in runner.probe.get_subscriptions_info_by_topic("/tactile/pze/raw")}

        old = endpoints()
        assert old
        runner.kill("pze_stream")
        runner.respawn_dead()
        assert proc.proc.pid != first_pid and proc.respawns_left == 0 and proc.exits == [-9]
        # Back in the graph: a subscription endpoint the killed process did not have (the
        # killed one may linger in discovery until its lease ends).
        from rsc_common.processes import wait_for

        assert wait_for(lambda: bool(endpoints() - old), 60.0, spin=lambda: runner.spin_once(0.05))
        assert runner.run(timeout=0.3) == "timeout"  # no failure reported for the respawned node
        proc.proc.kill()
        proc.proc.wait()
        with pytest.raises(GraphError, match="pze_stream failed"):
            runner.run(timeout=5.0)
    assert "respawning (0 respawns left)" in (tmp_path / "pze_stream.log").read_text()


def test_graph_refuses_a_negative_respawn():
    spec = dict(RELAY)
    spec["nodes"] = [{**RELAY["nodes"][0], "respawn": -1}, RELAY["nodes"][1]]
    with pytest.raises(ValueError, match="respawn"):
        parse_graph(spec)
