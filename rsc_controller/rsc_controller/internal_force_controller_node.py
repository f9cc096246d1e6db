"""Node ``internal_force_controller``: grasp model + slip state + tau_base in, torque command out.

Subscribes ``grasp/model`` (rsc_msgs/GraspModel, reliable + transient local),
``slip/state`` (rsc_msgs/SlipState, reliable), ``hand/torque_base``
(rsc_msgs/TorqueCommand, reliable) and ``joint_states`` (sensor QoS); publishes
``hand/torque_command`` (rsc_msgs/TorqueCommand) and ``controller/status``
(rsc_msgs/ControllerStatus), both reliable.

- Every grasp model solves the profile QP (warm-started while contact_set_version is
  unchanged, re-initialized when it changes).
- Every slip state advances the intensity regulation and publishes a command, stamped
  with the slip state's header.stamp (PzE sensor time).
- Every tau_base publishes a command with the current alpha, stamped with the last
  slip state's stamp while it is fresh, else with the tau_base stamp.
- A timer (``watchdog_period``, node clock: /clock under use_sim_time) checks input
  ages (time since reception): slip state or grasp model older than
  ``watchdog_timeout`` -> alpha decays to 0, the command falls back to tau_base at once
  (published on the transition), the status says why.
- No command is published before the first tau_base (the controller only adds to it).
  Joint states are only tracked (age, count): J comes with the grasp model.

The control law is :class:`rsc_controller.controller.InternalForceController`.
"""

from __future__ import annotations

import math
from collections import Counter
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from rclpy.node import Node
from sensor_msgs.msg import JointState

from rsc_common.conversions import NamedOrder, matrix_from
from rsc_common.node_runtime import run_node
from rsc_common.params import ParameterRefused, ParamSpec, declare_parameters
from rsc_common.qos import LATCHED, RELIABLE, SENSOR, overridable
from rsc_common.warnings import ThrottledWarner
from rsc_controller.controller import MODES, ControlOutput, GraspModelView, InternalForceController, watchdog
from rsc_controller.intensity import IntensityParams
from rsc_description import JOINT_NAMES, default_hand
from rsc_msgs.msg import ControllerStatus, GraspModel, SlipState, TorqueCommand

PARAMS = (
    ParamSpec("mode", "internal_force", "Reaction to slip.", choices=MODES),
    ParamSpec("watchdog_timeout", 0.05, "Age beyond which slip state or grasp model are stale [s].", low=0.001, high=10.0),
    ParamSpec("watchdog_period", 0.005, "Period of the watchdog check [s].", low=0.0005, high=1.0, read_only=True),
    ParamSpec("alpha_rate", 200.0, "Growth rate of the force intensity while slipping, at confidence 1 [N/s].", low=0.0, high=10000.0),
    ParamSpec("duration_gain", 0.0, "Extra relative growth per second of ongoing slip [1/s].", low=0.0, high=1000.0),
    ParamSpec("hold_time", 0.2, "Time alpha is held after slip stops [s].", low=0.0, high=60.0),
    ParamSpec("decay_rate", 30.0, "Linear decay of alpha after the hold, and under the watchdog [N/s].", low=0.0, high=10000.0),
    ParamSpec("alpha_limit", 40.0, "Absolute cap on the force intensity [N].", low=0.0, high=1000.0),
    ParamSpec("single_step", False, "The paper's prototype: one step of step_size per slip onset, held [bool]."),
    ParamSpec("step_size", 10.0, "Intensity step per slip onset when single_step is true [N].", low=0.0, high=1000.0),
    ParamSpec("max_dt", 0.05, "Longest integration step of alpha (gaps are not integrated) [s].", low=0.0, high=1.0),
    ParamSpec("warn_period", 2.0, "Shortest interval between two warnings of one kind [s].", low=0.0, high=3600.0),
)

_INTENSITY = {
    "alpha_rate": "rate", "duration_gain": "duration_gain", "hold_time": "hold_time", "decay_rate": "decay_rate",
    "alpha_limit": "alpha_limit", "single_step": "single_step", "step_size": "step_size", "max_dt": "max_dt",
}


def intensity_params(values: dict[str, Any]) -> IntensityParams:
    p = IntensityParams(**{dst: values[src] for src, dst in _INTENSITY.items()})
    p.validate()
    return p


