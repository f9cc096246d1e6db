"""Declarative graph configurations (ROS-free).

A graph file is YAML::

    name: closed_loop
    use_sim_time: true          # every node gets use_sim_time (from the bridge's /clock)
    nodes:
      - package: rsc_sim_bridge
        executable: sim_bridge
        name: sim_bridge        # node name (default: the executable)
        namespace: ""           # optional
        parameters: {scenario: tri_asym_10N, time_mode: lockstep}
        remappings: {joint_states: /hand/joint_states}
        required: true          # the graph ends when this node exits (default false)
    connections:                # topics that must have a publisher AND a subscriber
      - /tactile/pze/raw        # before the graph counts as connected
      - /slip/state

Parameters may be overridden with ``node.param=value`` strings (value parsed as YAML).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from rsc_description.paths import shipped_path


@dataclass
class NodeSpec:
    package: str
    executable: str
    name: str
    namespace: str = ""
    parameters: dict[str, Any] = field(default_factory=dict)
    remappings: dict[str, str] = field(default_factory=dict)
    required: bool = False

    @property
    def fqn(self) -> str:
        ns = self.namespace.strip("/")
        return f"/{ns}/{self.name}" if ns else f"/{self.name}"

    def ros_args(self, params_file: Path | None = None) -> list[str]:
        """The ``--ros-args`` part of the command line (without the flag itself)."""
        args = ["-r", f"__node:={self.name}"]
        if self.namespace:
            args += ["-r", f"__ns:=/{self.namespace.strip('/')}"]
        for src, dst in self.remappings.items():
            args += ["-r", f"{src}:={dst}"]
        if params_file is not None:
            args += ["--params-file", str(params_file)]
        return args


@dataclass
class GraphSpec:
    name: str
    nodes: list[NodeSpec]
    connections: list[str] = field(default_factory=list)
    use_sim_time: bool = False

    def node(self, name: str) -> NodeSpec:
        for n in self.nodes:
            if n.name == name:
                return n
        raise KeyError(f"graph {self.name!r} has no node {name!r}; nodes: {[n.name for n in self.nodes]}")

    def params_yaml(self) -> dict[str, Any]:
        """rosparam-style mapping ``{fqn: {ros__parameters: {...}}}`` for every node."""
        out: dict[str, Any] = {}
        for n in self.nodes:
            params = dict(n.parameters)
            if self.use_sim_time:
                params.setdefault("use_sim_time", True)
            out[n.fqn] = {"ros__parameters": params}
        return out

    def with_overrides(self, overrides: list[str]) -> GraphSpec:
        """A copy with ``node.param=value`` overrides applied (value parsed as YAML)."""
        g = copy.deepcopy(self)
        for item in overrides:
            key, sep, raw = item.partition("=")
            node_name, dot, param = key.partition(".")
            if not sep or not dot or not param:
                raise ValueError(f"override {item!r} is not of the form node.param=value")
            value = yaml.safe_load(raw)
            # YAML 1.1 reads off/on/yes/no as booleans: only true/false mean a bool here.
            if isinstance(value, bool) and raw.strip().lower() not in ("true", "false"):
                value = raw.strip()
            g.node(node_name).parameters[param] = value
        return g


def _as_str_dict(value: Any, what: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ValueError(f"{what} must be a mapping, got {type(value).__name__}")
    return {str(k): v for k, v in value.items()}


def parse_graph(data: dict[str, Any], source: str = "<graph>") -> GraphSpec:
    if not isinstance(data, dict) or "nodes" not in data:
        raise ValueError(f"{source}: a graph needs a 'nodes' list")
    nodes: list[NodeSpec] = []
    for i, raw in enumerate(data["nodes"]):
        if not isinstance(raw, dict) or "package" not in raw or "executable" not in raw:
            raise ValueError(f"{source}: node #{i} needs 'package' and 'executable'")
        unknown = set(raw) - {"package", "executable", "name", "namespace", "parameters", "remappings", "required"}
        if unknown:
            raise ValueError(f"{source}: node #{i} has unknown keys {sorted(unknown)}")
        nodes.append(
            NodeSpec(
                package=str(raw["package"]),
                executable=str(raw["executable"]),
                name=str(raw.get("name", raw["executable"])),
                namespace=str(raw.get("namespace", "")),
                parameters=_as_str_dict(raw.get("parameters"), f"{source}: node #{i} parameters"),
                remappings={k: str(v) for k, v in _as_str_dict(raw.get("remappings"), f"{source}: node #{i} remappings").items()},
                required=bool(raw.get("required", False)),
            )
        )
    names = [n.fqn for n in nodes]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ValueError(f"{source}: duplicate node names {sorted(dup)}")
    return GraphSpec(
        name=str(data.get("name", Path(source).stem)),
        nodes=nodes,
        connections=[str(c) for c in data.get("connections", [])],
        use_sim_time=bool(data.get("use_sim_time", False)),
    )


def graphs_dir() -> Path:
    """Folder of the shipped graph configurations (installed share, else source)."""
    return shipped_path("rsc_bringup", "graphs", Path(__file__).resolve().parent.parent)


def load_graph(name_or_path: str | Path) -> GraphSpec:
    """Load a shipped graph by name (``closed_loop``) or any YAML file by path."""
    p = Path(name_or_path)
    if not p.suffix:
        p = graphs_dir() / f"{name_or_path}.yaml"
    if not p.is_file():
        shipped = sorted(x.stem for x in graphs_dir().glob("*.yaml"))
        raise FileNotFoundError(f"no graph {str(name_or_path)!r} (shipped graphs: {shipped})")
    return parse_graph(yaml.safe_load(p.read_text()), str(p))
