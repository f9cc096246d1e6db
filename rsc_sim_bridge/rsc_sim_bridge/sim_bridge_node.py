"""Node ``sim_bridge``: the simulated gripper and traction bench, as a hardware driver.

Publishes ``/clock`` (rosgraph_msgs/Clock), ``joint_states`` (sensor_msgs/JointState,
effort = measured torque), ``tactile/pze/raw`` (rsc_msgs/PzeChunk, one chunk of 10 x 12
samples per physics step), ``tactile/pzr/frames`` (rsc_msgs/PzrFrame, ~100 Hz),
``bench/state`` (rsc_msgs/BenchState, ground truth: the control path never reads it) and
``hand/torque_base`` (rsc_msgs/TorqueCommand, the scripted upstream grasp). Subscribes
``hand/torque_command``: applied while its arrival is at most ``command_freshness`` of sim
time old, else tau_base; a command with wrong joint names or lengths or a non-finite
value is rejected with a warning, counted, and never applied.

Time modes: ``lockstep`` steps as fast as it can; with ``sync_period`` > 0 it waits after
each period of sim time (at most ``sync_timeout`` wall seconds, then warns) until a torque
command stamped at or after the start of that period (minus ``sync_slack``) has arrived,
and applies commands only at those boundaries (the earliest one stamped at or after the
cutoff), so a closed loop sees the same sim-time latency, and gives the same trajectory,
whatever the machine load. ``realtime`` follows the wall clock
(times ``real_time_factor``). The physics and signals are the core's
(:class:`rsc_sim_bridge.sim.Simulation`); this module only converts and wires.
"""

from __future__ import annotations

import array
import importlib
import math
import time
from typing import Any

import numpy as np
import rclpy
from builtin_interfaces.msg import Time
from rclpy.clock import Clock as RosClock
from rclpy.clock import ClockType
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.serialization import serialize_message
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from rsc_common.conversions import stamp_to_sec
from rsc_common.diagnostics import attach as attach_diagnostics
from rsc_common.health import ERROR, OK, WARN
from rsc_common.node_runtime import run_node
from rsc_common.params import ParameterRefused, ParamSpec, declare_parameters
from rsc_common.qos import RELIABLE, SENSOR, fresh, overridable
from rsc_common.subscriptions import take_pending
from rsc_common.validation import check_stamp
from rsc_common.warnings import ThrottledWarner
from rsc_description.hand import JOINT_NAMES, PAD_NAMES
from rsc_msgs.msg import BenchState, ControllerStatus, PzeChunk, PzrFrame, TorqueCommand
from rsc_sim_bridge import messages as M
from rsc_sim_bridge.sim import Simulation, StepOutput
from rsc_sim_bridge.timing import CommandHold, LiveGate, LockstepGate, RealtimePacer

