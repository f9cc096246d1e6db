"""rsc_common.validation and the stamp conversions: reasons that name the field, the
expectation and the value; nothing raises on a wire value."""

from __future__ import annotations

import math

import numpy as np
import pytest
from builtin_interfaces.msg import Time
from hypothesis import given, settings
from hypothesis import strategies as st

from rsc_common.conversions import sec_to_stamp, stamp_to_ns, stamp_to_sec
from rsc_common.fuzz import floats, ints, messages, stamps
from rsc_common.validation import (
    MAX_STAMP_SEC,
    JointStateCheck,
    NameMap,
    StampOrder,
    check_finite,
    check_names,
    check_range,
    check_size,
    check_stamp,
)


def t(sec: int, nsec: int = 0) -> Time:
    return Time(sec=sec, nanosec=nsec)


@settings(max_examples=300, deadline=None, derandomize=True)
@given(stamps())
def test_stamp_conversions_never_raise_on_wire_values(stamp: Time) -> None:
    s = stamp_to_sec(stamp)
    assert math.isfinite(s) and stamp_to_ns(stamp) == stamp.sec * 10**9 + stamp.nanosec
    why = check_stamp(stamp)
    if why is None:
        assert stamp_to_ns(sec_to_stamp(s)) == pytest.approx(stamp_to_ns(stamp), abs=1000)


def test_sec_to_stamp_refuses_what_a_message_cannot_hold() -> None:
    assert sec_to_stamp(1.5) == t(1, 500_000_000)
    for bad, text in ((-100.0, ">= 0"), (math.nan, "finite"), (math.inf, "finite"), (2.0**31, "2\\^31")):
        with pytest.raises(ValueError, match=text):
            sec_to_stamp(bad)
    assert sec_to_stamp(2.0**31 - 1).sec == 2**31 - 1


def test_check_stamp_names_field_expectation_and_value() -> None:
    assert check_stamp(t(5)) is None and check_stamp(t(0), allow_zero=True) is None
    why = check_stamp(t(-100))
    assert why.field == "header.stamp.sec" and "-100" in why and "expected a time >= 0" in why
    assert "zero" in check_stamp(t(0))
    assert check_stamp(t(1, 10**9)).field == "header.stamp.nanosec"
    assert "far-future" in check_stamp(t(MAX_STAMP_SEC + 1))


def test_stamp_order_refuses_duplicates_and_reordering_and_accepts_restarts() -> None:
    o = StampOrder(restart_after=1.0, allow_zero_first=True)
    assert o.check(t(0)) is None
    o.accept(t(0))
    assert "zero" in o.check(t(0))  # only the first may be zero
    o.accept(t(10))
    assert "duplicate" in o.check(t(10))
    assert "before the newest" in o.check(t(9, 500_000_000))
    assert o.check(t(8)) is None and "restarted" in o.restarted
    o.accept(t(8))
    assert o.restarts == 1 and o.check(t(8, 1)) is None and o.restarted is None


def test_array_checks() -> None:
    assert check_finite([1.0, 2.0], "x") is None
    why = check_finite([1.0, np.nan, np.inf], "log_energy")
    assert why.field == "log_energy" and "log_energy[1] = nan" in why and "2 non-finite" in why
    why = check_range([0.1, 1e300], "position", [-1, -1], [1, 1], names=["a", "b"], unit="rad")
    assert "position['b'] = 1e+300 rad" in why and "[-1, 1]" in why
    assert check_range([np.nan], "p", 0, 1) is not None
    assert check_size([1, 2], "data", 3, "num_samples x num_channels") == \
        "len(data) = 2: expected 3 (num_samples x num_channels)"


def test_names_are_checked_and_mapped() -> None:
    assert "'b' twice" in check_names(["a", "b", "b"], "channel_names")
    assert "unknown name 'z'" in check_names(["a", "z"], "channel_names", ["a", "b"])
    assert "lacks ['b']" in check_names(["a"], "channel_names", ["a", "b"])
    assert check_names(["a", "x", "b"], "name", ["a", "b"], allow_extra=True) is None
    m = NameMap(["a", "b", "c"], "channel_names")
    idx, why = m.index(["c", "a", "b"])
    assert why is None and np.array_equal(np.array([30, 10, 20])[idx], [10, 20, 30])
    assert m.index(["a", "b", "q"])[1].field == "channel_names"


def test_joint_state_check() -> None:
    c = JointStateCheck(["j1", "j2"], ([0.0, -1.0], [1.0, 1.0]), margin=0.1, effort_bound=[2.0, 2.0])
    out, why = c.check(["x", "j2", "j1"], [9.0, 0.5, 1.05], [], [0.0, 1.0, -1.0])
    assert why is None and np.allclose(out["position"], [1.05, 0.5]) and np.allclose(out["effort"], [-1.0, 1.0])
    _, why = c.check(["j1", "j2"], [1e300, 0.0])
    assert why.field == "position" and "position['j1'] = 1e+300 rad" in why
    _, why = c.check(["j1", "j2"], [0.0, 0.0], [], [np.inf, 0.0])
    assert why.field == "effort"
    _, why = c.check(["j1", "j2"], [0.0])
    assert str(why) == "len(position) = 1: expected 2 (one per name)"
    assert c.check(["j1", "j1"], [0.0, 0.0])[1].field == "name"


@settings(max_examples=200, deadline=None, derandomize=True)
@given(st.lists(floats("float64"), max_size=8), st.lists(st.sampled_from(["a", "b", "c", "d"]), max_size=5),
       ints("uint64"))
def test_checks_never_raise(values: list[float], names: list[str], n: int) -> None:
    check_finite(values, "v")
    check_range(values, "v", -1.0, 1.0)
    check_names(names, "n", ["a", "b", "c"])
    JointStateCheck(["a", "b"], ([0, 0], [1, 1])).check(names, values, values, values)
    check_size(values, "v", n)


@settings(max_examples=30, deadline=None, derandomize=True)
@given(messages(Time))
def test_message_strategy_builds_messages(msg: Time) -> None:
    assert isinstance(msg, Time)
