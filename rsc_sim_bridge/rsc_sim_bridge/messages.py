"""StepOutput -> ROS messages, for two back-ends with the same field names: rclpy message
classes (the node) and rosbags dataclasses (bag recording without ROS).

ROS-free: the back-end is passed in (:class:`RclpyTypes` lives in the node module,
:class:`rsc_bag.types.RosbagsTypes` in the recorder). Every constructor gets
every field, as rosbags dataclasses require.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any, Protocol

import numpy as np

from rsc_description.hand import JOINT_NAMES, PAD_NAMES, HandSpec

if TYPE_CHECKING:  # an annotation only: writing bags needs no physics (pybullet)
    from rsc_sim_bridge.sim import StepOutput

#: topic (as recorded, absolute), type, QoS kind ("sensor" or "reliable"). The node
#: publishes the same under relative names (clock under /clock).
TOPICS: tuple[tuple[str, str, str], ...] = (
    ("/clock", "rosgraph_msgs/msg/Clock", "clock"),
    ("/joint_states", "sensor_msgs/msg/JointState", "sensor"),
    ("/tactile/pze/raw", "rsc_msgs/msg/PzeChunk", "sensor"),
    ("/tactile/pzr/frames", "rsc_msgs/msg/PzrFrame", "sensor"),
    ("/bench/state", "rsc_msgs/msg/BenchState", "reliable"),
    ("/hand/torque_base", "rsc_msgs/msg/TorqueCommand", "reliable"),
)

FRAME = "palm"


class Types(Protocol):
    def __call__(self, typename: str) -> Any: ...

    def f64(self, x: np.ndarray) -> Any: ...

    def f32(self, x: np.ndarray) -> Any: ...


def time_msg(T: Types, t: float) -> Any:
    ns = round(t * 1e9)
    if ns < 0:
        raise ValueError(f"time must be >= 0, got {t!r} s")
    return T("builtin_interfaces/msg/Time")(sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def header(T: Types, t: float, frame: str = FRAME) -> Any:
    return T("std_msgs/msg/Header")(stamp=time_msg(T, t), frame_id=frame)


def _vec(T: Types, v: np.ndarray) -> Any:
    return T("geometry_msgs/msg/Vector3")(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def _point(T: Types, v: np.ndarray) -> Any:
    return T("geometry_msgs/msg/Point")(x=float(v[0]), y=float(v[1]), z=float(v[2]))


def clock(T: Types, out: StepOutput) -> Any:
    return T("rosgraph_msgs/msg/Clock")(clock=time_msg(T, out.t))


def joint_state(T: Types, out: StepOutput) -> Any:
    return T("sensor_msgs/msg/JointState")(
        header=header(T, out.t),
        name=list(JOINT_NAMES),
        position=T.f64(out.q),
        velocity=T.f64(out.qd),
        effort=T.f64(out.effort),
    )


def pze_chunk(T: Types, out: StepOutput) -> Any:
    n, c = out.pze.shape
    return T("rsc_msgs/msg/PzeChunk")(
        header=header(T, out.pze_t0),
        sample_rate=float(out.pze_rate),
        first_sample_index=int(out.pze_first_index),
        num_channels=c,
        num_samples=n,
        channel_names=list(PAD_NAMES),
        data=T.f32(out.pze.reshape(-1)),
    )


def pzr_frame(T: Types, out: StepOutput, hand: HandSpec) -> Any:
    assert out.pzr is not None
    pad = hand.pad
    Taxel = T("rsc_msgs/msg/TaxelPad")
    pads = [
        Taxel(
            pad_name=name,
            link=name,
            rows=pad.rows,
            cols=pad.cols,
            pitch=float(pad.pitch),
            pressures=T.f32(out.pzr[k].reshape(-1)),
        )
        for k, name in enumerate(PAD_NAMES)
    ]
    return T("rsc_msgs/msg/PzrFrame")(header=header(T, out.t), pads=pads)


def bench_state(T: Types, out: StepOutput, scenario: str, seed: int, applied_stamp: float = 0.0) -> Any:
    """``applied_stamp`` [s]: the newest torque command applied before this step (0: none)."""
    Contact = T("rsc_msgs/msg/ContactTruth")
    contacts = [
        Contact(
            pad_name=c.pad_name,
            link=c.pad_name,
            position=_point(T, c.position),
            normal=_vec(T, c.normal),
            normal_force=float(c.normal_force),
            tangential_force=_vec(T, c.tangential_force),
            slip_velocity=_vec(T, c.slip_velocity),
            slip_speed=c.slip_speed,
            slipping=bool(c.slipping),
        )
        for c in out.contacts
    ]
    q = out.object_orientation
    pose = T("geometry_msgs/msg/Pose")(
        position=_point(T, out.object_position),
        orientation=T("geometry_msgs/msg/Quaternion")(x=float(q[0]), y=float(q[1]), z=float(q[2]), w=float(q[3])),
    )
    twist = T("geometry_msgs/msg/Twist")(
        linear=_vec(T, out.object_velocity), angular=_vec(T, out.object_angular_velocity)
    )
    return T("rsc_msgs/msg/BenchState")(
        header=header(T, out.t, "world"),
        object_pose=pose,
        object_twist=twist,
        traction_axis=_vec(T, out.traction_axis),
        traction_command=float(out.traction_command),
        traction_force=float(out.traction_force),
        displacement=float(out.displacement),
        slipping=bool(out.slipping),
        contacts=contacts,
        scenario=scenario,
        seed=int(seed),
        applied_command_stamp=time_msg(T, max(0.0, applied_stamp)),
    )


def torque_command(T: Types, t: float, effort: np.ndarray, source: str) -> Any:
    return T("rsc_msgs/msg/TorqueCommand")(
        header=header(T, t), joint_names=list(JOINT_NAMES), effort=T.f64(effort), delta_effort=T.f64(np.zeros(len(effort))),
        source=source, stamp_source=3,  # TorqueCommand.STAMP_UPSTREAM: the upstream's own cycle
    )
