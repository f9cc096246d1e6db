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
        respawn: 3              # restart it when it dies, at most this many times (default 0)
        respawn_delay: 0.0      # [s] wall time before a restart (default 0)
        prefix: ""              # prepended to the command line, as launch_ros' prefix (e.g. "ip netns exec hand")
    connections:                # topics that must have a publisher AND a subscriber
      - /tactile/pze/raw        # before the graph counts as connected
      - /slip/state

Parameters may be overridden with ``node.param=value`` strings (value parsed as YAML).

A malformed file, an unknown key, node or ``--set`` item raises
:class:`rsc_common.errors.ConfigError` (a ``ValueError``) naming it;
:func:`check_parameters` refuses parameter names a node does not declare (read from its
module's ``PARAMS`` table without importing it), before anything is started.
"""

from __future__ import annotations

import ast
import copy
import importlib.util
from dataclasses import dataclass, field
from importlib.metadata import entry_points
from pathlib import Path
from typing import Any

import yaml

from rsc_common.errors import ConfigError, did_you_mean
from rsc_description.paths import shipped_path

#: Parameters every rclpy node declares itself, and prefixes of legitimate undeclared
#: overrides (QoS overrides, declared when the publisher or subscription is created).
RCLPY_PARAMETERS = ("use_sim_time", "start_type_description_service")
LEGITIMATE_PREFIXES = ("qos_overrides.",)

_NODE_KEYS = ("package", "executable", "name", "namespace", "parameters", "remappings", "required",
              "respawn", "respawn_delay", "prefix")


class UnknownNode(ConfigError, KeyError):
    """A ``--set`` item or a lookup names no node of the graph (also a KeyError)."""

    __str__ = ValueError.__str__  # KeyError's would quote the message


@dataclass
class NodeSpec:
    package: str
    executable: str
    name: str
    namespace: str = ""
    parameters: dict[str, Any] = field(default_factory=dict)
    remappings: dict[str, str] = field(default_factory=dict)
    required: bool = False
    respawn: int = 0  # restarts after the process dies, at most (launch_ros: respawn + a limit)
    respawn_delay: float = 0.0  # [s] wall time before each restart
    prefix: str = ""  # shell words prepended to the command line (launch_ros: prefix)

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
        names = [n.name for n in self.nodes]
        raise UnknownNode(f"graph {self.name!r} has no node {name!r}{did_you_mean(name, names)}; nodes: {names}")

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
                raise ConfigError(f"--set {item!r} is not of the form node.param=value")
            try:
                value = yaml.safe_load(raw)
            except yaml.YAMLError as exc:
                raise ConfigError(f"--set {item!r}: the value is not valid YAML ({_yaml_problem(exc)})") from exc
            # YAML 1.1 reads off/on/yes/no as booleans: only true/false mean a bool here.
            if isinstance(value, bool) and raw.strip().lower() not in ("true", "false"):
                value = raw.strip()
            g.node(node_name).parameters[param] = value
        return g


def _yaml_problem(exc: yaml.YAMLError) -> str:
    mark = getattr(exc, "problem_mark", None)
    where = f"line {mark.line + 1}, column {mark.column + 1}: " if mark is not None else ""
    return where + str(getattr(exc, "problem", None) or exc)


def _as_str_dict(value: Any, what: str) -> dict[str, Any]:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ConfigError(f"{what} must be a mapping, got {type(value).__name__}")
    return {str(k): v for k, v in value.items()}


def parse_graph(data: dict[str, Any], source: str = "<graph>") -> GraphSpec:
    if not isinstance(data, dict) or "nodes" not in data:
        raise ConfigError(f"{source}: a graph needs a 'nodes' list")
    top = ("name", "use_sim_time", "nodes", "connections")
    for key in data:
        if key not in top:
            raise ConfigError(f"{source}: unknown key {key!r}{did_you_mean(str(key), top)}; known keys: {', '.join(top)}")
    if not isinstance(data["nodes"], list):
        raise ConfigError(f"{source}: 'nodes' must be a list, got {type(data['nodes']).__name__}")
    nodes: list[NodeSpec] = []
    for i, raw in enumerate(data["nodes"]):
        if not isinstance(raw, dict) or "package" not in raw or "executable" not in raw:
            raise ConfigError(f"{source}: node #{i} needs 'package' and 'executable'")
        unknown = sorted(str(k) for k in set(raw) - set(_NODE_KEYS))
        if unknown:
            raise ConfigError(f"{source}: node #{i} has unknown keys {unknown}{did_you_mean(unknown[0], _NODE_KEYS)}; "
                              f"known: {', '.join(_NODE_KEYS)}")
        nodes.append(
            NodeSpec(
                package=str(raw["package"]),
                executable=str(raw["executable"]),
                name=str(raw.get("name", raw["executable"])),
                namespace=str(raw.get("namespace", "")),
                parameters=_as_str_dict(raw.get("parameters"), f"{source}: node #{i} parameters"),
                remappings={k: str(v) for k, v in _as_str_dict(raw.get("remappings"), f"{source}: node #{i} remappings").items()},
                required=bool(raw.get("required", False)),
                respawn=int(raw.get("respawn", 0)),
                respawn_delay=float(raw.get("respawn_delay", 0.0)),
                prefix=str(raw.get("prefix", "")),
            )
        )
    for i, n in enumerate(nodes):
        if n.respawn < 0 or n.respawn_delay < 0:
            raise ConfigError(f"{source}: node #{i} ({n.name}): respawn and respawn_delay must be >= 0")
    names = [n.fqn for n in nodes]
    dup = {n for n in names if names.count(n) > 1}
    if dup:
        raise ConfigError(f"{source}: duplicate node names {sorted(dup)}")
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
        raise FileNotFoundError(f"no graph {str(name_or_path)!r}{did_you_mean(str(name_or_path), shipped)} "
                                f"(shipped graphs: {shipped})")
    try:
        data = yaml.safe_load(p.read_text())
    except yaml.YAMLError as exc:
        raise ConfigError(f"{p}: not valid YAML: {_yaml_problem(exc)}") from exc
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{p}: cannot read the graph: {exc}") from exc
    return parse_graph(data, str(p))


def declared_parameters(package: str, executable: str) -> tuple[str, ...] | None:
    """Names of the parameters ``package/executable`` declares, or None if unknown.

    Read from the ``PARAMS`` table (a literal tuple of ``ParamSpec("name", ...)`` and
    ``*specs_of(CoreConfig)``, whose names are the core dataclass's ``setting`` fields) of
    the module its console script runs, parsed, not imported (a node module may import
    torch or PyBullet). None when the module or the table cannot be read that way: the node
    then checks its overrides itself when it starts.
    """
    dist = package.replace("_", "-")
    module = None
    for ep in entry_points(group="console_scripts"):
        if ep.name == executable and ep.dist is not None and ep.dist.name.replace("_", "-") == dist:
            module = ep.module
            break
    if module is None:
        return None
    try:
        spec = importlib.util.find_spec(module)
        origin = spec.origin if spec is not None else None
        tree = ast.parse(Path(origin).read_text(encoding="utf-8")) if origin else None
    except (ImportError, OSError, SyntaxError, ValueError):
        return None
    if tree is None:
        return None
    for stmt in tree.body:
        target = stmt.targets[0] if isinstance(stmt, ast.Assign) and len(stmt.targets) == 1 else (
            stmt.target if isinstance(stmt, ast.AnnAssign) else None)
        if not (isinstance(target, ast.Name) and target.id == "PARAMS"):
            continue
        value = stmt.value
        if not isinstance(value, (ast.Tuple, ast.List)):
            return None
        names: list[str] = []
        for el in value.elts:
            if isinstance(el, ast.Starred):  # *specs_of(CoreConfig, ...): the core's settings
                generated = _generated_names(tree, el.value)
                if generated is None:
                    return None
                names += generated
                continue
            if not (isinstance(el, ast.Call) and getattr(el.func, "id", None) == "ParamSpec" and el.args
                    and isinstance(el.args[0], ast.Constant) and isinstance(el.args[0].value, str)):
                return None
            names.append(el.args[0].value)
        return tuple(names)
    return None


def _generated_names(tree: ast.Module, call: ast.expr) -> list[str] | None:
    """Parameter names of ``specs_of(Cls, only=..., exclude=...)`` in a node module: the
    fields of ``Cls`` declared with ``setting(...)`` (their ``param=`` name if given), read
    from the module that defines ``Cls`` (parsed, not imported). None if not readable."""
    if not (isinstance(call, ast.Call) and getattr(call.func, "id", None) == "specs_of" and call.args
            and isinstance(call.args[0], ast.Name)):
        return None
    cls = call.args[0].id
    try:
        opts = {k.arg: ast.literal_eval(k.value) for k in call.keywords}
    except ValueError:
        return None
    source = next((n.module for n in tree.body if isinstance(n, ast.ImportFrom) and n.module
                   and any(a.name == cls and a.asname is None for a in n.names)), None)
    try:
        spec = importlib.util.find_spec(source) if source else None
        origin = spec.origin if spec is not None else None
        mod = ast.parse(Path(origin).read_text(encoding="utf-8")) if origin else None
    except (ImportError, OSError, SyntaxError, ValueError):
        return None
    body = next((n.body for n in (mod.body if mod else []) if isinstance(n, ast.ClassDef) and n.name == cls), None)
    if body is None:
        return None
    names = []
    for st in body:
        if not (isinstance(st, ast.AnnAssign) and isinstance(st.target, ast.Name) and isinstance(st.value, ast.Call)
                and getattr(st.value.func, "id", None) == "setting"):
            continue
        field = st.target.id
        if field in opts.get("exclude", ()) or ("only" in opts and field not in opts["only"]):
            continue
        param = next((k.value.value for k in st.value.keywords if k.arg == "param" and isinstance(k.value, ast.Constant)),
                     None)
        names.append(param or field)
    return names


def check_parameters(graph: GraphSpec) -> None:
    """Refuse a parameter (graph file or ``--set``) that its node does not declare.

    Raises
    ------
    ConfigError
        ``node sim_bridge: unknown parameter 'sceanrio' (did you mean 'scenario'?)``.
    """
    for n in graph.nodes:
        declared = declared_parameters(n.package, n.executable)
        if declared is None:
            continue
        known = (*declared, *RCLPY_PARAMETERS)
        for p in n.parameters:
            if p not in known and not p.startswith(LEGITIMATE_PREFIXES):
                raise ConfigError(
                    f"graph {graph.name!r}: node {n.name} ({n.package}/{n.executable}): unknown parameter "
                    f"{p!r}{did_you_mean(p, declared)}"
                )


def as_streamed(g: GraphSpec) -> GraphSpec:
    """The graph with its lockstep QoS overrides and waits removed: each node's own QoS, sensor
    streams best effort, as a hand's driver streams them (what the graph cannot take is
    lost and counted, not queued)."""
    for n in g.nodes:
        n.parameters = {k: v for k, v in n.parameters.items()
                        if not k.startswith("qos_overrides.") and k not in LOCKSTEP_ONLY}
    return g


#: The PzE layouts of the graph: two nodes (pze_stream -> tactile/pze/features ->
#: slip_detector), or slip_detector alone on the raw chunks (:func:`as_fused`).
PZE_INPUTS = ("features", "raw")


def as_fused(g: GraphSpec, publish_features: bool = False) -> GraphSpec:
    """The graph without pze_stream: slip_detector takes ``tactile/pze/raw`` and makes the
    feature frames in its own process (``pze_input: raw``, the same frames and decisions;
    one process and the feature topic's ~1 600 messages a second fewer). pze_stream's QoS
    overrides of the raw input move to slip_detector (and of its output, which slip_detector
    then publishes, with ``publish_features``); the bridge waits for the raw chunks' reader
    instead of the features'."""
    stream = g.node("pze_stream")
    det = g.node("slip_detector")
    g.nodes = [n for n in g.nodes if n is not stream]
    feat, raw = "/tactile/pze/features", "/tactile/pze/raw"
    moved = {k: v for k, v in stream.parameters.items()
             if k.startswith(f"qos_overrides.{raw}.") or (publish_features and k.startswith(f"qos_overrides.{feat}."))}
    det.parameters = {**{k: v for k, v in det.parameters.items() if not k.startswith(f"qos_overrides.{feat}.")},
                      **moved, "pze_input": "raw", "publish_features": bool(publish_features)}
    if not publish_features:
        g.connections = [c for c in g.connections if c != feat]
    for n in g.nodes:
        waits = n.parameters.get("wait_for_subscribers")
        if isinstance(waits, list):
            n.parameters["wait_for_subscribers"] = list(dict.fromkeys(
                raw.lstrip("/") if w.lstrip("/") == feat.lstrip("/") else w for w in waits))
    return g


#: Parameters closed_loop.yaml sets for lockstep only (long pairing waits cost wall time there).
LOCKSTEP_ONLY = ("effort_wait", "model_wait", "joint_wait")
