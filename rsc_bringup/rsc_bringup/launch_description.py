"""``ros2 launch`` descriptions built from the graph files (one source of truth).

``launch/closed_loop.launch.py`` and ``launch/detection.launch.py`` call
:func:`generate` with their graph's name. At launch time the graph YAML is loaded with
:func:`rsc_bringup.graph.load_graph` (the file the graph runner and the experiments use),
the launch arguments are applied as overrides, and one ``launch_ros.actions.Node`` is
returned per graph node, with the same parameters, remappings, respawn policy and required
behaviour (a required node's exit shuts the launch down). So the launch files cannot
drift from the graph YAML.

:func:`xml_launch` renders the XML frontend equivalent (``launch/<graph>.launch.xml``,
generated, checked by a test to equal the rendering of the current YAML).

Launch arguments: ``scenario``, ``seed``, ``mode`` (the controller's), ``namespace``,
``use_sim_time``, ``record`` (a bag folder: adds the recorder node), ``time_mode``
(``lockstep`` | ``realtime``), ``viz`` (adds the grasp_viz node), ``pze_input`` (``raw``:
no pze_stream, slip_detector featurizes the raw PzE itself, :func:`rsc_bringup.graph.as_fused`).

``launch`` and ``launch_ros`` are imported only inside :func:`generate` (they are not
installable as wheels here; on a full Jazzy install they are).
"""

from __future__ import annotations

from typing import Any
from xml.sax.saxutils import quoteattr

from rsc_bag.recorder_node import GRAPH_TOPICS

from rsc_bringup.graph import PZE_INPUTS, GraphSpec, NodeSpec, as_fused, as_streamed, load_graph

#: Launch arguments: name -> (default, description).
ARGUMENTS: dict[str, tuple[str, str]] = {
    "scenario": ("", "Scenario of the simulator (name or YAML path); empty: the graph's."),
    "seed": ("", "Seed of the scenario's random draws; empty: the graph's."),
    "mode": ("", "Controller mode: internal_force, uniform or off; empty: the graph's."),
    "namespace": ("", "Namespace of every node (two hands side by side)."),
    "use_sim_time": ("", "true/false for every node but the simulator; empty: the graph's."),
    "record": ("", "Record the graph's topics into this bag folder; empty: no recording."),
    "time_mode": ("", "lockstep or realtime; empty: the graph's."),
    "viz": ("false", "true: add the grasp_viz node (MarkerArray on viz/grasp for RViz / Foxglove)."),
    "pze_input": ("", "raw: no pze_stream; slip_detector featurizes the raw PzE in its own process (one process "
                      "fewer, the same decisions); features or empty: the graph's two nodes."),
}


def overrides_from(args: dict[str, str], graph: GraphSpec) -> list[str]:
    """``node.param=value`` overrides of the non-empty launch arguments that apply to ``graph``."""
    names = {n.name for n in graph.nodes}
    out = []
    if args.get("scenario") and "sim_bridge" in names:
        out.append(f"sim_bridge.scenario={args['scenario']}")
    if args.get("seed") and "sim_bridge" in names:
        out.append(f"sim_bridge.seed={int(args['seed'])}")
    if args.get("time_mode") and "sim_bridge" in names:
        out.append(f"sim_bridge.time_mode={args['time_mode']}")
        if args["time_mode"] == "realtime":
            out.append("sim_bridge.sync_period=0.0")
    if args.get("mode") and "internal_force_controller" in names:
        out.append(f"internal_force_controller.mode={args['mode']}")
    return out


def resolve(graph_name: str, args: dict[str, str]) -> GraphSpec:
    """The graph with the launch arguments applied (what the launch starts)."""
    g = load_graph(graph_name)
    g = g.with_overrides(overrides_from(args, g))
    if args.get("use_sim_time"):
        g.use_sim_time = args["use_sim_time"].strip().lower() == "true"
    pze_input = args.get("pze_input", "").strip()
    if pze_input and pze_input not in PZE_INPUTS:
        raise ValueError(f"launch argument pze_input must be one of {PZE_INPUTS} or empty, got {pze_input!r}")
    if pze_input == "raw" and {"pze_stream", "slip_detector"} <= {n.name for n in g.nodes}:
        g = as_fused(g, publish_features=bool(args.get("record")))  # a bag keeps the feature topic
    if args.get("record"):
        g.nodes.append(recorder_node(args["record"], g))
    if args.get("time_mode") == "realtime":
        g = as_streamed(g)
    if args.get("viz", "").strip().lower() == "true":
        g.nodes.append(NodeSpec("rsc_bringup", "grasp_viz", "grasp_viz"))
    if args.get("namespace"):
        for n in g.nodes:
            n.namespace = args["namespace"]
    return g


def recorder_node(output: str, g: GraphSpec) -> NodeSpec:
    """The recorder of graph ``g``'s topics into the bag folder ``output``.

    A topic whose publisher in ``g`` is overridden reliable and transient local (the lockstep
    graph's) is subscribed alike, so a lockstep bag holds every message the loop saw, from
    the first (best effort loses some while the recorder writes; a volatile reader misses
    what its writer sent before they matched). Any other keeps the recorder's own QoS, which
    matches its publishers. :func:`rsc_bringup.graph.as_streamed` strips the
    overrides in realtime with the rest. Log times are on the wall clock, as
    ``ros2 bag record`` does by default: sim time is 0 until the first /clock, which would
    reorder the bag's first messages.
    """
    params: dict[str, Any] = {"output": output, "use_sim_time": False}
    for topic, _, _ in GRAPH_TOPICS:
        prefix = f"qos_overrides.{topic}.publisher."
        for n in g.nodes:
            if n.parameters.get(prefix + "reliability") == "reliable":
                params[f"qos_overrides.{topic}.subscription.reliability"] = "reliable"
            if n.parameters.get(prefix + "durability") == "transient_local":
                params[f"qos_overrides.{topic}.subscription.durability"] = "transient_local"
    return NodeSpec("rsc_bag", "recorder", "recorder", parameters=params)


