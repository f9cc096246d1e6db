"""rsc_bag.compare: two bags equal message by message, bit for bit, log times and wall-clock
fields aside; the first difference named by topic, message and field."""

from __future__ import annotations

import numpy as np
from rsc_bag.compare import compare_bags, without_repeats
from rsc_bag.types import RosbagsTypes
from rsc_bag.writer import BagWriter

TOPICS = [("/joint_states", "sensor_msgs/msg/JointState", "sensor"), ("/slip/state", "rsc_msgs/msg/SlipState", "reliable")]


def _bag(path, T: RosbagsTypes, efforts, compute_ms: float, log_offset: int = 0, extra_state: bool = False):
    Header, Time = T("std_msgs/msg/Header"), T("builtin_interfaces/msg/Time")
    JS, SS = T("sensor_msgs/msg/JointState"), T("rsc_msgs/msg/SlipState")
    bag = BagWriter(path, TOPICS)
    for k, e in enumerate(efforts):
        h = Header(stamp=Time(sec=1, nanosec=k * 1_000_000), frame_id="")
        js = JS(header=h, name=["a"], position=T.f64([0.1]), velocity=T.f64([]), effort=T.f64([e]))
        bag.write("/joint_states", log_offset + k, T.serialize(js, "sensor_msgs/msg/JointState"))
    for k in range(3 if extra_state else 2):
        h = Header(stamp=Time(sec=1, nanosec=k * 1_600_000), frame_id="")
        ss = SS(header=h, detector="gru", channel_names=["f1_distal"], probability=np.array([0.5], dtype=np.float32),
                slip=False, confidence=0.5, slip_duration=0.0, onset_stamp=Time(sec=0, nanosec=0),
                compute_time_ms=compute_ms, status=0, status_message="")
        bag.write("/slip/state", log_offset + k, T.serialize(ss, "rsc_msgs/msg/SlipState"))
    bag.close()
    return path


def test_equal_bags_with_other_log_times_and_compute_times_compare_equal(tmp_path):
    T = RosbagsTypes()
    a = _bag(tmp_path / "a", T, [1.0, 2.0], compute_ms=0.2)
    b = _bag(tmp_path / "b", T, [1.0, 2.0], compute_ms=0.9, log_offset=10**9)
    assert compare_bags(a, b) == []


def test_one_bit_one_message_or_a_skipped_topic(tmp_path):
    T = RosbagsTypes()
    a = _bag(tmp_path / "a", T, [1.0, 2.0], compute_ms=0.2)
    b = _bag(tmp_path / "b", T, [1.0, np.nextafter(2.0, 3.0)], compute_ms=0.2, extra_state=True)
    diffs = {d.topic: d for d in compare_bags(a, b)}
    assert set(diffs) == {"/joint_states", "/slip/state"}
    assert diffs["/joint_states"].index == 1 and diffs["/joint_states"].where.startswith(".effort[0]: 2.0 vs 2.0000000000000004")
    assert diffs["/slip/state"].index is None and (diffs["/slip/state"].count_a, diffs["/slip/state"].count_b) == (2, 3)
    assert [d.topic for d in compare_bags(a, b, skip=("/joint_states",))] == ["/slip/state"]
    keep_two = lambda topics: {**topics, "/slip/state": topics["/slip/state"][:2]}  # noqa: E731
    assert [d.topic for d in compare_bags(a, b, select=keep_two)] == ["/joint_states"]
    assert without_repeats([{"a": 1}, {"a": 1}, {"a": 2}, {"a": 1}]) == [{"a": 1}, {"a": 2}, {"a": 1}]
