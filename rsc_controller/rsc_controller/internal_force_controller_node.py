"""Node ``internal_force_controller``: grasp model + slip state + tau_base in, torque command out.

Subscribes ``grasp/model`` (rsc_msgs/GraspModel, reliable + transient local),
``slip/state`` (rsc_msgs/SlipState, reliable) and ``hand/torque_base``
(rsc_msgs/TorqueCommand, reliable); publishes ``hand/torque_command``
(rsc_msgs/TorqueCommand) and ``controller/status`` (rsc_msgs/ControllerStatus), both
reliable, one of each per cycle, with the same stamp.

- Every grasp model solves the profile QP (warm-started while contact_set_version is
  unchanged, re-initialized when it changes).
- Every slip state is a cycle: it advances the intensity regulation and publishes a
  command stamped with the slip state's header.stamp (PzE sensor time).
- A tau_base only updates the stored base (a hand in ``command_mode: add`` applies its
  own fresh tau_base + delta_effort). The subscription has no callback (1 kHz): its
  messages wait in the middleware's history (reliable, depth 10) and each cycle first
  takes them (checked one by one, a malformed one skipped with a warning), so the
  newest counts. While the slip state is stale, a steady-clock timer (``base_period``)
  takes them too and, if one arrived since the last command, publishes a command that
  follows tau_base, stamped with the tau_base stamp (a ``replace``-mode hand keeps its
  base; steady so that a lockstep simulator that stops /clock until it gets a command
  still gets one).
- A timer (``watchdog_period``, node clock: /clock under use_sim_time) checks input
  ages (time since reception): slip state or grasp model older than
  ``watchdog_timeout`` -> the safe state: no growth, the reinforcement is held for
  ``stale_hold`` then decays at ``stale_decay_rate`` (a node restarting does not drop
  the object); a command is published on the transition, the status says why. Each slip state restarts its
  period (the slip cycle checks the same ages), so it only fires once slip states
  pause; the tau_base timer runs only while the slip state is stale.
- No command is published before the first tau_base (the controller only adds to it).
  Joint states are not subscribed: J comes with the grasp model.

The timing policy is :class:`rsc_controller.cycle.ControllerCycle`, the control law
:class:`rsc_controller.controller.InternalForceController`.
"""

from __future__ import annotations

import array
import math
from collections import Counter
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.clock import Clock, ClockType
from rclpy.node import Node

from rsc_common.cdr import TORQUE_COMMAND
from rsc_common.conversions import NamedOrder, matrix_from, stamp_to_ns, stamp_to_sec
from rsc_common.diagnostics import attach as attach_diagnostics
from rsc_common.health import ERROR, WARN
from rsc_common.node_runtime import clock_seconds, run_node
from rsc_common.pairing import FramePairer, Paired, StampedBuffer
from rsc_common.params import ParameterRefused, ParamSpec, config_from, declare_parameters, specs_of
from rsc_common.qos import LATCHED, RELIABLE, fresh, overridable
from rsc_common.subscriptions import Polled, decoding, run_timer_while, take_all_decoded, take_pending
from rsc_common.validation import StampOrder, check_range, check_stamp, first_problem
from rsc_common.warnings import ThrottledWarner
from rsc_controller.controller import MODES, GraspModelView, InternalForceController
from rsc_controller.cycle import SLIP_STATE, ControllerCycle, Cycle, SlipInput
from rsc_controller.intensity import IntensityParams
from rsc_description import JOINT_NAMES, default_hand
from rsc_msgs.msg import ControllerStatus, GraspModel, SlipState, TorqueCommand

#: [s] the grasp model of a slip state stamped t is the newest stamped at or before t - MODEL_LAG:
#: two PzR periods (10 ms each), so in operation the model that makes the pairing final has
#: already arrived (contact estimation + model take ~3 ms) and a slip state never waits.
MODEL_LAG = 0.02

