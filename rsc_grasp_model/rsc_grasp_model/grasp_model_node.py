"""Node ``grasp_model``: contact set in, grasp model out.

Subscribes ``contacts`` (rsc_msgs/ContactSet, reliable); publishes ``grasp/model``
(rsc_msgs/GraspModel, reliable + transient local) once per contact set, stamped with that
contact set's stamp (the controller pairs its slip decisions with models by stamp, so
every set's model must exist); the ``publish_rate`` timer only models a set that was not
modelled yet, and never republishes an old one (it would look fresh to the controller).
The model itself is :class:`rsc_grasp_model.model.GraspModeler`.

It never crashes on a contact set: one that cannot give a model (fewer than two
contacts, coincident or collinear contacts, NaN, a unit error, an unknown link, a frame
other than the palm, joint positions outside the hand's limits) is published with
graspable = false and the reason, and counted.

The hand Jacobian is built at the joint positions the contact set carries
(``joint_names`` / ``joint_positions``: the joint state the contact estimator computed the
contact positions with), so G and J describe one configuration, and the node needs no
1 kHz joint-state stream of its own (it had one until issue 11: ~10 % of a core at x1 for
positions it used at 100 Hz). A set without joint positions gives G but no controllable
direction (J unknown), with the reason.

Input validation (rsc_common.validation), at the top of each callback: a contact set whose
stamp is invalid (nanosec >= 10^9, zero, negative, beyond the far-future bound) or not
after the previous set's (one more than ``restart_after`` earlier restarts the stream)
is dropped: no model is published for it. A contact whose position is farther than
``MAX_CONTACT_DISTANCE`` from the palm (or not finite), or whose normal is not finite,
makes the set ungraspable (published, graspable = false, the reason naming the contact);
so do joint positions with a duplicated or missing joint, a length other than the names',
or a value outside the hand's limits (rsc_description) widened by ``JOINT_LIMIT_MARGIN``.
Each with a throttled warning per field that names the field and the value.
"""

from __future__ import annotations

import array
from collections import Counter
from typing import Any

import numpy as np
from rclpy.node import Node

from rsc_common.conversions import stamp_to_sec
from rsc_common.diagnostics import attach as attach_diagnostics
from rsc_common.node_runtime import clock_seconds, run_node
from rsc_common.params import ParamSpec, config_from, declare_parameters, specs_of
from rsc_common.qos import LATCHED, RELIABLE, fresh, overridable
from rsc_common.validation import (
    DEFAULT_RESTART_AFTER,
    JOINT_LIMIT_MARGIN,
    JointStateCheck,
    StampOrder,
    invalid,
    joint_position_limits,
)
from rsc_common.warnings import ThrottledWarner
from rsc_description.hand import default_hand
from rsc_description.kinematics import HandKinematics
from rsc_grasp_model.contacts import MAX_CONTACT_DISTANCE  # [m] beyond: not on the hand (refused)
from rsc_grasp_model.model import GraspModelConfig, GraspModeler, GraspModelResult
from rsc_msgs.msg import ContactSet, GraspModel

PALM_FRAME = "palm"

PARAMS = (
    ParamSpec("publish_rate", 50.0, "Rate of model republication [Hz] (also on every contact-set change).", low=0.1, high=1000.0),
    *specs_of(GraspModelConfig),
    ParamSpec(
        "contact_timeout", 0.25,
        "Stop republishing when the newest contact set is older than this (the controller's watchdog then trips) [s].",
        low=0.001, high=3600.0,
    ),
    ParamSpec(
        "restart_after", DEFAULT_RESTART_AFTER,
        "A contact set stamped more than this before the newest one restarts the stream; less before, it is a "
        "duplicate or reordered set and dropped [s].",
        low=0.0, high=3600.0,
    ),
    ParamSpec("urdf", "", "Gripper URDF path; empty = rsc_description's URDF [path].", read_only=True),
    ParamSpec("warn_period", 2.0, "Shortest interval between two warnings of one kind [s].", low=0.0, high=3600.0),
)


def _f64(x: np.ndarray) -> array.array:
    """float64[] field value without a per-element conversion (row-major)."""
    return array.array("d", np.ascontiguousarray(x, dtype=np.float64).tobytes())


