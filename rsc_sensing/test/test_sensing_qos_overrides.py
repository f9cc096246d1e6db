"""rclpy applies qos_overrides to the profile object it is given, in place: a node must not
poison the shared profiles for the other nodes of its process (composed mode, tests)."""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, ReliabilityPolicy

from rsc_common import qos
from rsc_common.fuzz import InProcess


def test_qos_overrides_of_one_node_leave_the_shared_profiles_alone():
    from rsc_sensing.pze_stream_node import PzeStreamNode

    before = {name: (p.reliability, p.durability, p.depth)
              for name, p in (("SENSOR", qos.SENSOR), ("SENSOR_STREAM", qos.SENSOR_STREAM))}
    params = {"qos_overrides./tactile/pze/raw.subscription.reliability": "reliable",
              "qos_overrides./tactile/pze/raw.subscription.durability": "transient_local",
              "qos_overrides./tactile/pze/features.publisher.reliability": "reliable",
              "qos_overrides./tactile/pze/features.publisher.depth": 1000}
    with InProcess(PzeStreamNode, params) as h:
        sub = h.node.sub
        assert sub.qos_profile.reliability == ReliabilityPolicy.RELIABLE  # the override applied
        assert sub.qos_profile.durability == DurabilityPolicy.TRANSIENT_LOCAL
    after = {name: (p.reliability, p.durability, p.depth)
             for name, p in (("SENSOR", qos.SENSOR), ("SENSOR_STREAM", qos.SENSOR_STREAM))}
    assert after == before
    assert qos.SENSOR.reliability == ReliabilityPolicy.BEST_EFFORT
