"""Start a graph as one process per node, exactly as ``ros2 run`` would, and supervise it.

The runner resolves every executable through the ament index (package prefix +
``lib/<package>/<executable>``), hands each its parameters in one rosparam file and its
remappings as ``-r`` arguments, waits until every node is in the graph and every listed
connection has a publisher and a subscriber, watches the processes, restarts a node that
dies when its spec allows (``respawn``: at most that many times, after
``respawn_delay``, as launch_ros' ``respawn`` does), and stops them with SIGINT, checking
their exit codes.
"""

from __future__ import annotations

import os
import shlex
import subprocess
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import rclpy
import yaml
from rclpy.context import Context
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node

from rsc_bringup.graph import GraphSpec
from rsc_common.processes import DirClaim, executable_path, stop_process


class GraphError(RuntimeError):
    """The graph could not be brought up or a node failed."""


@dataclass
class NodeProcess:
    name: str
    proc: subprocess.Popen
    log: Path
    required: bool
    cmd: list[str] | None = None
    respawns_left: int = 0
    respawn_delay: float = 0.0
    died_at: float | None = None  # [s] monotonic time its death was seen (respawn pending)
    exits: list[int] = field(default_factory=list)  # exit codes of earlier incarnations

    def tail(self, lines: int = 15) -> str:
        try:
            return "\n".join(self.log.read_text(errors="replace").splitlines()[-lines:])
        except OSError:
            return "(no log)"


