"""Graph configurations parse, validate and turn into `ros2 run` command lines."""

from __future__ import annotations

import pytest

from rsc_bringup.graph import graphs_dir, load_graph, parse_graph


def test_shipped_graphs_load_and_name_installed_executables():
    from rsc_common.processes import executable_path

    names = sorted(p.stem for p in graphs_dir().glob("*.yaml"))
    assert "closed_loop" in names and "detection" in names
    for name in names:
        g = load_graph(name)
        for n in g.nodes:
            assert executable_path(n.package, n.executable).is_file()


def test_ros_args_and_params_file():
    g = parse_graph({
        "use_sim_time": True,
        "nodes": [{"package": "p", "executable": "e", "name": "x", "namespace": "left",
                   "parameters": {"a": 1}, "remappings": {"joint_states": "/hand/js"}}],
    })
    n = g.nodes[0]
    assert n.fqn == "/left/x"
    args = n.ros_args()
    assert args[:2] == ["-r", "__node:=x"] and "__ns:=/left" in args and "joint_states:=/hand/js" in args
    assert g.params_yaml() == {"/left/x": {"ros__parameters": {"a": 1, "use_sim_time": True}}}


def test_overrides_are_parsed_as_yaml_and_validated():
    g = load_graph("closed_loop").with_overrides(["sim_bridge.seed=5", "internal_force_controller.mode=uniform"])
    assert g.node("sim_bridge").parameters["seed"] == 5
    assert g.node("internal_force_controller").parameters["mode"] == "uniform"
    # YAML 1.1 would read "off" as False; a mode named off must stay a string.
    g2 = g.with_overrides(["internal_force_controller.mode=off", "sim_bridge.exit_on_end=false"])
    assert g2.node("internal_force_controller").parameters["mode"] == "off"
    assert g2.node("sim_bridge").parameters["exit_on_end"] is False
    with pytest.raises(ValueError, match=r"node\.param=value"):
        g.with_overrides(["seed=5"])
    with pytest.raises(KeyError, match="no node 'nobody'"):
        g.with_overrides(["nobody.x=1"])


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({}, "needs a 'nodes' list"),
        ({"nodes": [{"package": "p"}]}, "needs 'package' and 'executable'"),
        ({"nodes": [{"package": "p", "executable": "e", "colour": 1}]}, "unknown keys"),
        ({"nodes": [{"package": "p", "executable": "e"}, {"package": "q", "executable": "e"}]}, "duplicate node names"),
        ({"nodes": [{"package": "p", "executable": "e", "parameters": [1]}]}, "must be a mapping"),
    ],
)
def test_bad_graphs_are_refused_with_reason(data, message):
    with pytest.raises(ValueError, match=message):
        parse_graph(data)


def test_unknown_graph_name_lists_shipped_ones():
    with pytest.raises(FileNotFoundError, match="closed_loop"):
        load_graph("no_such_graph")
