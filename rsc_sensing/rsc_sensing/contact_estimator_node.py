"""Node ``contact_estimator``: PzR taxel frames + joint states in, contact set out.

Subscribes ``tactile/pzr/frames`` (rsc_msgs/PzrFrame, sensor QoS) and ``joint_states``
(sensor_msgs/JointState, sensor QoS, history ``joint_buffer_size``), publishes
``contacts`` (rsc_msgs/ContactSet, reliable) once per PzR frame, stamped with the PzR
frame's stamp, positions and normals in the palm frame, with the joint positions they were
computed from (``joint_names``, ``joint_positions``: the grasp model's J uses the same
configuration). The joint state used is the
newest one stamped at or before the PzR stamp (rsc_common.pairing, the policy of every
node that pairs streams). A frame waits (at most ``joint_wait`` of steady wall time) until a
joint state stamped after it has arrived, which makes that choice final whatever the
arrival order: the contact set depends on stamps only (lockstep runs are bit for bit).
Past the wait the frame is computed with the joint states present, counted
(``late_joint_state``) and warned. If the joint state is older than ``max_joint_state_age``
the kinematics is stale and every pad is dropped (detection state still advances). Pads that cannot be used (missing, wrong size, non-finite
taxels, unknown name, pitch mismatch, duplicates) are dropped and listed in
``dropped_pads`` / ``dropped_reasons``, with a throttled warning.

Joint states come at 1 kHz, PzR frames at ~100 Hz: the joint-state subscription has no
callback (:class:`Polled`). Its messages wait in the middleware's history, and each PzR
frame first takes those that arrived into the buffer (checked one by one, malformed ones
skipped with a warning, as a callback would), then picks the one of its stamp. While a
frame waits for its joint state, a 1 ms steady timer takes them (it is cancelled when no
frame waits).

The estimation itself is :class:`rsc_sensing.contact_estimation.ContactEstimator`.

Input validation (rsc_common.validation), at the top of each callback: a PzR frame whose
stamp is invalid (nanosec >= 10^9, zero, negative, beyond the far-future bound) or not
after the previous frame's (one more than ``restart_after`` earlier restarts the stream)
is dropped, no contact set is published for it; a joint state with an invalid or
non-increasing stamp, a duplicated or missing joint, or a position outside the hand's limits
(rsc_description) widened by ``JOINT_LIMIT_MARGIN`` is skipped (velocity and effort are not
used here, so not checked: a bad one does not cost the positions). Each with a throttled
warning per field that names the field and the value.
"""

from __future__ import annotations

import array
from collections import Counter
from typing import Any

import numpy as np
from builtin_interfaces.msg import Time
from geometry_msgs.msg import Point, Vector3
from rclpy.clock import Clock, ClockType
from rclpy.node import Node
from rclpy.qos import QoSProfile
from sensor_msgs.msg import JointState

from rsc_common.cdr import JOINT_STATE
from rsc_common.conversions import stamp_to_sec
from rsc_common.diagnostics import attach as attach_diagnostics
from rsc_common.node_runtime import run_node
from rsc_common.pairing import FramePairer, Paired, StampedBuffer
from rsc_common.params import ParameterRefused, ParamSpec, config_from, declare_parameters, specs_of
from rsc_common.qos import RELIABLE, SENSOR, fresh, overridable
from rsc_common.subscriptions import POLL_PERIOD, Polled, as_time, decoding, run_timer_while, take_all_decoded
from rsc_common.validation import (
    DEFAULT_RESTART_AFTER,
    JOINT_LIMIT_MARGIN,
    JointStateCheck,
    StampOrder,
    joint_position_limits,
)
from rsc_common.warnings import ThrottledWarner
from rsc_description.hand import JOINT_NAMES, PAD_NAMES, default_hand
from rsc_msgs.msg import Contact, ContactSet, PzrFrame
from rsc_sensing.contact_config import ContactEstimatorConfig
from rsc_sensing.contact_estimation import PALM_FRAME, ContactEstimator
from rsc_sensing.pad_load import read_pads

PARAMS = (
    # reset_after stays the core's default: the node restarts a stream by stamp (restart_after)
    *specs_of(ContactEstimatorConfig, exclude=("reset_after",)),
    ParamSpec("max_joint_state_age", 0.05, "Oldest joint state usable for kinematics [s].", low=0.0, high=10.0),
    ParamSpec(
        "joint_wait", 0.005,
        "Longest wall time a PzR frame waits for a joint state stamped after it (which makes its joint-state "
        "pairing final); past it the frame is computed with the joint states present and counted late [s].",
        low=0.0, high=60.0,
    ),
    ParamSpec("joint_buffer_size", 50, "Joint states kept for time matching [messages].", low=1, high=10000, read_only=True),
    ParamSpec(
        "restart_after", DEFAULT_RESTART_AFTER,
        "A PzR frame or joint state stamped more than this before the newest one of its stream restarts the "
        "stream; less before, it is a duplicate or reordered message and dropped [s].",
        low=0.0, high=3600.0,
    ),
    ParamSpec("warn_period", 2.0, "Shortest interval between two warnings of one kind [s].", low=0.0, high=3600.0),
)