def _as_stamp_copy(stamp: Any) -> Any:
    from builtin_interfaces.msg import Time

    return Time(sec=stamp.sec, nanosec=stamp.nanosec)


def model_message(result: GraspModelResult, header: Any, version: int) -> GraspModel:
    """GraspModel message of a core result (row-major matrices, see GraspModel.msg)."""
    msg = GraspModel()
    msg.header.stamp = _as_stamp_copy(header.stamp)
    msg.header.frame_id = PALM_FRAME
    n = result.positions.shape[0]
    m = len(result.joint_names)
    msg.num_contacts = n
    msg.num_joints = m
    msg.controllable_dim = result.V.shape[1] if n else 0
    msg.uncontrollable_dim = result.uncontrollable_dim if n else 0
    msg.joint_names = list(result.joint_names)
    msg.contact_pads = list(result.pads) if n else []
    msg.contact_links = list(result.links) if n else []
    msg.contact_positions = _f64(result.positions)
    msg.contact_frames = _f64(result.frames)
    msg.grasp_matrix = _f64(result.G)
    msg.hand_jacobian = _f64(result.J)
    msg.controllable_basis = _f64(result.V) if n else []
    msg.tau_min = _f64(result.tau_min)
    msg.tau_max = _f64(result.tau_max)
    msg.graspable = bool(result.graspable)
    msg.controllable = bool(result.controllable)
    msg.reason = result.reason
    msg.contact_set_version = version
    msg.compute_time_ms = float(result.compute_time_ms)
    return msg


