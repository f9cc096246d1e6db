"""QoS profiles of the RSC graph (DESIGN.md: sensor streams best effort, the rest reliable)."""

from __future__ import annotations

import copy

from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    QoSPolicyKind,
    QoSProfile,
    ReliabilityPolicy,
    qos_profile_sensor_data,
)
from rclpy.qos_overriding_options import QoSOverridingOptions

#: PzE chunks, PzR frames, joint states, feature frames: newest data wins.
SENSOR = qos_profile_sensor_data

#: A fast sensor stream into a node that must see every sample (PzE chunks at 1 kHz into
#: pze_stream, feature frames and joint states into the detector): best effort as the
#: driver sends it, but 0.1 s deep, so a subscriber stalled by the scheduler for less than
#: that loses nothing (the default sensor depth of 5 dropped chunks at every 5 ms stall).
SENSOR_STREAM = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=100,
    reliability=ReliabilityPolicy.BEST_EFFORT,
    durability=DurabilityPolicy.VOLATILE,
)

#: Slip state, grasp model, torque commands, status: every message matters.
RELIABLE = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=10,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.VOLATILE,
)

#: The latest grasp model must reach a controller that starts after it was published.
LATCHED = QoSProfile(
    history=HistoryPolicy.KEEP_LAST,
    depth=1,
    reliability=ReliabilityPolicy.RELIABLE,
    durability=DurabilityPolicy.TRANSIENT_LOCAL,
)


def overridable() -> QoSOverridingOptions:
    """Let users override reliability, depth, history and durability per topic (qos_overrides.*).

    Durability: the lockstep graph makes the streams between nodes transient local, so a
    reader that matches a writer after its first samples (discovery on a loaded machine)
    still gets them; both ends of a link must then be overridden alike.
    """
    return QoSOverridingOptions(
        policy_kinds=(QoSPolicyKind.HISTORY, QoSPolicyKind.DEPTH, QoSPolicyKind.RELIABILITY, QoSPolicyKind.DURABILITY)
    )


def fresh(profile: QoSProfile) -> QoSProfile:
    """A copy of ``profile`` for one publisher or subscription.

    rclpy applies ``qos_overrides`` parameters to the profile object it is given, *in
    place*: passing a shared constant (``SENSOR``) to an overridable entity would change it
    for every later user in the process (several nodes on one executor, in-process tests).
    """
    return copy.copy(profile)
