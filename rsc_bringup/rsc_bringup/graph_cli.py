"""``rsc graph ...``: list, show and run graph configurations."""

from __future__ import annotations

import argparse
import re
import sys
import tempfile
import time
from pathlib import Path

import yaml

from rsc_bringup.graph import check_parameters, graphs_dir, load_graph
from rsc_common.errors import exits_on_config_error, report

#: How a node's refusal line starts (rsc_common.node_runtime.REFUSED; not imported here:
#: that module imports rclpy).
_REFUSED = "[rsc] refused to start: "


def refusal_of(runner: object) -> str | None:
    """``"<node>: <reason>"`` of the first node of ``runner`` (a GraphRunner) that exited
    with code 2 (a refused configuration), from the refusal line of its log; else None."""
    for p in getattr(runner, "procs", []):
        if p.proc.poll() != 2:
            continue
        try:
            lines = p.log.read_text(errors="replace").splitlines()
        except OSError:
            lines = []
        why = next((ln[len(_REFUSED):] for ln in reversed(lines) if ln.startswith(_REFUSED)), "exit code 2")
        return f"{p.name}: {why}"
    return None


def refusal_in(message: str) -> str | None:
    """``"<node>: <reason>"`` from a GraphError message whose node exited with code 2
    (the runner quotes each failed node's last log lines); else None."""
    m = re.search(r"^(\S+) [^\n]*\(exit code 2\)", message, re.MULTILINE)
    if m is None:
        return None
    why = next((ln[len(_REFUSED):] for ln in message.splitlines() if ln.startswith(_REFUSED)), "exit code 2")
    return f"{m.group(1)}: {why}"


@exits_on_config_error("rsc graph list")
def list_graphs(argv: list[str]) -> int:
    """List the shipped graph configurations."""
    argparse.ArgumentParser(prog="rsc graph list", description=list_graphs.__doc__).parse_args(argv)
    for p in sorted(graphs_dir().glob("*.yaml")):
        g = load_graph(p)
        print(f"{g.name:<16} {len(g.nodes)} nodes  {p}")
    return 0


@exits_on_config_error("rsc graph show")
def show(argv: list[str]) -> int:
    """Print a graph's nodes, parameters and remappings (after --set overrides)."""
    ap = argparse.ArgumentParser(prog="rsc graph show", description=show.__doc__)
    ap.add_argument("graph", help="shipped graph name or YAML path")
    ap.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE")
    a = ap.parse_args(argv)
    g = load_graph(a.graph).with_overrides(a.set)
    check_parameters(g)
    for n in g.nodes:
        print(f"{n.fqn}: {n.package}/{n.executable}{'  (required)' if n.required else ''}")
        print(f"    ros2 run {n.package} {n.executable} --ros-args {' '.join(n.ros_args())}")
    print(yaml.safe_dump(g.params_yaml(), sort_keys=False))
    return 0


@exits_on_config_error("rsc graph run")
class HealthBoard:
    """The newest /diagnostics verdict of every node, printed one line per node."""

    def __init__(self, period: float) -> None:
        self.period = period
        self.latest: dict[str, tuple[int, str]] = {}
        self._next = time.monotonic() + period

    def subscribe(self, probe) -> None:
        from diagnostic_msgs.msg import DiagnosticArray

        def on_diag(msg: DiagnosticArray) -> None:
            for st in msg.status:
                self.latest[st.name] = (st.level[0] if isinstance(st.level, bytes) else int(st.level), st.message)

        probe.create_subscription(DiagnosticArray, "/diagnostics", on_diag, 50)

    def print_all(self) -> None:
        from rsc_common.health import summary_line

        for name in sorted(self.latest):
            print("[rsc health] " + summary_line(name, *self.latest[name]), flush=True)

    def maybe_print(self) -> None:
        if self.period > 0 and time.monotonic() >= self._next:
            self._next = time.monotonic() + self.period
            self.print_all()


def run(argv: list[str]) -> int:
    """Run a graph: one process per node (default) or all nodes in one process (--composed)."""
    ap = argparse.ArgumentParser(prog="rsc graph run", description=run.__doc__)
    ap.add_argument("graph", help="shipped graph name or YAML path")
    ap.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE",
                    help="override a parameter (value parsed as YAML); repeatable")
    ap.add_argument("--composed", action="store_true", help="all nodes on one executor in this process")
    ap.add_argument("--timeout", type=float, default=None, help="stop after this many wall seconds")
    ap.add_argument("--connect-timeout", type=float, default=60.0, help="[s] to wait for the graph to connect")
    ap.add_argument("--log-dir", type=Path, default=None, help="node logs and params file (default: a temp dir)")
    ap.add_argument("--viz", action="store_true",
                    help="add the grasp_viz node: MarkerArray on viz/grasp for RViz / Foxglove")
    ap.add_argument("--health-period", type=float, default=5.0,
                    help="[s] print each node's /diagnostics verdict this often (one line per node; 0: never)")
    ap.add_argument("--isolate", action="store_true",
                    help="run in a free ROS domain of its own (default: the environment's ROS_DOMAIN_ID)")
    a = ap.parse_args(argv)
    # A bad graph file, --set item or parameter name: one line, exit code 2, nothing started.
    try:
        g = load_graph(a.graph).with_overrides(a.set)
        if a.viz:
            from rsc_bringup.graph import NodeSpec

            g.nodes.append(NodeSpec("rsc_bringup", "grasp_viz", "grasp_viz"))
        check_parameters(g)
    except (FileNotFoundError, ValueError, KeyError) as exc:
        return report("rsc graph run", exc)
    log_dir = a.log_dir or Path(tempfile.mkdtemp(prefix=f"rsc_{g.name}_"))
    if a.composed:
        from rsc_bringup.composed import run_composed

        return run_composed(g, log_dir)

    from rsc_bringup.runner import GraphError, GraphRunner
    from rsc_common.processes import DirInUse

    print(f"[rsc] starting {len(g.nodes)} nodes of {g.name!r}; logs in {log_dir}", flush=True)
    runner = GraphRunner(g, log_dir, isolate=a.isolate)
    health = HealthBoard(a.health_period)
    try:
        runner.start(before_launch=health.subscribe)
        took = runner.wait_connected(a.connect_timeout)
        print(f"[rsc] graph connected in {took:.1f} s", flush=True)
        why = runner.run(timeout=a.timeout, on_spin=health.maybe_print)
        print(f"[rsc] stopping: {why}", flush=True)
        health.print_all()
    except KeyboardInterrupt:
        print("[rsc] interrupted", flush=True)
    except DirInUse as exc:  # another run on the same --log-dir
        runner.stop()
        print(f"rsc graph run: {exc}", file=sys.stderr, flush=True)
        return 2
    except GraphError as exc:
        refused = refusal_of(runner)
        runner.stop()
        if refused is not None:
            # A node refused its configuration (a value, a file): its one line, exit code 2.
            print(f"rsc graph run: {refused}", file=sys.stderr, flush=True)
            return 2
        print(f"[rsc] graph failed:\n{exc}", file=sys.stderr, flush=True)
        return 1
    codes = runner.stop()
    print("[rsc] exit codes: " + ", ".join(f"{k}={v}" for k, v in codes.items()), flush=True)
    return 0 if all(c == 0 for c in codes.values()) else 1