PARAMS = (
    ParamSpec("scenario", "tri_asym_10N", "Scenario name or YAML path.", read_only=True),
    ParamSpec("seed", 0, "Seed of every random draw of the scenario [1].", low=0, high=2**31 - 1, read_only=True),
    ParamSpec("time_step", 0.001, "Physics step [s].", low=1e-4, high=0.01, read_only=True),
    ParamSpec("time_mode", "lockstep", "Time mode.", choices=("lockstep", "realtime"), read_only=True),
    ParamSpec(
        "sync_period",
        0.0,
        "Lockstep: sim time between waits for a torque command, 0 = never wait [s].",
        low=0.0,
        high=1.0,
        read_only=True,
    ),
    ParamSpec(
        "sync_slack",
        0.0,
        "Lockstep: a command counts for a period if stamped >= period start - slack; set it to the "
        "PzE feature hop, since the newest slip decision before the period start is up to one hop older [s].",
        low=0.0,
        high=1.0,
        read_only=True,
    ),
    ParamSpec(
        "sync_start",
        0.0,
        "Lockstep: sim time of the first period boundary that waits; set it to the time the first slip "
        "decision can exist (one PzE feature window streamed: 64 samples = 6.4 ms, so 8 ms) [s].",
        low=0.0,
        high=10.0,
        read_only=True,
    ),
    ParamSpec(
        "start_timeout",
        30.0,
        "Longest wall-clock wait before the first step for the graph to listen (lockstep with sync, or realtime "
        "with start_when_live); then the bridge starts anyway, with a warning [s].",
        low=0.001,
        high=600.0,
    ),
    ParamSpec("sync_timeout", 1.0, "Lockstep: longest wall-clock wait for a torque command [s].", low=0.001, high=60.0),
    ParamSpec(
        "wait_for_observer",
        False,
        "Lockstep with sync, or realtime with start_when_live: before the first step also wait (up to "
        "sync_timeout) until bench/state has a matched subscriber, so an observer (experiment probe, recorder) "
        "sees the trial from t = 0.",
        read_only=True,
    ),
    ParamSpec(
        "start_when_live",
        False,
        "Realtime: before the first step wait (up to sync_timeout) until every sensor topic and tau_base has a "
        "subscriber and a torque-command publisher exists; then hold the object in the fixture (the bench protocol "
        "waits) until the graph is live: a controller/status without watchdog and a torque command within "
        "live_timeout (wall), as a lab starts the traction once the hand is up.",
        read_only=True,
    ),
    ParamSpec("observers", 1, "wait_for_observer: how many matched bench/state subscribers to wait for [1].",
              low=1, high=100, read_only=True),
    ParamSpec(
        "wait_for_subscribers",
        [""],
        "Before the first step (lockstep with sync, or realtime with start_when_live) also wait until these "
        "topics have a subscriber: the graph's intermediate stages, so a trial starts with every node listening.",
        read_only=True,
    ),
    ParamSpec("live_timeout", 0.05, "Realtime: the graph is live if status and command arrived within this [s].",
              low=0.001, high=10.0, read_only=True),
    ParamSpec("max_lag", 0.02, "Realtime: sim time behind schedule before the schedule slips (no burst) [s].",
              low=0.001, high=10.0, read_only=True),
    ParamSpec(
        "command_freshness",
        0.02,
        "A torque command is applied for this much sim time after arrival [s].",
        low=0.0,
        high=10.0,
    ),
    ParamSpec(
        "command_hold", 2.0,
        "The hand driver's safe state when commands stop (controller dead): after command_freshness, the last "
        "command's increment over tau_base is held this much sim time, then ramped to zero over "
        "command_release [s].",
        low=0.0, high=60.0,
    ),
    ParamSpec("command_release", 2.0, "Ramp of the held increment to zero after command_hold [s].",
              low=0.0, high=60.0),
    ParamSpec(
        "lost_real_time_factor", 1.0,
        "Lockstep: after a sync timeout (no command answering a slip decision) the simulation runs open loop "
        "at this real-time factor, as a hand would (time does not stop for a broken graph), applying every "
        "command as it comes, until commands answer the current period again; 0 = as fast as it can [1].",
        low=0.0, high=100.0, read_only=True,
    ),
    ParamSpec(
        "command_mode",
        "add",
        "How a torque command acts: 'add' = this step's tau_base + the command's delta_effort (the hand runs "
        "its upstream loop itself, undelayed; a command without delta_effort acts as 'replace'), "
        "'replace' = the command's effort as is (the upstream loop then goes round through the command).",
        choices=("add", "replace"),
    ),
    ParamSpec(
        "real_time_factor", 1.0, "Realtime mode: sim seconds per wall second [1].", low=0.01, high=100.0, read_only=True
    ),
    ParamSpec("duration", 0.0, "Sim time to run; 0 = the scenario's duration [s].", low=0.0, high=1e6, read_only=True),
    ParamSpec(
        "exit_on_end",
        False,
        "Exit with code 0 when the duration is reached (else hold still, publish nothing).",
        read_only=True,
    ),
    ParamSpec(
        "record_dir",
        "",
        "Write every published topic to this rosbag2/MCAP folder; empty = no recording [path].",
        read_only=True,
    ),
    ParamSpec("tactile", True, "Synthesize PzE and PzR.", read_only=True),
    ParamSpec("gui", False, "Open the PyBullet GUI.", read_only=True),
    ParamSpec("joint_state_every", 1, "Publish joint_states every n physics steps [1].", low=1, high=1000),
    ParamSpec("bench_every", 1, "Publish bench/state every n physics steps [1].", low=1, high=1000),
    ParamSpec("base_every", 1, "Publish hand/torque_base every n physics steps [1].", low=1, high=1000),
    ParamSpec(
        "max_steps_per_tick", 20, "Steps per executor callback before serving subscriptions [1].", low=1, high=10000
    ),
    ParamSpec(
        "realtime_tick",
        0.002,
        "Realtime mode: wall period of the stepping callback; each call runs the steps that are due [s].",
        low=0.0005,
        high=0.1,
        read_only=True,
    ),
    ParamSpec("warn_period", 2.0, "Shortest interval between two warnings of one kind [s].", low=0.0, high=3600.0),
)