def _config(values: dict[str, Any]) -> ContactEstimatorConfig:
    return config_from(ContactEstimatorConfig, values)


class ContactEstimatorNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("contact_estimator", **kwargs)
        self.params = declare_parameters(self, PARAMS, on_change=self._on_params)
        try:
            config = _config(self.params)
        except ValueError as exc:
            raise ParameterRefused(str(exc)) from exc
        self.estimator = ContactEstimator(config=config)
        self.pad = self.estimator.hand.pad
        self.joints: StampedBuffer[tuple[Time, np.ndarray]] = self._joint_buffer()
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.pairer: FramePairer[tuple[PzrFrame, dict, dict], tuple[Time, np.ndarray]] = FramePairer(
            self.joints, float(self.params["joint_wait"]), lambda: steady.now().nanoseconds * 1e-9)
        self._joint_names = list(JOINT_NAMES)
        self._joint_check = JointStateCheck(
            JOINT_NAMES, joint_position_limits(default_hand().joint_limits(), JOINT_NAMES), JOINT_LIMIT_MARGIN
        )
        self._frame_stamps = StampOrder("header.stamp", self.params["restart_after"])
        self._joint_stamps = StampOrder("header.stamp", self.params["restart_after"])
        #: Counts of frames, publications and each kind of problem (for tests and diagnostics).
        self.counts: Counter[str] = Counter()
        self._warn = ThrottledWarner(self, lambda: self.params["warn_period"], self.counts)
        self.pub = self.create_publisher(ContactSet, "contacts", fresh(RELIABLE), qos_overriding_options=overridable())
        self.create_subscription(
            PzrFrame, "tactile/pzr/frames", self.on_frame, fresh(SENSOR), qos_overriding_options=overridable()
        )
        # Taken at each PzR frame: the middleware keeps as many as the buffer does.
        joint_qos = QoSProfile(history=SENSOR.history, depth=int(self.params["joint_buffer_size"]), reliability=SENSOR.reliability,
                               durability=SENSOR.durability)
        # Taken as bytes and decoded straight into arrays (rsc_common.cdr): ~40 us less per message.
        self.joint_sub = self.create_subscription(
            JointState, "joint_states", decoding(JOINT_STATE, self.on_joints, self._malformed_joints), fresh(joint_qos),
            qos_overriding_options=overridable(), callback_group=Polled(), raw=True,
        )
        # Runs only while a frame waits for its joint state (polled subscription: no callback).
        self._joint_poll = self.create_timer(POLL_PERIOD, self._poll_joints, clock=steady)
        self._joint_poll.cancel()
        self.diag = attach_diagnostics(self, ["tactile/pzr/frames", "joint_states"], self._warn)

    # -- parameters -----------------------------------------------------------------------
    def _on_params(self, changes: dict[str, Any]) -> str | None:
        merged = {**self.params, **changes}
        try:
            config = _config(merged)
        except ValueError as exc:
            return str(exc)
        self.params = merged
        self.estimator.set_config(config)
        self._frame_stamps.restart_after = self._joint_stamps.restart_after = float(merged["restart_after"])
        self.pairer.budget = float(merged["joint_wait"])
        return None

    # -- joint states ---------------------------------------------------------------------
    def on_joints(self, msg: JointState) -> None:
        self.diag.health.received("joint_states", stamp_to_sec(msg.header.stamp))
        # Positions only: the node uses nothing else, so a bad velocity or effort neither
        # costs a check at 1 kHz nor throws away good positions.
        checked, why = self._joint_check.check(msg.name, msg.position)
        if why is None:
            why = self._joint_stamps.check(msg.header.stamp)
        if why is not None:
            self._warn(f"invalid_joint_{why.field}", f"joint state skipped: {why}")
            return
        assert checked is not None
        self._joint_stamps.accept(msg.header.stamp)
        if self._joint_stamps.restarted is not None:
            self._warn("joint_stamp_restart", f"joint state {self._joint_stamps.restarted}")
            self.joints = self.pairer.values = self._joint_buffer()
        self.joints.put(stamp_to_sec(msg.header.stamp), (msg.header.stamp, checked["position"]))
        if len(self.pairer):  # a frame waiting for this joint state (also when fed as a callback)
            self._release(self.pairer.release())

    def take_joints(self) -> None:
        """Buffer the joint states that arrived since the last PzR frame."""
        for msg in take_all_decoded(self.joint_sub, JOINT_STATE, self._malformed_joints):
            self.on_joints(msg)

    def _malformed_joints(self, exc: Exception) -> None:
        self._warn("malformed_joint_state", f"joint state skipped: {exc}")

    def _joint_buffer(self) -> StampedBuffer[tuple[Time, np.ndarray]]:
        return StampedBuffer(max_age=float(self.params["max_joint_state_age"]), maxlen=int(self.params["joint_buffer_size"]))

    def _poll_joints(self) -> None:
        """While frames wait: take the joint states that arrived (releasing the frames they make
        final), and the frames past their wait."""
        self.take_joints()
        self._release(self.pairer.release())

    def flush(self) -> None:
        """Compute the frames still waiting for a joint state now (the end of the input), late."""
        self._release(self.pairer.release(flush=True))

    def _release(self, ready: list[Paired[tuple[PzrFrame, dict, dict], tuple[Time, np.ndarray]]]) -> None:
        for p in ready:
            if p.late:  # counted under its kind
                self._warn("late_joint_state",
                           f"PzR frame computed without a joint state stamped after it ({p.waited * 1e3:.1f} ms waited, "
                           f"joint_wait {self.pairer.budget * 1e3:.1f} ms)")
            self._estimate(*p.frame, p.stamp)
        run_timer_while(self._joint_poll, len(self.pairer) > 0)

    def _joints_at(self, t: float) -> tuple[np.ndarray | None, Time, str]:
        """The joint positions of the newest joint state stamped at or before ``t``."""
        if not len(self.joints):
            return None, Time(), "no joint state received"
        limit = float(self.params["max_joint_state_age"])
        found = self.joints.before(t)
        if found is None:
            return None, Time(), "stale joint state: none is stamped at or before the PzR stamp"
        tj, (stamp, q) = found
        if t - tj > limit:
            return None, stamp, (f"stale joint state: the newest at or before the PzR stamp is {(t - tj) * 1e3:.1f} ms "
                                 f"older (limit {limit * 1e3:.1f} ms)")
        return q, stamp, ""

    # -- PzR frames -----------------------------------------------------------------------
    def on_frame(self, msg: PzrFrame) -> None:
        self.diag.health.received("tactile/pzr/frames", stamp_to_sec(msg.header.stamp))
        self.counts["frames"] += 1
        why = self._frame_stamps.check(msg.header.stamp)
        if why is not None:
            self._warn(f"invalid_{why.field}", f"PzR frame dropped: {why}")
            return
        self._frame_stamps.accept(msg.header.stamp)
        if self._frame_stamps.restarted is not None:
            self._warn("stamp_restart", f"PzR {self._frame_stamps.restarted}")
        t = stamp_to_sec(msg.header.stamp)
        pad = self.pad
        pads, rejected = read_pads(msg.pads, self.estimator.pad_names, pad.rows, pad.cols, pad.pitch)
        self.take_joints()
        self._release(self.pairer.add_frame((msg, pads, rejected), t))

    def _estimate(self, msg: PzrFrame, pads: dict, rejected: dict, t: float) -> None:
        """One contact set from a frame whose joint-state pairing is final (or late)."""
        q, q_stamp, q_problem = self._joints_at(t)
        try:
            contacts = self.estimator.update(pads, q, t, q_problem=q_problem)
        except ValueError as exc:
            # Only a non-finite frame time reaches here: the whole frame is unusable.
            self._warn("bad_frame", f"PzR frame skipped: {exc}")
            return
        dropped = dict(self.estimator.dropped)
        dropped.update(rejected)
        out = ContactSet()
        out.header.stamp = msg.header.stamp
        out.header.frame_id = PALM_FRAME
        out.joint_state_stamp = as_time(q_stamp)
        if q is not None:  # the configuration of the positions below (the grasp model's J uses it)
            out.joint_names = self._joint_names
            out.joint_positions = array.array("d", np.ascontiguousarray(q, dtype=np.float64).tobytes())
        out.contacts = [self._contact_msg(c) for c in contacts]
        order = [n for n in PAD_NAMES if n in dropped] + sorted(n for n in dropped if n not in PAD_NAMES)
        out.dropped_pads = order
        out.dropped_reasons = [dropped[n] for n in order]
        if dropped:
            first = order[0]
            self._warn("dropped_pads", f"{len(order)} pad(s) dropped, e.g. {first}: {dropped[first]}")
        self.pub.publish(out)
        self.counts["published"] += 1

    @staticmethod
    def _contact_msg(c: Any) -> Contact:
        p, n, lp = c.position, c.normal, c.pad_position
        return Contact(
            pad_name=c.pad_name,
            link=c.link,
            position=Point(x=float(p[0]), y=float(p[1]), z=float(p[2])),
            normal=Vector3(x=float(n[0]), y=float(n[1]), z=float(n[2])),
            pad_position=Point(x=float(lp[0]), y=float(lp[1]), z=float(lp[2])),
            area=c.area,
            pressure_sum=c.pressure_sum,
            force_estimate=c.force_estimate,
            confidence=c.confidence,
        )


def main(args: list[str] | None = None) -> int:
    return run_node(ContactEstimatorNode, args)
