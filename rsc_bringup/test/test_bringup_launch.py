"""The launch files start what the graph runner starts: same nodes, parameters, remappings,
respawn and required behaviour (the real ``launch`` packages are not installable here: the
Python launch description is built against recording stand-ins of their classes; the XML
one is parsed), and the XML file is the rendering of the current graph YAML (no drift)."""

from __future__ import annotations

import runpy
import sys
import types
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
import yaml

from rsc_bringup.graph import load_graph
from rsc_bringup.launch_description import ARGUMENTS, resolve, xml_launch

LAUNCH_DIR = Path(__file__).resolve().parent.parent / "launch"


class _Recorded:
    def __init__(self, *args, **kwargs):
        self.args, self.kwargs = args, kwargs


class _LaunchConfiguration:
    def __init__(self, name):
        self.name = name

    def perform(self, context):
        return context[self.name]


@pytest.fixture
def stand_ins(monkeypatch):
    """Minimal ``launch`` / ``launch_ros`` modules that record what the description builds."""
    launch = types.ModuleType("launch")
    launch.LaunchDescription = type("LaunchDescription", (_Recorded,), {})
    actions = types.ModuleType("launch.actions")
    for name in ("DeclareLaunchArgument", "OpaqueFunction", "Shutdown"):
        setattr(actions, name, type(name, (_Recorded,), {}))
    subs = types.ModuleType("launch.substitutions")
    subs.LaunchConfiguration = _LaunchConfiguration
    launch_ros = types.ModuleType("launch_ros")
    ros_actions = types.ModuleType("launch_ros.actions")
    ros_actions.Node = type("Node", (_Recorded,), {})
    for mod in (launch, actions, subs, launch_ros, ros_actions):
        monkeypatch.setitem(sys.modules, mod.__name__, mod)
    launch.actions, launch.substitutions, launch_ros.actions = actions, subs, ros_actions


def _launch_nodes(graph: str, **args):
    desc = runpy.run_path(str(LAUNCH_DIR / f"{graph}.launch.py"))["generate_launch_description"]()
    entities = desc.args[0]
    declared = {e.args[0] if e.args else e.kwargs.get("name") for e in entities if type(e).__name__ == "DeclareLaunchArgument"}
    assert declared == set(ARGUMENTS)
    (opaque,) = [e for e in entities if type(e).__name__ == "OpaqueFunction"]
    context = {k: args.get(k, d) for k, (d, _) in ARGUMENTS.items()}
    return opaque.kwargs["function"](context)


@pytest.mark.parametrize("graph", ["closed_loop", "detection"])
def test_python_launch_builds_the_graph_runners_nodes(stand_ins, graph):
    g = load_graph(graph)
    nodes = {n.kwargs["name"]: n.kwargs for n in _launch_nodes(graph)}
    assert list(nodes) == [n.name for n in g.nodes]
    params = g.params_yaml()
    for spec in g.nodes:
        kw = nodes[spec.name]
        assert (kw["package"], kw["executable"]) == (spec.package, spec.executable)
        assert kw["parameters"] == [params[spec.fqn]["ros__parameters"]]
        assert dict(kw["remappings"]) == spec.remappings
        assert kw["respawn"] == (spec.respawn > 0)
        if spec.respawn:
            assert kw["respawn_max_retries"] == spec.respawn and kw["respawn_delay"] == spec.respawn_delay
        assert ("on_exit" in kw) == spec.required


