"""rsc_common.cdr against rclpy's own (de)serializer: every layout, generated messages,
malformed bytes refused with the field named."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from rsc_common.cdr import JOINT_STATE, PZE_CHUNK, TORQUE_COMMAND, CdrError, Layout
from rsc_msgs.msg import PzeChunk, TorqueCommand

TYPES = {JOINT_STATE: JointState, TORQUE_COMMAND: TorqueCommand, PZE_CHUNK: PzeChunk}
text = st.text(alphabet=st.characters(codec="utf-8", exclude_characters="\x00"), max_size=9)
f64 = st.floats(allow_nan=False, width=64)
f32 = st.floats(allow_nan=False, width=32)


def header(draw) -> dict:
    return {"stamp": (draw(st.integers(-2**31, 2**31 - 1)), draw(st.integers(0, 2**32 - 1))), "frame_id": draw(text)}


@st.composite
def joint_states(draw) -> JointState:
    n = draw(st.integers(0, 6))
    m = JointState(name=draw(st.lists(text, min_size=n, max_size=n)),
                   position=draw(st.lists(f64, max_size=6)), velocity=draw(st.lists(f64, max_size=6)),
                   effort=draw(st.lists(f64, max_size=6)))
    _stamp(m, header(draw))
    return m


@st.composite
def torque_commands(draw) -> TorqueCommand:
    m = TorqueCommand(stamp_source=draw(st.integers(0, 255)), joint_names=draw(st.lists(text, max_size=5)),
                      effort=draw(st.lists(f64, max_size=5)), delta_effort=draw(st.lists(f64, max_size=5)),
                      source=draw(text))
    _stamp(m, header(draw))
    return m


@st.composite
def pze_chunks(draw) -> PzeChunk:
    m = PzeChunk(sample_rate=draw(f64), first_sample_index=draw(st.integers(0, 2**64 - 1)),
                 num_channels=draw(st.integers(0, 2**32 - 1)), num_samples=draw(st.integers(0, 2**32 - 1)),
                 channel_names=draw(st.lists(text, max_size=4)), data=draw(st.lists(f32, max_size=9)))
    _stamp(m, header(draw))
    return m


def _stamp(m, h: dict) -> None:
    m.header.stamp.sec, m.header.stamp.nanosec = h["stamp"]
    m.header.frame_id = h["frame_id"]


def _same(layout: Layout, decoded, msg) -> None:
    for name, kind in layout.fields:
        ours, theirs = getattr(decoded, name), getattr(msg, name)
        if kind == "header":
            assert (ours.stamp.sec, ours.stamp.nanosec, ours.frame_id) == (
                theirs.stamp.sec, theirs.stamp.nanosec, theirs.frame_id)
        elif kind.endswith("[]") and kind != "string[]":
            np.testing.assert_array_equal(ours, np.asarray(theirs))
        elif kind == "string[]":
            assert list(ours) == list(theirs)
        else:
            assert ours == theirs, name


@pytest.mark.parametrize("layout", list(TYPES), ids=lambda lay: lay.type_name)
def test_layouts_are_the_message_definitions(layout):
    assert layout.matches(TYPES[layout].get_fields_and_field_types()), (
        f"{layout.type_name} changed: {TYPES[layout].get_fields_and_field_types()}")


@settings(max_examples=150, deadline=None)
@given(msg=st.one_of(joint_states(), torque_commands(), pze_chunks()))
def test_decode_equals_rclpy(msg):
    layout = next(lay for lay, cls in TYPES.items() if isinstance(msg, cls))
    data = serialize_message(msg)
    _same(layout, layout.decode(data), deserialize_message(data, type(msg)))
    _same(layout, layout.decode(data), msg)  # a second time: the cached string block


def test_cached_names_are_not_reused_for_other_names():
    a = JointState(name=["a1", "b2"], effort=[1.0, 2.0])
    b = JointState(name=["a1", "b3"], effort=[3.0, 4.0])
    assert JOINT_STATE.decode(serialize_message(a)).name == ("a1", "b2")
    got = JOINT_STATE.decode(serialize_message(b))
    assert got.name == ("a1", "b3") and list(got.effort) == [3.0, 4.0]


@settings(max_examples=100, deadline=None)
@given(msg=joint_states(), cut=st.integers(0, 400), flip=st.integers(0, 400), byte=st.integers(0, 255))
def test_malformed_bytes_raise_cdr_error_naming_the_field(msg, cut, flip, byte):
    data = bytearray(serialize_message(msg))
    _, size = JOINT_STATE.decode_with_end(bytes(data))  # rmw pads the buffer beyond the message
    truncated = bytes(data[: min(cut, size - 1)])
    with pytest.raises(CdrError, match="JointState"):
        JOINT_STATE.decode(truncated)
    if flip < len(data):
        data[flip] = byte
        try:  # a changed byte may still be a valid message; it must never be anything else
            JOINT_STATE.decode(bytes(data))
        except CdrError as exc:
            assert "JointState" in str(exc)


def test_errors_name_the_field():
    data = bytearray(serialize_message(JointState(name=["j"], effort=[1.0])))
    _, size = JOINT_STATE.decode_with_end(bytes(data))
    with pytest.raises(CdrError, match=r"JointState\.effort"):
        JOINT_STATE.decode(bytes(data[: size - 4]))
    with pytest.raises(CdrError, match="encapsulation"):
        JOINT_STATE.decode(b"\x07\x07\x00\x00" + bytes(data[4:]))