PARAMS = (
    ParamSpec("mode", "internal_force", "Reaction to slip.", choices=MODES),
    ParamSpec("watchdog_timeout", 0.05, "Age beyond which slip state or grasp model are stale [s].", low=0.001, high=10.0),
    ParamSpec("watchdog_period", 0.005, "Period of the watchdog check [s].", low=0.0005, high=1.0, read_only=True),
    ParamSpec(
        "base_period", 0.005,
        "While the slip state is stale, period of the commands that follow tau_base (steady clock; "
        "default: the default watchdog_period) [s].",
        low=0.0005, high=1.0, read_only=True,
    ),
    ParamSpec(
        "model_wait", 0.02,
        "Longest wall time a slip state waits for the grasp model that makes its stamp pairing final "
        "(a model stamped after the slip stamp - model lag); then it is decided with the models present [s].",
        low=0.0, high=60.0,
    ),
    ParamSpec("warn_period", 2.0, "Shortest interval between two warnings of one kind [s].", low=0.0, high=3600.0),
    ParamSpec(
        "status_period", 0.0,
        "Shortest sensor-time interval between two controller/status messages of slip-driven cycles (0: one per "
        "cycle); a status still goes out at once when the slip flag or the watchdog changes, on a watchdog or "
        "tau_base cycle, and when the stamps restart. The commands are never thinned [s].",
        low=0.0, high=1.0,
    ),
    *specs_of(IntensityParams),
)

def intensity_params(values: dict[str, Any]) -> IntensityParams:
    p = config_from(IntensityParams, values)
    p.validate()
    return p


def model_view(msg: GraspModel) -> GraspModelView:
    """Core view of a GraspModel message (ValueError naming the inconsistent field)."""
    n, m, k = int(msg.num_contacts), int(msg.num_joints), int(msg.controllable_dim)
    if len(msg.joint_names) != m:
        raise ValueError(f"joint_names has {len(msg.joint_names)} names, num_joints = {m}")
    if len(msg.contact_links) != n:
        raise ValueError(f"contact_links has {len(msg.contact_links)} entries, num_contacts = {n}")
    G = matrix_from(msg.grasp_matrix, 6, 3 * n, "grasp_matrix")
    J = matrix_from(msg.hand_jacobian, 3 * n, m, "hand_jacobian")
    V = matrix_from(msg.controllable_basis, 3 * n, k, "controllable_basis")
    lo = np.asarray(msg.tau_min, dtype=float)
    hi = np.asarray(msg.tau_max, dtype=float)
    if lo.shape != (m,) or hi.shape != (m,):
        raise ValueError(f"tau_min/tau_max: expected {m} values, got {lo.size}/{hi.size}")
    for what, arr in (("grasp_matrix", G), ("hand_jacobian", J), ("controllable_basis", V), ("tau_min", lo), ("tau_max", hi)):
        if not np.isfinite(arr).all():
            raise ValueError(f"{what} has non-finite entries")
    if np.any(lo > 0.0) or np.any(hi < 0.0):
        raise ValueError("torque limits must satisfy tau_min <= 0 <= tau_max")
    view = GraspModelView(
        joint_names=tuple(msg.joint_names), links=list(msg.contact_links), G=G, J=J, V=V, tau_min=lo, tau_max=hi,
        graspable=bool(msg.graspable), controllable=bool(msg.controllable) and k > 0, reason=msg.reason,
        version=int(msg.contact_set_version),
    )
    view.validate()
    return view