class GraphRunner:
    """Run ``graph`` as separate processes; use as a context manager.

    Parameters
    ----------
    graph : GraphSpec
        What to start.
    log_dir : Path
        One log file per node and the generated parameter file go here. The runner claims
        it from :meth:`start` to :meth:`stop` (:class:`~rsc_common.processes.DirClaim`): a
        second runner on the same folder fails to start with ``DirInUse`` instead of
        launching its nodes on the first one's parameter file.
    probe : Node, optional
        A node (in its own context) used to observe the graph; one is created otherwise.
    isolate : bool
        Run the graph in a ROS domain of its own, reserved with domain_coordinator for
        the runner's lifetime, so other graphs on this machine cannot mix into it.
    """

    def __init__(self, graph: GraphSpec, log_dir: Path, probe: Node | None = None,
                 env: dict[str, str] | None = None, isolate: bool = False) -> None:
        self.graph = graph
        self.log_dir = Path(log_dir)
        self._claim = DirClaim(self.log_dir)
        self.env = env or os.environ.copy()
        self.env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
        self._domain_cm = None
        if isolate:
            if probe is not None:
                raise ValueError("isolate=True needs the runner's own probe (a given probe has its domain)")
            import domain_coordinator

            self._domain_cm = domain_coordinator.domain_id()
            self.env["ROS_DOMAIN_ID"] = str(self._domain_cm.__enter__())
        self.procs: list[NodeProcess] = []
        self.exit_codes: dict[str, int] = {}
        self.killed: set[str] = set()
        self._own_probe = probe is None
        self._ctx: Context | None = None
        self.probe = probe
        self.executor: SingleThreadedExecutor | None = None

    # -- lifecycle -------------------------------------------------------------------
    def __enter__(self) -> GraphRunner:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop()

    def start(self, before_launch: Callable[[Node], Any] | None = None) -> Any:
        """Create the probe, call ``before_launch(probe)`` (subscribe there to see every
        message from the first one on), then launch every node; returns what
        ``before_launch`` returned."""
        self._claim.acquire()
        params = self.log_dir / "params.yaml"
        params.write_text(yaml.safe_dump(self.graph.params_yaml(), sort_keys=False))
        if self._own_probe:
            self._ctx = Context()
            domain = int(self.env["ROS_DOMAIN_ID"]) if "ROS_DOMAIN_ID" in self.env else None
            rclpy.init(context=self._ctx, domain_id=domain)
            self.probe = Node("rsc_graph_probe", context=self._ctx)
        assert self.probe is not None
        self.executor = SingleThreadedExecutor(context=self.probe.context)
        self.executor.add_node(self.probe)
        ready = before_launch(self.probe) if before_launch is not None else None
        for spec in self.graph.nodes:
            exe = executable_path(spec.package, spec.executable)
            log = self.log_dir / f"{spec.name}.log"
            cmd = [*shlex.split(spec.prefix), str(exe), "--ros-args", *spec.ros_args(params)]
            with open(log, "wb") as out:
                proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=self.env)
            self.procs.append(NodeProcess(spec.name, proc, log, spec.required, cmd, spec.respawn, spec.respawn_delay))
        return ready

    def respawn_dead(self) -> list[str]:
        """Restart every dead node that may still be respawned (after its delay); return
        the names restarted now. Its log continues in the same file."""
        now = time.monotonic()
        out = []
        for p in self.procs:
            code = p.proc.poll()
            if code is None or p.respawns_left <= 0 or p.cmd is None:
                continue
            if code == 2:
                # A refused configuration (run_node's exit code 2) refuses again: fail now.
                p.respawns_left = 0
                continue
            if p.died_at is None:
                p.died_at = now
                p.exits.append(code)
            if now - p.died_at < p.respawn_delay:
                continue
            with open(p.log, "ab") as out_f:
                out_f.write(f"\n[rsc runner] {p.name} exited with code {code}; respawning "
                            f"({p.respawns_left - 1} respawns left)\n".encode())
                out_f.flush()
                p.proc = subprocess.Popen(p.cmd, stdout=out_f, stderr=subprocess.STDOUT, env=self.env)
            p.respawns_left -= 1
            p.died_at = None
            self.killed.discard(p.name)
            self.exit_codes.pop(p.name, None)
            out.append(p.name)
        return out

    def spin_once(self, timeout: float = 0.01) -> None:
        assert self.executor is not None
        self.executor.spin_once(timeout_sec=timeout)

    def failed(self) -> list[NodeProcess]:
        """Processes that exited with a non-zero code (those killed on purpose, and those
        that will be respawned, excepted)."""
        return [p for p in self.procs
                if p.proc.poll() not in (None, 0) and p.name not in self.killed and p.respawns_left <= 0]

    def missing(self) -> list[str]:
        """Nodes not yet in the graph and connections without publisher or subscriber."""
        assert self.probe is not None
        present = {f"{ns.rstrip('/')}/{n}" for n, ns in self.probe.get_node_names_and_namespaces()}
        out = [f"node {s.fqn}" for s in self.graph.nodes if s.fqn not in present]
        for topic in self.graph.connections:
            pubs, subs = self.probe.count_publishers(topic), self.probe.count_subscribers(topic)
            if pubs == 0 or subs == 0:
                out.append(f"topic {topic} (publishers {pubs}, subscribers {subs})")
        return out

    def wait_connected(self, timeout: float = 60.0) -> float:
        """Block until every node and connection is there; return the time it took [s]."""
        t0 = time.monotonic()
        while True:
            self.respawn_dead()
            bad = self.failed()
            if bad:
                raise GraphError(self._describe_failures(bad, "exited during start-up"))
            missing = self.missing()
            if not missing:
                return time.monotonic() - t0
            if time.monotonic() - t0 > timeout:
                raise GraphError(f"graph {self.graph.name!r} not connected after {timeout:.0f} s; missing: {missing}")
            self.spin_once(0.05)

    def wait_subscribed(self, node_name: str, topics: list[str], timeout: float = 30.0) -> None:
        """Block until ``node_name`` has a subscription on every topic (e.g. a recorder)."""
        assert self.probe is not None
        t0 = time.monotonic()
        while True:
            missing = [
                t for t in topics
                if not any(i.node_name == node_name for i in self.probe.get_subscriptions_info_by_topic(t))
            ]
            if not missing:
                return
            if self.failed():
                raise GraphError(self._describe_failures(self.failed(), "failed"))
            if time.monotonic() - t0 > timeout:
                raise GraphError(f"{node_name} has no subscription on {missing} after {timeout:.0f} s")
            self.spin_once(0.05)

    def run(self, until: Callable[[], bool] | None = None, timeout: float | None = None,
            on_spin: Callable[[], None] | None = None) -> str:
        """Spin the probe and watch the processes; return why it ended.

        Ends when a required node exits (``"required node <name> exited"``), any node
        fails (raises GraphError), ``until()`` becomes true, or ``timeout`` [s] passes.
        """
        t0 = time.monotonic()
        while True:
            self.respawn_dead()
            bad = self.failed()
            if bad:
                raise GraphError(self._describe_failures(bad, "failed"))
            for p in self.procs:
                if p.required and p.proc.poll() is not None and p.respawns_left <= 0:
                    return f"required node {p.name} exited"
            if until is not None and until():
                return "condition met"
            if timeout is not None and time.monotonic() - t0 > timeout:
                return "timeout"
            self.spin_once(0.005)
            if on_spin is not None:
                on_spin()

    def kill(self, name: str) -> None:
        """SIGKILL one node (fault injection). A node that may be respawned is restarted by
        the next :meth:`run` (or :meth:`respawn_dead`)."""
        for p in self.procs:
            if p.name == name:
                p.proc.kill()
                p.proc.wait()
                self.killed.add(name)
                self.exit_codes[name] = p.proc.returncode
                if p.respawns_left <= 0:
                    p.required = False
                return
        raise KeyError(name)

    def stop(self, timeout: float = 15.0) -> dict[str, int]:
        """SIGINT every node still running (reverse start order); return the exit codes."""
        for p in reversed(self.procs):
            if p.name not in self.exit_codes:
                self.exit_codes[p.name] = stop_process(p.proc, timeout=timeout)
        if self.executor is not None:
            self.executor.shutdown()
            self.executor = None
        if self._own_probe and self.probe is not None:
            self.probe.destroy_node()
            rclpy.try_shutdown(context=self._ctx)
            self.probe = None
        if self._domain_cm is not None:
            self._domain_cm.__exit__(None, None, None)
            self._domain_cm = None
        self._claim.release()
        return dict(self.exit_codes)

    def check_exit_codes(self, killed: tuple[str, ...] = ()) -> None:
        """Raise GraphError unless every node that was not killed on purpose exited 0."""
        bad = {n: c for n, c in self.exit_codes.items() if c != 0 and n not in killed}
        if bad:
            procs = [p for p in self.procs if p.name in bad]
            raise GraphError(self._describe_failures(procs, "did not exit cleanly"))

    def _describe_failures(self, procs: list[NodeProcess], what: str) -> str:
        parts = [f"{p.name} {what} (exit code {p.proc.poll()}); last log lines:\n{p.tail()}" for p in procs]
        return "\n\n".join(parts)
