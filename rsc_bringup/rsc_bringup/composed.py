"""Run a whole graph in ONE process, all nodes on one executor (composition).

The node classes are found through the packages' console-script entry points (the
module that ``lib/<pkg>/<exe>`` runs); parameters come from the same rosparam file as the
multi-process runner, and remappings become node-targeted ``-r node:from:=to`` arguments.
"""

from __future__ import annotations

import importlib
import inspect
from importlib.metadata import entry_points
from pathlib import Path

import rclpy
import yaml
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node

from rsc_bringup.graph import GraphSpec, NodeSpec
from rsc_common.node_runtime import profiled, release_frozen, spin, start_rclpy, stop_signals_held
from rsc_common.params import ParameterRefused


def node_class(spec: NodeSpec) -> type[Node]:
    """The Node subclass that ``spec.package/spec.executable`` instantiates."""
    dist = spec.package.replace("_", "-")
    for ep in entry_points(group="console_scripts"):
        if ep.name == spec.executable and ep.dist is not None and ep.dist.name.replace("_", "-") == dist:
            module = importlib.import_module(ep.module)
            classes = [
                c for _, c in inspect.getmembers(module, inspect.isclass)
                if issubclass(c, Node) and c is not Node and c.__module__ == module.__name__
            ]
            if len(classes) != 1:
                raise LookupError(f"{ep.module} defines {len(classes)} Node classes; cannot compose it")
            return classes[0]
    raise LookupError(f"no console script {spec.executable!r} in package {spec.package!r}")


def global_args(graph: GraphSpec, params_file: Path) -> list[str]:
    args = ["--ros-args", "--params-file", str(params_file)]
    for spec in graph.nodes:
        for src, dst in spec.remappings.items():
            args += ["-r", f"{spec.name}:{src}:={dst}"]
    return args


def run_composed(graph: GraphSpec, work_dir: Path) -> int:
    """Spin every node of ``graph`` on one executor until SIGINT or a required node ends."""
    work_dir.mkdir(parents=True, exist_ok=True)
    params = work_dir / "params.yaml"
    params.write_text(yaml.safe_dump(graph.params_yaml(), sort_keys=False))
    classes = [(spec, node_class(spec)) for spec in graph.nodes]
    nodes: list[Node] = []
    try:
        with stop_signals_held():
            executor = start_rclpy(global_args(graph, params))
            for spec, cls in classes:
                try:
                    node = cls()
                except ParameterRefused as exc:
                    print(f"[rsc] {spec.name} refused to start: {exc}", flush=True)
                    return 2
                nodes.append(node)
                if node.get_name() != spec.name or node.get_namespace().strip("/") != spec.namespace.strip("/"):
                    raise LookupError(
                        f"composed mode keeps default node names: {spec.package}/{spec.executable} is "
                        f"{node.get_fully_qualified_name()!r}, the graph calls it {spec.fqn!r}"
                    )
        for n in nodes:
            executor.add_node(n)
        with profiled("composed"):
            spin(executor, nodes)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        for n in nodes:
            n.destroy_node()
        rclpy.try_shutdown()
        nodes.clear()
        node = executor = None
        release_frozen()  # the QP of a destroyed controller, freed before the interpreter exits
    return 0