def _stamp(ns: int) -> Time:
    return Time(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def _f64(x: np.ndarray) -> array.array:
    """float64[] field value without a per-element conversion."""
    return array.array("d", np.ascontiguousarray(x, dtype=np.float64).tobytes())


class InternalForceControllerNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("internal_force_controller", **kwargs)
        self._clock_s = clock_seconds(self)
        self.params = declare_parameters(self, PARAMS, on_change=self._on_params)
        try:
            intensity = intensity_params(self.params)
        except ValueError as exc:
            raise ParameterRefused(str(exc)) from exc
        tau_min, tau_max = default_hand().torque_limits()
        # The hand's own limits (its URDF): a grasp model's limits can only tighten them.
        self.ctrl = InternalForceController(str(self.params["mode"]), tau_min, tau_max, intensity,
                                            joint_names=JOINT_NAMES)
        self.cycle = ControllerCycle(self.ctrl, self._now, float(self.params["watchdog_timeout"]))
        self.joint_names: tuple[str, ...] = JOINT_NAMES
        self.counts: Counter[str] = Counter()
        self._warn = ThrottledWarner(self, lambda: self.params["warn_period"], self.counts)
        # Slip states: valid, strictly increasing stamps (a detector restarted more than 1 s
        # back restarts the stream).
        self._slip_order = StampOrder("header.stamp")
        self.model_stamp = Time()
        self._base_order = NamedOrder(self.joint_names, "tau_base", "efforts")
        # One message of each kind, refilled every cycle (publish serializes at once).
        self._cmd = TorqueCommand(joint_names=list(self.joint_names))
        self._status = ControllerStatus(joint_names=list(self.joint_names))
        # The last status published: (stamp [ns], slip flag, watchdog) (status_period).
        self._status_sent: tuple[int, bool, bool] | None = None
        self.cmd_pub = self.create_publisher(TorqueCommand, "hand/torque_command", fresh(RELIABLE), qos_overriding_options=overridable())
        self.status_pub = self.create_publisher(ControllerStatus, "controller/status", fresh(RELIABLE),
                                                qos_overriding_options=overridable())
        # Slip states and grasp models are paired by stamp (rsc_common.pairing): the model of
        # a slip state stamped t is the newest one stamped at or before t - MODEL_LAG, final
        # once a model stamped after that has arrived; so which model a decision used does
        # not depend on arrival order (a lockstep trial is the same on any load).
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.models: StampedBuffer[tuple[GraspModelView, Time]] = StampedBuffer(
            max_age=float(self.params["watchdog_timeout"]), lag=MODEL_LAG)
        self.pairer: FramePairer[SlipInput, tuple[GraspModelView, Time]] = FramePairer(
            self.models, float(self.params["model_wait"]), lambda: steady.now().nanoseconds * 1e-9)
        self._applied_model: GraspModelView | None = None
        self.bases: StampedBuffer[tuple[np.ndarray, int]] = StampedBuffer(
            max_age=float(self.params["watchdog_timeout"]), maxlen=256)
        self.model_sub = self.create_subscription(
            GraspModel, "grasp/model", self.on_model, fresh(LATCHED), qos_overriding_options=overridable())
        self.create_timer(max(float(self.params["model_wait"]), 1e-3), self._expire_pairs, clock=steady)
        self.create_subscription(SlipState, "slip/state", self.on_slip, fresh(RELIABLE), qos_overriding_options=overridable())
        # Taken as bytes and decoded straight into arrays (rsc_common.cdr).
        self.base_sub = self.create_subscription(
            TorqueCommand, "hand/torque_base", decoding(TORQUE_COMMAND, self.on_base, self._malformed_base),
            fresh(RELIABLE), qos_overriding_options=overridable(), callback_group=Polled(), raw=True,
        )
        # Every executor wake-up costs ~0.3 ms of Python here, so the timers only run when
        # they have work: each slip state restarts the watchdog period (the slip cycle
        # checks the ages itself), and the follow timer runs only while the slip state is
        # stale.
        self.watchdog_timer = self.create_timer(float(self.params["watchdog_period"]), self.on_timer)
        self.follow_timer = self.create_timer(float(self.params["base_period"]), self.on_follow, clock=steady)
        # Grasp models come per contact set (and republished): not a sensor's pace.
        self.diag = attach_diagnostics(self, ["grasp/model", "slip/state", "hand/torque_base"], self._warn,
                                       self._findings, unpaced=["grasp/model"])

    # -- helpers --------------------------------------------------------------------------
    def _on_params(self, changes: dict[str, Any]) -> str | None:
        merged = {**self.params, **changes}
        try:
            intensity = intensity_params(merged)
        except ValueError as exc:
            return str(exc)
        self.params = merged
        self.ctrl.regulator.params = intensity
        if "mode" in changes:
            self.ctrl.set_mode(str(merged["mode"]))
        self.cycle.watchdog_timeout = float(merged["watchdog_timeout"])
        self.models.max_age = float(merged["watchdog_timeout"])
        self.pairer.budget = float(merged["model_wait"])
        return None

    def _findings(self) -> tuple[list[tuple[int, str]], dict[str, Any]]:
        found = []
        if self.cycle.stale and self.cycle.model_time is not None:
            age = self._now() - (self.cycle.slip_time if self.cycle.slip_time is not None else -math.inf)
            found.append((ERROR if age > 1.0 else WARN, f"watchdog: {self.cycle.stale_reason}"))
        out = self.ctrl.regulator
        return found, {"mode": self.ctrl.mode, "alpha [N]": f"{out.alpha:.3f}",
                       "alpha floor [N]": f"{out.floor:.3f}", "re-slips": out.reslips, "watchdog": str(self.cycle.stale),
                       "watchdog trips": self.counts["watchdog_trips"], "late models": self.counts["late_models"],
                       "commands": self.counts["commands"]}

    def _now(self) -> float:
        return self._clock_s()

    # -- inputs ---------------------------------------------------------------------------
    def on_model(self, msg: GraspModel) -> None:
        self.diag.health.received("grasp/model", stamp_to_sec(msg.header.stamp))
        why = check_stamp(msg.header.stamp)
        if why is not None:
            self._warn(f"bad_grasp_model_{why.field}", f"grasp model skipped: {why}")
            return
        try:
            view = model_view(msg)
        except ValueError as exc:
            self._warn("bad_grasp_model", f"grasp model skipped: {exc}")
            return
        st = msg.header.stamp
        stamp = Time(sec=st.sec, nanosec=st.nanosec)
        t = stamp_to_sec(st)
        if t == self.models.newest:
            self.counts["models_republished"] += 1  # the same model again (latched, republished)
            return
        if not self.models.put(t, (view, stamp)):
            self._warn("bad_grasp_model", f"grasp model skipped: {self.models.last_refusal}")
            return
        self.counts["models"] += 1
        for p in self.pairer.release():
            self._slip_cycle(p)

    def _expire_pairs(self) -> None:
        if len(self.pairer) and self.pairer.oldest_wait() >= self.pairer.budget:
            # Models already delivered first (the executor serves timers first).
            take_pending(self.model_sub)
            for p in self.pairer.release():
                self._slip_cycle(p)

    def _apply_model(self, view: GraspModelView, stamp: Time) -> None:
        if view.joint_names != self.joint_names:
            if self.cycle.model_time is not None:
                self.cycle.clear_base()  # joint order changed: the stored tau_base no longer applies
            self._base_order = NamedOrder(view.joint_names, "tau_base", "efforts")
            self._cmd.joint_names = list(view.joint_names)
            self._status.joint_names = list(view.joint_names)
        self.joint_names = view.joint_names
        self.cycle.set_model(view)
        self._applied_model = view
        self.model_stamp = stamp

    def on_slip(self, msg: SlipState) -> None:
        self.diag.health.received("slip/state", stamp_to_sec(msg.header.stamp))
        why = first_problem(
            self._slip_order.check(msg.header.stamp),
            check_range([msg.confidence], "confidence", 0.0, 1.0),
            check_range([msg.slip_duration], "slip_duration", 0.0, 1e6, unit="s"),
        )
        if why is not None:
            self._warn(f"bad_slip_state_{why.field}", f"slip state skipped: {why}")
            return
        self._slip_order.accept(msg.header.stamp)
        if self._slip_order.restarted is not None:
            self.get_logger().warning(f"slip states: {self._slip_order.restarted}")
        self.counts["slip_states"] += 1
        st = msg.header.stamp
        slip = SlipInput(bool(msg.slip), float(msg.confidence), float(msg.slip_duration),
                         stamp_to_ns(st))
        take_pending(self.model_sub)  # models already delivered, before pairing this decision
        for p in self.pairer.add_frame(slip, slip.stamp_ns * 1e-9):
            self._slip_cycle(p)

    def _slip_cycle(self, paired: Paired[SlipInput, tuple[GraspModelView, Time]]) -> None:
        if paired.late:
            self.counts["late_models"] += 1
            self._warn("late_model", f"slip state decided after {paired.waited * 1e3:.1f} ms without a grasp model "
                       f"stamped after it - {MODEL_LAG * 1e3:g} ms ({self.counts['late_models']} so far)")
        if paired.value is not None:
            view, stamp = paired.value
            if view is not self._applied_model:
                self._apply_model(view, stamp)
            else:
                self.cycle.model_time = self.cycle.clock()  # the paired model is current
        self.take_bases()
        # The decision is built on the tau_base stamped at or before it (by stamp, not the
        # newest arrived), so the cap and the increment do not depend on arrival order.
        base = self.bases.at(paired.stamp)
        if base is not None:
            self.cycle.on_base(*base)
        self._publish(self.cycle.on_slip(paired.frame))
        self.watchdog_timer.reset()
        self._follow_while_stale()

    def on_base(self, msg: TorqueCommand) -> None:
        """Store one tau_base (taken by :meth:`take_bases`; also a valid callback)."""
        self.diag.health.received("hand/torque_base", stamp_to_sec(msg.header.stamp))
        # Without names, efforts of the model's length are in the model's joint order.
        bad = check_stamp(msg.header.stamp, allow_zero=True)
        if bad is not None:
            self._warn(f"bad_torque_base_{bad.field}", f"tau_base skipped: {bad}")
            return
        names = msg.joint_names or (self.joint_names if len(msg.effort) == len(self.joint_names) else ())
        tb, why = self._base_order.reorder(names, msg.effort)
        if tb is None:
            self._warn("bad_torque_base", f"{why}; skipped")
            return
        self.counts["torque_base"] += 1
        st = msg.header.stamp
        ns = stamp_to_ns(st)
        if not self.bases.put(ns * 1e-9, (tb, ns)):
            # A repeat of the newest (a parked simulator repeats it so that a late reader
            # gets it) is no new input; an older one must not replace the newest.
            if ns * 1e-9 == self.bases.newest:  # the newest stored (the cycle may hold an older one: by stamp)
                self.counts["torque_base_repeats"] += 1
            else:  # counted under its kind
                self._warn("reordered_torque_base", f"tau_base skipped: {self.bases.last_refusal}")
            return
        self.cycle.on_base(tb, ns)

    def take_bases(self) -> None:
        for msg in take_all_decoded(self.base_sub, TORQUE_COMMAND, self._malformed_base):
            self.on_base(msg)

    def _malformed_base(self, exc: Exception) -> None:
        self._warn("malformed_torque_base", f"tau_base skipped: {exc}")

    def on_follow(self) -> None:
        self.take_bases()
        cyc = self.cycle.follow()
        if cyc is not None:
            self._publish(cyc)
        self._follow_while_stale()

    def on_timer(self) -> None:
        self.take_bases()
        cyc = self.cycle.on_timer()
        if cyc is not None:
            self._publish(cyc)
        self._follow_while_stale()

    def _status_due(self, cyc: Cycle) -> bool:
        """Whether this cycle publishes its status (``status_period``; sensor time, so the
        statuses of a lockstep trial do not depend on the machine)."""
        period_ns = round(float(self.params["status_period"]) * 1e9)
        last = self._status_sent
        if period_ns <= 0 or last is None or cyc.cause != SLIP_STATE or cyc.tripped:
            return True
        stamp, slip, watchdog = last
        return (cyc.stamp_ns - stamp >= period_ns or cyc.stamp_ns < stamp
                or bool(cyc.out.slip) != slip or bool(cyc.out.watchdog_active) != watchdog)

    def _follow_while_stale(self) -> None:
        run_timer_while(self.follow_timer, self.cycle.following)

    # -- output ---------------------------------------------------------------------------
    def _publish(self, cyc: Cycle) -> None:
        out = cyc.out
        if cyc.tripped:
            self.counts["watchdog_trips"] += 1
            self.get_logger().warning(f"watchdog: {cyc.tripped}; reinforcement held {self.params['stale_hold']:g} s, "
                                     f"then decays at {self.params['stale_decay_rate']:g} N/s")
        stamp = _stamp(cyc.stamp_ns)
        tau_base = self.cycle.tau_base
        if cyc.has_base and tau_base is not None:
            cmd = self._cmd
            cmd.header.stamp = stamp
            cmd.effort = _f64(out.tau_cmd)
            # What RSC adds (after the clamp): a hand that runs the upstream loop itself
            # applies its own fresh tau_base plus this (TorqueCommand.msg).
            cmd.delta_effort = _f64(out.tau_cmd - tau_base)
            cmd.source = f"rsc:{out.mode}"
            cmd.stamp_source = (TorqueCommand.STAMP_SLIP_STATE if cyc.cause == SLIP_STATE
                                else TorqueCommand.STAMP_TORQUE_BASE)
            self.cmd_pub.publish(cmd)
            self.counts["commands"] += 1
        if not self._status_due(cyc):
            self.counts["statuses_thinned"] += 1
            return
        self._status_sent = (cyc.stamp_ns, bool(out.slip), bool(out.watchdog_active))
        st = self._status
        st.header.stamp = stamp
        st.mode = out.mode
        model = self.ctrl.model
        st.num_contacts = model.n if model is not None else 0
        st.f0_star = _f64(out.f0)
        st.alpha = float(out.alpha)
        st.alpha_max = float(out.alpha_max) if math.isfinite(out.alpha_max) else float("inf")
        st.delta_tau = _f64(out.delta_tau)
        st.slip = out.slip
        st.qp_status = int(out.qp_status)
        st.qp_solve_time_ms = float(out.qp_solve_time_ms)
        st.qp_iterations = int(out.qp_iterations)
        st.watchdog_active = bool(out.watchdog_active)
        reasons = [r for r in (out.watchdog_reason, "" if cyc.has_base else "no tau_base received yet") if r]
        st.watchdog_reason = "; ".join(reasons)
        st.grasp_model_stamp = self.model_stamp
        st.torque_base_stamp = _stamp(self.cycle.tau_base_stamp_ns)
        self.status_pub.publish(st)


def main(args: list[str] | None = None) -> int:
    return run_node(InternalForceControllerNode, args)