class RclpyTypes:
    """Message back-end of :mod:`rsc_sim_bridge.messages` on rclpy classes."""

    def __init__(self) -> None:
        self._cache: dict[str, Any] = {}

    def __call__(self, typename: str) -> Any:
        t = self._cache.get(typename)
        if t is None:
            pkg, _, name = typename.split("/")
            t = self._cache[typename] = getattr(importlib.import_module(f"{pkg}.msg"), name)
        return t

    @staticmethod
    def f64(x: np.ndarray) -> array.array:
        return array.array("d", np.ascontiguousarray(x, dtype=np.float64).tobytes())

    @staticmethod
    def f32(x: np.ndarray) -> array.array:
        return array.array("f", np.ascontiguousarray(x, dtype=np.float32).tobytes())


def time_stamp(t: float) -> Time:
    ns = round(t * 1e9)
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


class _Reused:
    """The 1 kHz messages, allocated once and refilled each step (rclpy serializes on
    publish, so a message may be refilled right after): a third of their build cost."""

    def __init__(self, rate: float, samples: int) -> None:
        self.clock = Clock()
        self.pze = PzeChunk(
            sample_rate=float(rate),
            num_channels=len(PAD_NAMES),
            num_samples=int(samples),
            channel_names=list(PAD_NAMES),
        )
        self.pze.header.frame_id = M.FRAME
        self.joint = JointState(name=list(JOINT_NAMES))
        self.joint.header.frame_id = M.FRAME
        # The upstream torque adds nothing on top of itself: delta_effort = 0 (not empty:
        # an empty float64[] followed by a string makes rclpy's serialized buffer 4 bytes
        # longer than the CDR content, which the rosbags reader refuses).
        self.base = TorqueCommand(joint_names=list(JOINT_NAMES), delta_effort=[0.0] * len(JOINT_NAMES), source="upstream",
                                  stamp_source=TorqueCommand.STAMP_UPSTREAM)
        self.base.header.frame_id = M.FRAME


def check_command(msg: TorqueCommand) -> tuple[np.ndarray | None, np.ndarray | None, str]:
    """(torque, increment or None) in JOINT_NAMES order of a command, or (None, None, reason)."""
    names = list(msg.joint_names)
    eff = np.asarray(msg.effort, dtype=float)
    delta = np.asarray(msg.delta_effort, dtype=float)
    if len(names) != len(eff):
        return None, None, f"{len(names)} joint names but {len(eff)} efforts"
    if len(delta) not in (0, len(eff)):
        return None, None, f"{len(delta)} delta_effort values: expected 0 or {len(eff)} (one per effort)"
    if sorted(names) != sorted(JOINT_NAMES):
        missing = sorted(set(JOINT_NAMES) - set(names))
        extra = sorted(set(names) - set(JOINT_NAMES))
        return (
            None,
            None,
            f"joint names must be exactly the hand's {len(JOINT_NAMES)} joints (missing {missing}, unknown or repeated {extra or 'duplicates'})",
        )
    if not np.all(np.isfinite(eff)):
        return None, None, "non-finite effort"
    if not np.all(np.isfinite(delta)):
        return None, None, "non-finite delta_effort"
    order = [names.index(n) for n in JOINT_NAMES]
    return eff[order], (delta[order] if len(delta) else None), ""


class SimBridgeNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("sim_bridge", **kwargs)
        self.params = declare_parameters(self, PARAMS)
        p = self.params
        try:
            self.sim = Simulation(
                p["scenario"], p["seed"], gui=p["gui"], time_step=p["time_step"], tactile=p["tactile"]
            )
        except (ValueError, FileNotFoundError) as exc:
            raise ParameterRefused(f"parameter 'scenario' = {p['scenario']!r}: {exc}") from exc
        self.T = RclpyTypes()
        self._reused = _Reused(self.sim.pze_params.sample_rate, self.sim.pze_samples_per_step)
        qo = overridable()
        self.clock_pub = self.create_publisher(Clock, "/clock", 10)
        self.joint_pub = self.create_publisher(JointState, "joint_states", fresh(SENSOR), qos_overriding_options=qo)
        self.pze_pub = self.create_publisher(PzeChunk, "tactile/pze/raw", fresh(SENSOR), qos_overriding_options=qo)
        self.pzr_pub = self.create_publisher(PzrFrame, "tactile/pzr/frames", fresh(SENSOR), qos_overriding_options=qo)
        self.bench_pub = self.create_publisher(BenchState, "bench/state", fresh(RELIABLE), qos_overriding_options=qo)
        self.base_pub = self.create_publisher(TorqueCommand, "hand/torque_base", fresh(RELIABLE), qos_overriding_options=qo)
        self.cmd_sub = self.create_subscription(
            TorqueCommand, "hand/torque_command", self.on_command, fresh(RELIABLE), qos_overriding_options=qo
        )
        self.duration = p["duration"] or self.sim.duration
        self.n_steps = round(self.duration / self.sim.dt)
        self.sync_steps = round(p["sync_period"] / self.sim.dt) if p["sync_period"] > 0 else 0
        # The newest command (effort, delta_effort or None) and the hand driver's safe state.
        self.hold = CommandHold(p["command_freshness"], p["command_hold"], p["command_release"])
        self.applied_stamp = -math.inf  # [s] stamp of the newest command applied
        self.stale_commands = 0  # commands stamped before it (replays): not applied
        self.rejected = 0
        self.not_answers = 0  # lockstep: commands not answering a slip decision (ignored)
        self.start_timeouts = 0
        self.realtime = p["time_mode"] == "realtime"
        wall = time.monotonic
        self.gate: LockstepGate[tuple[np.ndarray, np.ndarray | None]] = LockstepGate(
            self.sync_steps, self.sim.dt, p["sync_slack"], p["sync_timeout"], wall,
            start_step=round(p["sync_start"] / self.sim.dt),
            first_timeout=p["start_timeout"],
            # The window's far edge: a command answers sensor data this bridge has
            # published, so it cannot be stamped after its sim time (one step of margin).
            future_slack=self.sim.dt,
        )
        self.pacer = RealtimePacer(self.sim.dt, p["real_time_factor"], p["max_steps_per_tick"], p["max_lag"], wall)
        # Lockstep after a sync timeout: open loop paced at lost_real_time_factor.
        self.lost_pacer = (RealtimePacer(self.sim.dt, p["lost_real_time_factor"], p["max_steps_per_tick"],
                                         p["max_lag"], wall) if p["lost_real_time_factor"] > 0 else None)
        self.lost_s = 0.0  # [s] sim time run open loop after sync timeouts
        self.live = LiveGate(p["live_timeout"], wall)
        self.start_when_live = self.realtime and p["start_when_live"]
        self.bench_held_steps = 0
        self._holding = False
        self._hold_wall0: float | None = None
        self._started = False
        self._start_wait: float | None = None
        if self.start_when_live:
            self.create_subscription(ControllerStatus, "controller/status", self.on_status, RELIABLE)
        self._warn = ThrottledWarner(self, lambda: self.params["warn_period"], with_count=False)
        self.done = False
        self._last_base: TorqueCommand | None = None
        self.busy = 0.0  # wall time spent stepping and publishing [s]
        self.recorder = None
        if p["record_dir"]:
            from rsc_bag.writer import BagWriter

            try:
                self.recorder = BagWriter(p["record_dir"], M.TOPICS)
            except ValueError as exc:
                raise ParameterRefused(f"parameter 'record_dir': {exc}") from exc
            self._next_commit = 0.25
        period = 0.0 if p["time_mode"] == "lockstep" else p["realtime_tick"]
        # The bridge is the clock: its timers run on the steady wall clock, also when the
        # node is started with use_sim_time:=true (a sim-time timer would wait on itself).
        self._wall = RosClock(clock_type=ClockType.STEADY_TIME)
        self.timer = self.create_timer(period, self.tick, clock=self._wall)
        # Sim time (the bridge's own node clock is the wall); commands answer the graph's
        # decisions: their rate is not a sensor's.
        self.diag = attach_diagnostics(self, ["hand/torque_command"], self._warn, self._findings,
                                       clock=lambda: self.sim.t, unpaced=["hand/torque_command"])
        self.get_logger().info(
            f"scenario {self.sim.scenario.name!r} seed {self.sim.seed}, {p['time_mode']}, {self.duration:g} s, "
            f"sync_period {p['sync_period']:g} s"
        )

    # ------------------------------------------------------------------ input
    def on_command(self, msg: TorqueCommand) -> None:
        self.diag.health.received("hand/torque_command", stamp_to_sec(msg.header.stamp))
        bad = check_stamp(msg.header.stamp, allow_zero=True)
        if bad is not None:
            self.rejected += 1
            self._warn("command", f"rejected torque command #{self.rejected} from {msg.source!r}: {bad}")
            return
        tau, delta, why = check_command(msg)
        if tau is None:
            self.rejected += 1
            self._warn("command", f"rejected torque command #{self.rejected} from {msg.source!r}: {why}")
            return
        self.live.on_command()
        stamp = stamp_to_sec(msg.header.stamp)
        if self.sync_steps and not self.realtime:
            # Deterministic lockstep: commands take effect only at period boundaries, and
            # only those that answer a slip decision (a controller following tau_base while
            # its slip input is stale would otherwise let the simulation run ahead of it).
            # Open loop after a sync timeout: a hand applies what comes (the controller's
            # safe-state commands while its slip input is dead), and the gate still
            # watches for commands that answer the current period again.
            if self.gate.lost:
                self._take_command(tau, delta, stamp)
            if msg.stamp_source not in (TorqueCommand.STAMP_SLIP_STATE, TorqueCommand.STAMP_UNSPECIFIED):
                self.not_answers += 1
                return
            if not self.gate.offer(stamp, (tau, delta, stamp), self.sim.t):
                self._warn("future", f"torque command stamped {stamp:.6f} s, after sim time {self.sim.t:.6f} s + "
                           f"{self.gate.future_slack:g} s: ignored by the lockstep gate "
                           f"({self.gate.ignored_future} so far)")
                return
        else:
            self._take_command(tau, delta, stamp)
        if self.timer.is_canceled() and not self.done and not self.gate.lost:
            self.timer.reset()  # a lockstep wait may be over (open loop runs on its own pace)

    def _findings(self) -> tuple[list[tuple[int, str]], dict[str, Any]]:
        found: list[tuple[int, str]] = []
        values: dict[str, Any] = {"sim time [s]": f"{self.sim.t:.3f}", "time mode": self.params["time_mode"],
                                  "sync timeouts": self.gate.timeouts + self.start_timeouts,
                                  "rejected commands": self.rejected, "open loop [s]": f"{self.lost_s:.3f}"}
        if self.realtime and self.pacer.started:
            achieved = self.pacer.achieved_factor(self.sim.k)
            values["real-time factor"] = f"{achieved:.3f} (requested {self.params['real_time_factor']:g})"
            if achieved < 0.9 * self.params["real_time_factor"]:
                found.append((WARN, f"behind real time: x{achieved:.2f} of x{self.params['real_time_factor']:g}"))
        if self.gate.lost:
            found.append((ERROR, "lockstep sync lost: no command answers the loop (open loop)"))
        if self.hold.holding:
            found.append((WARN, "no fresh torque command: holding the last increment"))
        if self.done:
            found.append((OK, "scenario done"))
        return found, values

    def _take_command(self, tau: np.ndarray, delta: np.ndarray | None, stamp: float) -> None:
        # Commands answer sensor data in stamp order; one stamped before the newest applied
        # is a replay (a restarted controller working through its input history): applying
        # it would put the hand back in the past (e.g. drop a reinforcement built since).
        if stamp < self.applied_stamp:
            self.stale_commands += 1
            return
        self.applied_stamp = stamp
        add = delta is not None and self.params["command_mode"] == "add"
        self.hold.command(tau, delta if add else None, self.sim.t)

    def on_status(self, msg: ControllerStatus) -> None:
        self.live.on_status(bool(msg.watchdog_active), msg.watchdog_reason)

    # ------------------------------------------------------------------ stepping
    def _ready_to_start(self) -> bool:
        """Before the first step: are the consumers there? (bounded wait, then go anyway)."""
        if not (self.sync_steps and not self.realtime) and not self.start_when_live:
            return True
        sub = lambda topic: self.count_subscribers(self.resolve_topic_name(topic)) > 0  # noqa: E731
        # The graph downstream is up (discovered), and this bridge's own streams are matched
        # to their readers (a sample sent before the match is lost): every trial starts
        # with every node listening, on a loaded machine too.
        need = {
            "a matched torque-command publisher": self.cmd_sub.get_publisher_count() > 0,
            "a matched torque-base subscriber": self.base_pub.get_subscription_count() > 0,
            "a matched tactile/pze/raw subscriber": self.pze_pub.get_subscription_count() > 0,
            "a matched joint_states subscriber": self.joint_pub.get_subscription_count() > 0,
            "a matched tactile/pzr/frames subscriber": self.pzr_pub.get_subscription_count() > 0,
        }
        # The stages between the sensor streams and the controller (the graph configures them).
        need.update({f"a {t} subscriber": sub(t) for t in self.params["wait_for_subscribers"] if t})
        if not self.params["tactile"]:
            for k in ("a matched tactile/pze/raw subscriber", "a matched tactile/pzr/frames subscriber"):
                need.pop(k)
        if self.params["wait_for_observer"]:
            n = self.params["observers"]
            need[f"{n} matched bench/state subscriber(s)"] = self.bench_pub.get_subscription_count() >= n
        missing = [k for k, ok in need.items() if not ok]
        if not missing:
            return True
        if self._start_wait is None:
            self._start_wait = time.monotonic()
        if time.monotonic() - self._start_wait >= self.params["start_timeout"]:
            self.start_timeouts += 1
            self._warn("sync", f"waited {self.params['start_timeout']} s (wall) for {' and '.join(missing)}: "
                       "none; starting anyway")
            return True
        return False

    def _hold_until_live(self) -> None:
        """Realtime: keep the object in the fixture while the graph is not live (bounded)."""
        if not (self.start_when_live and self.sim.bench_would_start()):
            return
        if self.live.live():
            self.start_when_live = False  # the protocol runs from here on, whatever comes
            if self._holding:
                self._holding = False
                self.get_logger().info(
                    f"graph live: bench protocol starts at t = {self.sim.t:.3f} s (held "
                    f"{self.bench_held_steps * self.sim.dt * 1e3:.0f} ms)")
            return
        now = time.monotonic()
        if not self._holding:
            self._holding, self._hold_wall0 = True, now
            self.get_logger().info(f"holding the object in the fixture until the graph is live ({self.live.why_not()})")
        if self._hold_wall0 is not None and now - self._hold_wall0 > self.params["sync_timeout"]:
            self._warn("live", f"graph not live after {self.params['sync_timeout']} s ({self.live.why_not()}); "
                       "bench protocol starts anyway")
            self._hold_wall0 = None
            self.start_when_live = False
            return
        self.sim.hold_bench()
        self.bench_held_steps += 1

    def _apply_and_step(self) -> None:
        was_holding = self.hold.holding
        kind, scale = self.hold.decide(self.sim.t)
        if kind == "command":
            out = self.sim.step(self.hold.effort) if self.hold.delta is None else self.sim.step(delta=self.hold.delta)
        elif kind == "hold":
            out = self.sim.step(delta=scale * self.hold.delta)
        else:
            out = self.sim.step()
        if self.hold.holding and not was_holding:
            self._warn("hold", f"no torque command for {self.params['command_freshness'] * 1e3:.0f} ms at t = "
                       f"{self.sim.t:.3f} s: holding the last increment {self.params['command_hold']:g} s, then "
                       f"releasing it over {self.params['command_release']:g} s")
        self.publish(out)

    def tick(self) -> None:
        if self.done:
            return
        w0 = time.monotonic()
        if not self._started:
            if not self._ready_to_start():
                self._park()
                return
            self._started = True
            self.pacer.start(self.sim.k)
        if self.realtime:
            n = self.pacer.due(self.sim.k)
        elif self.gate.lost and self.lost_pacer is not None:
            n = self.lost_pacer.due(self.sim.k)
            if n == 0:
                self._park(self.params["realtime_tick"])
                return
        else:
            n = self.params["max_steps_per_tick"]
        slips = self.pacer.slips
        for _ in range(n):
            # A bench protocol held for the graph ends as much later.
            if self.sim.k >= self.n_steps + self.bench_held_steps:
                self.finish()
                break
            if not self.realtime:
                state, cmd = self.gate.check(self.sim.k)
                if state == "wait":
                    self._park()
                    break
                if state == "timeout":
                    rate = self.params["lost_real_time_factor"]
                    self._warn("sync", f"no torque command stamped >= {(self.sim.k - self.sync_steps) * self.sim.dt:.3f} s "
                               f"within {self.params['sync_timeout']} s (wall); continuing open loop "
                               + (f"at real time x{rate:g}" if rate > 0 else "as fast as it can"))
                    if self.lost_pacer is not None:
                        self.lost_pacer.start(self.sim.k + 1)  # this step now; the pacer decides the next
                elif state == "resumed":
                    self.get_logger().info(f"torque commands caught up at t = {self.sim.t:.3f} s: lockstep sync resumed")
                if cmd is not None:
                    self._take_command(*cmd)
                if self.gate.lost:
                    self.lost_s += self.sim.dt
                    if state == "timeout":
                        self._apply_and_step()
                        break
            else:
                self._hold_until_live()
                # A hand applies the newest command at every control step: when behind, the
                # pacer asks for several steps in one callback, so take the commands that
                # arrived between them (else one burst of steps applies none of them).
                take_pending(self.cmd_sub)
            self._apply_and_step()
        if self.pacer.slips > slips:
            self._warn("behind", f"behind real time x{self.params['real_time_factor']:g} at t = {self.sim.t:.3f} s: "
                       f"schedule slipped {self.pacer.slipped_s * 1e3:.0f} ms in {self.pacer.slips} slips so far "
                       f"(achieved x{self.pacer.achieved_factor(self.sim.k):.2f})")
        self.busy += time.monotonic() - w0

    def _park(self, period: float | None = None) -> None:
        # Park the timer: the command callback (or the next wall check) resumes it.
        if not self.realtime:
            self.timer.cancel()
            self._resume_later(period)

    def _resume_later(self, period: float | None = None) -> None:
        # A one-shot wall timer re-checks the sync timeout while parked.
        def wake() -> None:
            self._wake.cancel()
            # While the loop is parked, repeat the newest base torque (same stamp): a
            # controller that missed it while discovering still gets its input.
            if self._last_base is not None:
                self.base_pub.publish(self._last_base)
            if self.timer.is_canceled():
                self.timer.reset()

        if getattr(self, "_wake", None) is not None:
            self._wake.cancel()
            self.destroy_timer(self._wake)
        self._wake = self.create_timer(period or min(0.01, self.params["sync_timeout"]), wake, clock=self._wall)

    def publish(self, out: StepOutput) -> None:
        T, p, k = self.T, self.params, out.step
        R = self._reused
        stamp = time_stamp(out.t)
        R.clock.clock = stamp
        R.pze.header.stamp = time_stamp(out.pze_t0)
        R.pze.first_sample_index = int(out.pze_first_index)
        R.pze.data = T.f32(out.pze.reshape(-1))
        msgs: list[tuple[str, Any, Any]] = [
            ("/clock", self.clock_pub, R.clock),
            ("/tactile/pze/raw", self.pze_pub, R.pze),
        ]
        if k % p["joint_state_every"] == 0:
            js = R.joint
            js.header.stamp = stamp
            js.position, js.velocity, js.effort = T.f64(out.q), T.f64(out.qd), T.f64(out.effort)
            msgs.append(("/joint_states", self.joint_pub, js))
        if out.pzr is not None:
            msgs.append(("/tactile/pzr/frames", self.pzr_pub, M.pzr_frame(T, out, self.sim.hand)))
        if k % p["bench_every"] == 0:
            msgs.append(("/bench/state", self.bench_pub, M.bench_state(T, out, self.sim.scenario.name, self.sim.seed,
                                                                      self.applied_stamp)))
        if k % p["base_every"] == 0:
            R.base.header.stamp = stamp
            R.base.effort = T.f64(out.tau_base)
            self._last_base = R.base
            msgs.append(("/hand/torque_base", self.base_pub, R.base))
        t_ns = round(out.t * 1e9)
        for topic, pub, msg in msgs:
            pub.publish(msg)
            if self.recorder is not None:
                self.recorder.write(topic, t_ns, serialize_message(msg))
        if self.recorder is not None and out.t >= self._next_commit:
            self.recorder.commit()
            self._next_commit += 0.25

    def finish(self) -> None:
        self.done = True
        self.timer.cancel()
        self.close_recorder()
        extra = ""
        if self.realtime:
            extra = (f"; realtime x{self.params['real_time_factor']:g}: achieved x{self.pacer.achieved_factor(self.sim.k):.3f}, "
                     f"schedule slipped {self.pacer.slipped_s * 1e3:.0f} ms in {self.pacer.slips} slips, bench held "
                     f"{self.bench_held_steps * self.sim.dt * 1e3:.0f} ms for the graph")
        self.get_logger().info(
            f"scenario done at t = {self.sim.t:.3f} s ({self.rejected} rejected commands, {self.gate.timeouts + self.start_timeouts} sync timeouts, "
            f"{self.gate.ignored_future} future-stamped commands ignored, {self.not_answers} not answering a slip "
            f"decision, {self.stale_commands} stamped before an applied one, {self.lost_s:.3f} s open loop after "
            f"sync timeouts{extra})"
        )
        if self.params["exit_on_end"]:
            self.context.try_shutdown()

    def close_recorder(self) -> None:
        if self.recorder is not None:
            self.recorder.close()
            self.recorder = None

    def destroy_node(self) -> None:
        self.close_recorder()
        self.sim.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> int:
    return run_node(SimBridgeNode, args)


