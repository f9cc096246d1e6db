"""The frame/effort pairing policy (rsc_slip_detector.pairing), on an injected clock."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rsc_slip_detector.pairing import EffortBuffer, EffortPairer, latest_at_or_before

NAMES = ("a", "b")


class FakeClock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def pairer(budget: float = 0.01, max_age: float = 0.1) -> tuple[EffortPairer, FakeClock]:
    clk = FakeClock()
    return EffortPairer(EffortBuffer(NAMES, max_age), budget, clk), clk


def test_a_frame_waits_for_the_joint_state_after_it_then_takes_the_one_at_or_before():
    p, _ = pairer()
    assert p.add_joint_state(NAMES, [1.0, 1.0], 0.001) == (True, [])
    assert p.add_frame("f", 0.0015) == []  # no joint state after 1.5 ms yet: not final
    ok, out = p.add_joint_state(NAMES, [2.0, 2.0], 0.002)
    assert ok and len(out) == 1
    assert out[0].frame == "f" and not out[0].late
    np.testing.assert_array_equal(out[0].effort, [1.0, 1.0])  # at or before the frame, not the newer one


def test_a_frame_at_exactly_a_joint_stamp_takes_that_one_and_needs_a_later_one():
    p, _ = pairer()
    p.add_joint_state(NAMES, [1.0, 1.0], 0.002)
    assert p.add_frame("f", 0.002) == []
    _, out = p.add_joint_state(NAMES, [3.0, 3.0], 0.003)
    np.testing.assert_array_equal(out[0].effort, [1.0, 1.0])


def test_overdue_frames_leave_late_in_order_and_a_stale_stream_does_not_hold_them():
    p, clk = pairer(budget=0.01)
    p.add_joint_state(NAMES, [1.0, 1.0], 0.0)
    assert p.add_frame("f1", 0.001) == []
    clk.t = 0.005
    assert p.add_frame("f2", 0.002) == []
    clk.t = 0.0101
    out = p.release()
    assert [o.frame for o in out] == ["f1"] and out[0].late  # f2 has waited only 5.1 ms
    clk.t = 0.016
    out = p.release()
    assert [o.frame for o in out] == ["f2"] and out[0].late and p.late == 2
    # A frame more than max_age after the newest joint state: no wait, effort missing.
    out = p.add_frame("f3", 0.5)
    assert [o.frame for o in out] == ["f3"] and out[0].effort is None and not out[0].late


def test_unknown_joint_layout_is_refused_and_releases_nothing():
    p, _ = pairer()
    p.add_joint_state(NAMES, [1.0, 1.0], 0.0)
    p.add_frame("f", 0.001)
    assert p.add_joint_state(("a",), [5.0], 0.002) == (False, [])
    assert len(p) == 1


@settings(max_examples=60, deadline=None, derandomize=True)
@given(st.lists(st.booleans(), min_size=20, max_size=120), st.integers(0, 2**31 - 1))
def test_arrival_order_never_changes_a_decision(order_bits, seed):
    """Frames every 1.6 ms, joint states every 1 ms stamped at the step end (as the
    simulator publishes them), interleaved in any order that keeps each stream in
    stamp order and the joint stream less than max_age behind (else it counts as absent
    and frames do not wait for it): the efforts paired equal the offline vectorized pairing."""
    rng = np.random.default_rng(seed)
    js_t = np.arange(1, 200) * 1e-3
    js_v = rng.normal(size=(len(js_t), 2))
    fr_t = 0.0065 + np.arange(100) * 1.6e-3
    fr_t = fr_t[fr_t < js_t[-1] - 1e-3]
    expected = latest_at_or_before(js_t, js_v, fr_t)
    p, _ = pairer(budget=1.0)
    i = j = 0
    out = []
    bits = iter(order_bits * 10)
    while i < len(fr_t) or j < len(js_t):
        js_live = j > 0 and fr_t[min(i, len(fr_t) - 1)] - js_t[j - 1] < 0.09
        take_frame = j >= len(js_t) or (i < len(fr_t) and js_live and next(bits, True))
        if take_frame:
            out += p.add_frame(i, fr_t[i])
            i += 1
        else:
            out += p.add_joint_state(NAMES, js_v[j], js_t[j])[1]
            j += 1
    assert [o.frame for o in out] == list(range(len(fr_t)))
    assert not any(o.late for o in out)
    np.testing.assert_array_equal(np.stack([o.effort for o in out]), expected.astype(np.float32))


def test_duplicate_and_reordered_joint_states_are_refused_and_a_restart_clears_the_buffer():
    eb = EffortBuffer(NAMES, max_age=0.1)
    assert eb.add(NAMES, [1.0, 1.0], 1.000)
    assert not eb.add(NAMES, [9.0, 9.0], 1.000) and "not after" in eb.last_refusal  # duplicate
    assert not eb.add(NAMES, [9.0, 9.0], 0.950) and eb.out_of_order == 2  # reordered
    np.testing.assert_array_equal(eb.at(1.0), [1.0, 1.0])
    assert eb.add(NAMES, [2.0, 2.0], 0.001) and eb.restarts == 1  # the stream started again
    assert eb.at(1.0) is None and eb.newest == 0.001  # the old efforts are gone
    np.testing.assert_array_equal(eb.at(0.002), [2.0, 2.0])
    assert not eb.add(("a",), [1.0], 0.5) and "needs efforts of 2 joints" in eb.last_refusal