class GraspModelNode(Node):
    def __init__(self, **kwargs: Any) -> None:
        super().__init__("grasp_model", **kwargs)
        self._clock_s = clock_seconds(self)
        self.params = declare_parameters(self, PARAMS, on_change=self._on_params)
        urdf = str(self.params["urdf"]) or None
        self.kin = HandKinematics(urdf)
        self.modeler = GraspModeler(self.kin)
        self._apply_tolerances(self.params)
        self.counts: Counter[str] = Counter()
        self._warn = ThrottledWarner(self, lambda: self.params["warn_period"], self.counts)
        limits = default_hand().joint_limits()
        known = [n for n in self.kin.joint_names if n in limits]
        self._joint_check = JointStateCheck(
            self.kin.joint_names,
            joint_position_limits(limits, self.kin.joint_names) if len(known) == len(self.kin.joint_names) else None,
            JOINT_LIMIT_MARGIN,
        )
        self._set_stamps = StampOrder("header.stamp", self.params["restart_after"])
        #: The joint positions of the last contact set modelled (None: it carried none).
        self.q: np.ndarray | None = None
        self.latest: ContactSet | None = None
        self.latest_time = 0.0
        self._pads: tuple[str, ...] | None = None
        self.version = 0
        self.pub = self.create_publisher(GraspModel, "grasp/model", fresh(LATCHED), qos_overriding_options=overridable())
        self.create_subscription(ContactSet, "contacts", self.on_contacts, fresh(RELIABLE), qos_overriding_options=overridable())
        self._published_stamp = None
        self.timer = self.create_timer(1.0 / float(self.params["publish_rate"]), self.on_timer)
        self.diag = attach_diagnostics(self, ["contacts"], self._warn)

    # -- parameters -----------------------------------------------------------------------
    def _apply_tolerances(self, values: dict[str, Any]) -> None:
        self.modeler.config = config_from(GraspModelConfig, values)

    def _on_params(self, changes: dict[str, Any]) -> str | None:
        merged = {**self.params, **changes}
        self.params = merged
        self._apply_tolerances(merged)
        self._set_stamps.restart_after = float(merged["restart_after"])
        if "publish_rate" in changes:
            self.timer.cancel()
            self.destroy_timer(self.timer)
            self.timer = self.create_timer(1.0 / float(merged["publish_rate"]), self.on_timer)
        return None

    # -- inputs ---------------------------------------------------------------------------
    def joint_positions(self, msg: ContactSet) -> tuple[np.ndarray | None, str]:
        """The joint positions a contact set was computed with, in the model's joint order:
        (q, "") or (None, "") if it carries none, (None, why) if they are unusable."""
        if len(msg.joint_names) == 0 and len(msg.joint_positions) == 0:
            return None, ""
        checked, why = self._joint_check.check(msg.joint_names, msg.joint_positions)
        if why is not None:
            self._warn(f"invalid_joint_{why.field}", f"contact set refused, its joint_positions: {why}")
            return None, f"joint_positions: {why}"
        assert checked is not None
        return checked["position"], ""

    def on_contacts(self, msg: ContactSet) -> None:
        self.diag.health.received("contacts", stamp_to_sec(msg.header.stamp))
        self.counts["contact_sets"] += 1
        why = self._set_stamps.check(msg.header.stamp)
        if why is not None:
            self._warn(f"invalid_{why.field}", f"contact set dropped, no model published: {why}")
            return
        self._set_stamps.accept(msg.header.stamp)
        if self._set_stamps.restarted is not None:
            self._warn("stamp_restart", f"contact set {self._set_stamps.restarted}")
        self.latest = msg
        self.latest_time = self._now()
        pads = tuple(c.pad_name for c in msg.contacts)
        if pads != self._pads:
            self._pads = pads
            self.version += 1
        # One model per contact set, stamped with it: a consumer pairs models with its
        # decisions by stamp (rsc_controller), so each set's model must exist, whenever
        # it is computed (a timer on a lockstep simulator's clock stops while it waits).
        self.publish_model()

    def _now(self) -> float:
        return self._clock_s()

    def on_timer(self) -> None:
        if self.latest is None:
            return
        if self._now() - self.latest_time > float(self.params["contact_timeout"]):
            # Republishing an old contact set would look fresh downstream.
            self.counts["contacts_stale"] += 1
            return
        if self._published_stamp != self.latest.header.stamp:
            self.publish_model()  # a set not modelled yet (never, while every set is)

    # -- model ----------------------------------------------------------------------------
    def compute(self, msg: ContactSet) -> GraspModelResult:
        if msg.header.frame_id not in ("", PALM_FRAME):
            self._warn("bad_contact_set", f"contact set in frame {msg.header.frame_id!r}, expected {PALM_FRAME!r}")
            return self.modeler.refuse(f"contacts are in frame {msg.header.frame_id!r}, expected {PALM_FRAME!r}")
        n = len(msg.contacts)
        pos = np.empty((n, 3))
        nrm = np.empty((n, 3))
        for i, c in enumerate(msg.contacts):
            pos[i] = (c.position.x, c.position.y, c.position.z)
            nrm[i] = (c.normal.x, c.normal.y, c.normal.z)
        pads = [c.pad_name for c in msg.contacts]
        links = [c.link or c.pad_name for c in msg.contacts]
        for i in range(n):
            # A non-finite position is the modeler's to refuse; a huge one would overflow G.
            if np.isfinite(pos[i]).all() and not np.linalg.norm(pos[i]) <= MAX_CONTACT_DISTANCE:
                why = invalid(f"contacts[{i}].position", f"a point within {MAX_CONTACT_DISTANCE} m of the palm",
                              pos[i].tolist())
                self._warn("invalid_contact_position", f"contact set refused: {why}")
                return self.modeler.refuse(f"contact {i} is off the hand: {why}")
        self.q, why = self.joint_positions(msg)
        if why:
            return self.modeler.refuse(why)
        # Two separated blobs on one pad are two contacts of the same link (the contact
        # estimator reports them so); coincident ones are refused by min_separation.
        try:
            result = self.modeler.update(pos, nrm, links, self.q, pads=pads)
        except ValueError as exc:
            self._warn("bad_contact_set", f"contact set refused: {exc}")
            return self.modeler.refuse(str(exc))
        if not result.graspable:
            self.counts["not_graspable"] += 1
        return result

    def publish_model(self) -> None:
        msg = self.latest
        if msg is None:
            return
        result = self.compute(msg)
        self.pub.publish(model_message(result, msg.header, self.version))
        self.counts["published"] += 1
        self._published_stamp = msg.header.stamp


def main(args: list[str] | None = None) -> int:
    return run_node(GraspModelNode, args)