def bench_node(scenario: str, duration: float) -> dict:
    """Run the node in-process (no subscribers) in lockstep (sync_period 0) and in realtime.

    Returns realtime factors: lockstep = sim s / wall s running flat out; realtime:
    ``realtime_factor`` achieved (paced, at most real_time_factor) and
    ``capacity_factor`` = sim s / wall s spent stepping and publishing, i.e. how much
    faster than real time it could run; ``cpu_realtime_factor`` = sim s / CPU s of the
    process (less sensitive to other load on the machine).
    """
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    res: dict = {}
    for mode in ("lockstep", "realtime"):
        ctx = Context()
        rclpy.init(context=ctx)
        try:
            node = SimBridgeNode(
                context=ctx,
                parameter_overrides=[
                    Parameter("scenario", value=scenario),
                    Parameter("time_mode", value=mode),
                    Parameter("duration", value=float(duration)),
                    Parameter("exit_on_end", value=False),
                ],
            )
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node)
            w0, c0 = time.perf_counter(), time.process_time()
            while not node.done:
                ex.spin_once(timeout_sec=0.1)
            wall, cpu = time.perf_counter() - w0, time.process_time() - c0
            sim_t = node.sim.t
            res[mode] = {
                "realtime_factor": sim_t / wall,
                "capacity_factor": sim_t / max(node.busy, 1e-9),
                "cpu_realtime_factor": sim_t / max(cpu, 1e-9),
                "simulated_s": sim_t,
                "wall_s": wall,
            }
            ex.shutdown()
            node.destroy_node()
        finally:
            rclpy.try_shutdown(context=ctx)
    return res