def model_view(msg: GraspModel) -> GraspModelView:
    """Core view of a GraspModel message (ValueError naming the inconsistent field)."""
    n, m, k = int(msg.num_contacts), int(msg.num_joints), int(msg.null_space_dim)
    if len(msg.joint_names) != m:
        raise ValueError(f"joint_names has {len(msg.joint_names)} names, num_joints = {m}")
    if len(msg.contact_links) != n:
        raise ValueError(f"contact_links has {len(msg.contact_links)} entries, num_contacts = {n}")
    G = matrix_from(msg.grasp_matrix, 6, 3 * n, "grasp_matrix")
    J = matrix_from(msg.hand_jacobian, 3 * n, m, "hand_jacobian")
    V = matrix_from(msg.null_space_basis, 3 * n, k, "null_space_basis")
    lo = np.asarray(msg.tau_min, dtype=float)
    hi = np.asarray(msg.tau_max, dtype=float)
    if lo.shape != (m,) or hi.shape != (m,):
        raise ValueError(f"tau_min/tau_max: expected {m} values, got {lo.size}/{hi.size}")
    for what, arr in (("grasp_matrix", G), ("hand_jacobian", J), ("null_space_basis", V), ("tau_min", lo), ("tau_max", hi)):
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


def _copy(stamp: Time) -> Time:
    return Time(sec=stamp.sec, nanosec=stamp.nanosec)


class InternalForceControllerNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("internal_force_controller", **kwargs)
        self.params = declare_parameters(self, PARAMS, on_change=self._on_params)
        try:
            intensity = intensity_params(self.params)
        except ValueError as exc:
            raise ParameterRefused(str(exc)) from exc
        tau_min, tau_max = default_hand().torque_limits()
        self.ctrl = InternalForceController(str(self.params["mode"]), tau_min, tau_max, intensity)
        self.joint_names: tuple[str, ...] = JOINT_NAMES
        self.counts: Counter[str] = Counter()
        self._warn = ThrottledWarner(self, lambda: self.params["warn_period"], self.counts)
        self.tau_base: np.ndarray | None = None
        self.tau_base_stamp = Time()
        self.slip: SlipState | None = None
        self.slip_time: float | None = None
        self.model_time: float | None = None
        self.model_stamp = Time()
        self.joint_state_time: float | None = None
        self._stale = True
        self._stale_reason = "no slip state received; no grasp model received"
        self._base_order = NamedOrder(self.joint_names, "tau_base", "efforts")
        self.cmd_pub = self.create_publisher(TorqueCommand, "hand/torque_command", RELIABLE, qos_overriding_options=overridable())
        self.status_pub = self.create_publisher(ControllerStatus, "controller/status", RELIABLE, qos_overriding_options=overridable())
        self.create_subscription(GraspModel, "grasp/model", self.on_model, LATCHED, qos_overriding_options=overridable())
        self.create_subscription(SlipState, "slip/state", self.on_slip, RELIABLE, qos_overriding_options=overridable())
        self.create_subscription(TorqueCommand, "hand/torque_base", self.on_base, RELIABLE, qos_overriding_options=overridable())
        self.create_subscription(JointState, "joint_states", self.on_joints, SENSOR, qos_overriding_options=overridable())
        self.create_timer(float(self.params["watchdog_period"]), self.on_timer)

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
        return None

    def _now(self) -> float:
        return self.get_clock().now().nanoseconds * 1e-9

    def _check(self, now: float) -> tuple[bool, str]:
        return watchdog(now, self.slip_time, self.model_time, float(self.params["watchdog_timeout"]))

    # -- inputs ---------------------------------------------------------------------------
    def on_model(self, msg: GraspModel) -> None:
        try:
            view = model_view(msg)
        except ValueError as exc:
            self._warn("bad_grasp_model", f"grasp model skipped: {exc}")
            return
        if view.joint_names != self.joint_names:
            if self.model_time is not None:
                self.tau_base = None  # joint order changed: the stored tau_base no longer applies
            self._base_order = NamedOrder(view.joint_names, "tau_base", "efforts")
        self.joint_names = view.joint_names
        self.ctrl.set_model(view)
        self.model_time = self._now()
        self.model_stamp = _copy(msg.header.stamp)
        self.counts["models"] += 1

    def on_slip(self, msg: SlipState) -> None:
        for what, v in (("confidence", msg.confidence), ("slip_duration", msg.slip_duration)):
            if not math.isfinite(v):
                self._warn("bad_slip_state", f"slip state with non-finite {what}; skipped")
                return
        self.slip = msg
        self.slip_time = self._now()
        self.counts["slip_states"] += 1
        self.cycle(advance=True, stamp=msg.header.stamp)

    def on_base(self, msg: TorqueCommand) -> None:
        # Without names, efforts of the model's length are in the model's joint order.
        names = msg.joint_names or (self.joint_names if len(msg.effort) == len(self.joint_names) else ())
        tb, why = self._base_order.reorder(names, msg.effort)
        if tb is None:
            self._warn("bad_torque_base", f"{why}; skipped")
            return
        self.tau_base = tb
        self.tau_base_stamp = _copy(msg.header.stamp)
        self.counts["torque_base"] += 1
        now = self._now()
        stale, _ = self._check(now)
        stamp = self.slip.header.stamp if (self.slip is not None and not stale) else msg.header.stamp
        self.cycle(advance=False, stamp=stamp)

    def on_joints(self, msg: JointState) -> None:
        self.joint_state_time = self._now()
        self.counts["joint_states"] += 1

    def on_timer(self) -> None:
        now = self._now()
        stale, why = self._check(now)
        if stale:
            became = not self._stale
            self._stale, self._stale_reason = True, why
            # Decay alpha; publish on the transition so the hand drops the increment now.
            out = self._step(now, advance=True)
            if became and out is not None:
                self.counts["watchdog_trips"] += 1
                self.get_logger().warning(f"watchdog: {why}; command falls back to tau_base")
                self._publish(out, self.tau_base_stamp)
        else:
            self._stale, self._stale_reason = False, ""

    # -- cycle ----------------------------------------------------------------------------
    def _step(self, now: float, advance: bool) -> ControlOutput | None:
        stale, why = self._check(now)
        self._stale, self._stale_reason = stale, why
        slip = self.slip
        flag = bool(slip.slip) if slip is not None else False
        conf = float(slip.confidence) if slip is not None else 0.0
        dur = float(slip.slip_duration) if slip is not None else 0.0
        tb = self.tau_base if self.tau_base is not None else np.zeros(len(self.joint_names))
        if tb.shape != self.ctrl.tau_limits[0].shape:
            return None
        out = self.ctrl.step(now, flag, conf, dur, tb, stale=stale, watchdog_reason=why, advance=advance)
        return out

    def cycle(self, advance: bool, stamp: Time) -> None:
        out = self._step(self._now(), advance)
        if out is None:
            return
        self._publish(out, stamp)

    def _publish(self, out: ControlOutput, stamp: Time) -> None:
        stamp = _copy(stamp)
        if self.tau_base is not None:
            cmd = TorqueCommand()
            cmd.header.stamp = stamp
            cmd.joint_names = list(self.joint_names)
            cmd.effort = out.tau_cmd.tolist()
            # What RSC adds (after the clamp): a hand that runs the upstream loop itself
            # applies its own fresh tau_base plus this (TorqueCommand.msg).
            cmd.delta_effort = (out.tau_cmd - self.tau_base).tolist()
            cmd.source = f"rsc:{out.mode}"
            self.cmd_pub.publish(cmd)
            self.counts["commands"] += 1
        st = ControllerStatus()
        st.header.stamp = stamp
        st.mode = out.mode
        st.joint_names = list(self.joint_names)
        model = self.ctrl.model
        st.num_contacts = model.n if model is not None else 0
        st.f0_star = np.asarray(out.f0, dtype=float).tolist()
        st.alpha = float(out.alpha)
        st.alpha_max = float(out.alpha_max) if math.isfinite(out.alpha_max) else float("inf")
        st.delta_tau = out.delta_tau.tolist()
        st.slip = out.slip
        st.qp_status = int(out.qp_status)
        st.qp_solve_time_ms = float(out.qp_solve_time_ms)
        st.qp_iterations = int(out.qp_iterations)
        st.watchdog_active = bool(out.watchdog_active)
        reasons = [r for r in (out.watchdog_reason, "" if self.tau_base is not None else "no tau_base received yet") if r]
        st.watchdog_reason = "; ".join(reasons)
        st.grasp_model_stamp = _copy(self.model_stamp)
        st.torque_base_stamp = _copy(self.tau_base_stamp)
        self.status_pub.publish(st)


def main(args: list[str] | None = None) -> int:
    return run_node(InternalForceControllerNode, args)