def test_launch_arguments_are_the_graph_runners_overrides(stand_ins):
    nodes = {n.kwargs["name"]: n.kwargs for n in _launch_nodes(
        "closed_loop", scenario="distal2_2to6N", seed="4", mode="uniform", namespace="left", record="/tmp/bag",
        use_sim_time="false", time_mode="realtime", viz="true")}
    assert nodes["grasp_viz"]["namespace"] == "left"
    bridge = nodes["sim_bridge"]["parameters"][0]
    assert bridge["scenario"] == "distal2_2to6N" and bridge["seed"] == 4 and bridge["time_mode"] == "realtime"
    assert bridge["sync_period"] == 0.0
    assert nodes["internal_force_controller"]["parameters"][0]["mode"] == "uniform"
    assert all(kw["namespace"] == "left" for kw in nodes.values())
    assert nodes["recorder"]["parameters"][0]["output"] == "/tmp/bag"
    assert nodes["pze_stream"]["parameters"][0].get("use_sim_time", False) is False
    expected = resolve("closed_loop", {"scenario": "distal2_2to6N", "seed": "4", "mode": "uniform"})
    assert expected.node("sim_bridge").parameters["scenario"] == "distal2_2to6N"
    # Realtime: the lockstep QoS and waits are gone from every node, the recorder's included.
    for kw in nodes.values():
        assert not [k for k in kw["parameters"][0] if k.startswith("qos_overrides.") or k.endswith("_wait")], kw["name"]


def test_the_recorder_takes_the_qos_of_the_graphs_publishers():
    """Lockstep: reliable and transient local where the graph's writers are, so the bag holds
    every message from the first; a graph without overrides keeps the recorder's own QoS."""
    rec = resolve("closed_loop", {"record": "/tmp/bag"}).node("recorder").parameters
    for topic in ("/tactile/pze/raw", "/tactile/pze/features", "/joint_states", "/slip/state", "/contacts"):
        assert rec[f"qos_overrides.{topic}.subscription.reliability"] == "reliable", topic
        assert rec[f"qos_overrides.{topic}.subscription.durability"] == "transient_local", topic
    plain = resolve("detection", {"record": "/tmp/bag"}).node("recorder").parameters
    assert not [k for k in plain if k.startswith("qos_overrides.")], plain


@pytest.mark.parametrize("graph", ["closed_loop", "detection"])
def test_pze_input_raw_launches_the_detector_on_the_raw_pze_without_pze_stream(stand_ins, graph):
    nodes = {n.kwargs["name"]: n.kwargs for n in _launch_nodes(graph, pze_input="raw", record="/tmp/bag")}
    assert "pze_stream" not in nodes and "slip_detector" in nodes
    det = nodes["slip_detector"]["parameters"][0]
    assert det["pze_input"] == "raw" and det["publish_features"] is True  # recorded: the bag keeps the frames
    # The recorder still finds the frames' writer (now slip_detector) with the graph's QoS.
    rec = resolve(graph, {"pze_input": "raw", "record": "/tmp/bag"})
    two = resolve(graph, {"record": "/tmp/bag"})
    assert rec.node("recorder").parameters == two.node("recorder").parameters
    assert not resolve(graph, {"pze_input": "raw"}).node("slip_detector").parameters["publish_features"]
    with pytest.raises(ValueError, match="pze_input"):
        resolve(graph, {"pze_input": "chunks"})


@pytest.mark.parametrize("graph", ["closed_loop", "detection"])
def test_xml_launch_is_the_rendering_of_the_graph_yaml(graph):
    path = LAUNCH_DIR / f"{graph}.launch.xml"
    assert path.read_text() == xml_launch(graph), (
        f"{path.name} is out of date with graphs/{graph}.yaml: run python -m rsc_bringup.launch_description")
    root = ET.parse(path).getroot()
    g = load_graph(graph)
    xml_nodes = {n.get("name"): n for n in root.iter("node")}
    assert list(xml_nodes) == [n.name for n in g.nodes]
    params = g.params_yaml()
    for spec in g.nodes:
        e = xml_nodes[spec.name]
        assert (e.get("pkg"), e.get("exec")) == (spec.package, spec.executable)
        got = {p.get("name"): p.get("value") for p in e.iter("param")}
        want = params[spec.fqn]["ros__parameters"]
        assert set(got) == set(want)
        for key, value in want.items():
            if got[key].startswith("$(var "):
                continue
            # launch_ros reads a param value as YAML: it must come back as the graph's value.
            assert yaml.safe_load(got[key]) == value, (spec.name, key, got[key])
        assert {r.get("from"): r.get("to") for r in e.iter("remap")} == spec.remappings
        assert (e.get("respawn") == "true") == (spec.respawn > 0)
        assert (e.get("on_exit") == "shutdown") == spec.required