def node_parameters(g: GraphSpec, n: NodeSpec) -> dict[str, Any]:
    """The node's parameters as the graph runner gives them (use_sim_time included)."""
    return g.params_yaml()[n.fqn]["ros__parameters"]


def generate(graph_name: str) -> Any:
    """The ``LaunchDescription`` of a shipped graph (see the module docstring)."""
    from launch import LaunchDescription
    from launch.actions import DeclareLaunchArgument, OpaqueFunction, Shutdown
    from launch.substitutions import LaunchConfiguration
    from launch_ros.actions import Node

    def nodes(context: Any) -> list[Any]:
        args = {k: LaunchConfiguration(k).perform(context) for k in ARGUMENTS}
        g = resolve(graph_name, args)
        out = []
        for n in g.nodes:
            kw: dict[str, Any] = dict(
                package=n.package, executable=n.executable, name=n.name, namespace=n.namespace or None,
                parameters=[node_parameters(g, n)], remappings=list(n.remappings.items()), output="screen",
                respawn=n.respawn > 0,
            )
            if n.respawn > 0:
                kw.update(respawn_delay=n.respawn_delay, respawn_max_retries=n.respawn)
            if n.prefix:
                kw["prefix"] = n.prefix
            if n.required:
                kw["on_exit"] = Shutdown(reason=f"required node {n.name} exited")
            out.append(Node(**kw))
        return out

    return LaunchDescription([
        *[DeclareLaunchArgument(k, default_value=d, description=text) for k, (d, text) in ARGUMENTS.items()],
        OpaqueFunction(function=nodes),
    ])


def _xml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        return repr(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(f"'{x}'" if isinstance(x, str) else _xml_value(x) for x in v) + "]"
    return str(v)


def xml_launch(graph_name: str) -> str:
    """The XML launch file of a shipped graph: its nodes, parameters, remappings, respawn
    and required behaviour; the launch arguments scenario, seed, mode and namespace."""
    g = load_graph(graph_name)
    lines = ['<?xml version="1.0"?>',
             f"<!-- Generated from rsc_bringup/graphs/{graph_name}.yaml by rsc_bringup.launch_description"
             " (python -m rsc_bringup.launch_description); do not edit. -->",
             "<launch>"]
    names = {n.name for n in g.nodes}
    used = {"namespace"}
    if "sim_bridge" in names:
        used |= {"scenario", "seed"}
    if "internal_force_controller" in names:
        used.add("mode")
    for k in ARGUMENTS:
        if k not in used:
            continue
        default = {"scenario": g.node("sim_bridge").parameters.get("scenario", "") if "sim_bridge" in names else "",
                   "seed": str(g.node("sim_bridge").parameters.get("seed", 0)) if "sim_bridge" in names else "",
                   "mode": g.node("internal_force_controller").parameters.get("mode", "internal_force")
                   if "internal_force_controller" in names else "",
                   "namespace": ""}[k]
        lines.append(f"  <arg name={quoteattr(k)} default={quoteattr(str(default))} "
                     f"description={quoteattr(ARGUMENTS[k][1])}/>")
    for n in g.nodes:
        attrs = [f"pkg={quoteattr(n.package)}", f"exec={quoteattr(n.executable)}", f"name={quoteattr(n.name)}",
                 'namespace="$(var namespace)"', 'output="screen"']
        if n.respawn > 0:
            attrs += ['respawn="true"', f'respawn_delay="{n.respawn_delay!r}"', f'respawn_max_retries="{n.respawn}"']
        if n.required:
            attrs.append('on_exit="shutdown"')
        lines.append(f"  <node {' '.join(attrs)}>")
        params = node_parameters(g, n)
        for key, value in params.items():
            if n.name == "sim_bridge" and key in ("scenario", "seed"):
                value = f"$(var {key})"
            elif n.name == "internal_force_controller" and key == "mode":
                value = "$(var mode)"
            else:
                value = _xml_value(value)
            lines.append(f"    <param name={quoteattr(key)} value={quoteattr(value)}/>")
        for src, dst in n.remappings.items():
            lines.append(f"    <remap from={quoteattr(src)} to={quoteattr(dst)}/>")
        lines.append("  </node>")
    lines.append("</launch>")
    return "\n".join(lines) + "\n"


def main() -> None:
    """Rewrite ``launch/<graph>.launch.xml`` for every shipped graph."""
    from pathlib import Path

    from rsc_bringup.graph import graphs_dir

    out_dir = Path(__file__).resolve().parent.parent / "launch"
    out_dir.mkdir(exist_ok=True)
    for p in sorted(graphs_dir().glob("*.yaml")):
        (out_dir / f"{p.stem}.launch.xml").write_text(xml_launch(p.stem))
        print(f"wrote {out_dir / (p.stem + '.launch.xml')}")


if __name__ == "__main__":
    main()
