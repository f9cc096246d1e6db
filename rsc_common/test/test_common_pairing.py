"""The generic stamp pairing (rsc_common.pairing) with a lag, as the controller uses it for models."""

from __future__ import annotations

from rsc_common.pairing import FramePairer, StampedBuffer


def test_lagged_pairing_takes_the_value_at_or_before_t_minus_lag():
    buf: StampedBuffer[str] = StampedBuffer(max_age=0.2, lag=0.02)
    p: FramePairer[int, str] = FramePairer(buf, budget=0.05, clock=lambda: 0.0)
    assert buf.put(0.000, "m0") and buf.put(0.010, "m1")
    out = p.add_frame(1, 0.025)  # instant 5 ms: m0; final, since m1 (10 ms) came after it
    assert [(x.frame, x.value, x.late) for x in out] == [(1, "m0", False)]
    assert buf.stamp_at(0.025) == 0.0 and buf.at(0.031) == "m1"


def test_a_lagged_item_waits_until_covered_or_the_budget():
    clock = [0.0]
    buf: StampedBuffer[str] = StampedBuffer(max_age=0.2, lag=0.02)
    p: FramePairer[int, str] = FramePairer(buf, budget=0.05, clock=lambda: clock[0])
    buf.put(0.000, "m0")
    assert p.add_frame(1, 0.035) == []  # instant 15 ms: m0 is the value, not yet final
    buf.put(0.020, "m2")
    out = p.release()
    assert [(x.frame, x.value, x.late) for x in out] == [(1, "m0", False)]
    assert p.add_frame(2, 0.060) == []  # instant 40 ms: needs a model after 40 ms
    clock[0] = 0.06
    out = p.release()
    assert [(x.frame, x.value, x.late) for x in out] == [(2, "m2", True)] and p.late == 1


def test_refusals_and_restart():
    buf: StampedBuffer[int] = StampedBuffer(max_age=0.1)
    assert buf.put(1.0, 1)
    assert not buf.put(1.0, 2) and buf.out_of_order == 1
    assert not buf.put(float("nan"), 3) and "non-finite" in buf.last_refusal
    assert buf.put(0.0, 4) and buf.restarts == 1 and len(buf) == 1
    assert buf.stale_for(0.5) and not buf.stale_for(0.05)


def test_before_gives_the_newest_at_or_before_however_old():
    from rsc_common.pairing import StampedBuffer

    b: StampedBuffer[str] = StampedBuffer(max_age=0.05)
    assert b.before(1.0) is None
    for t, v in ((0.99, "a"), (1.0, "b"), (1.01, "c")):
        assert b.put(t, v)
    assert b.before(1.0) == (1.0, "b") and b.at(1.0) == "b"  # at its stamp, not the nearest after it
    assert b.before(1.005) == (1.0, "b")
    assert b.before(0.98) is None
    assert b.before(3.0) == (1.01, "c") and b.at(3.0) is None  # too old for at(), still found by before()


def test_before_its_first_value_a_stream_is_waited_for_except_where_no_value_can_exist():
    """Stamps start after the epoch: an item whose instant t - lag is <= 0 has no value and
    leaves at once (a simulation's first slip states, before any grasp model can exist); a
    later one waits for the stream's first value, so its pairing never depends on whether
    that value had arrived."""
    clock = [0.0]
    buf: StampedBuffer[str] = StampedBuffer(max_age=0.2, lag=0.02)
    p: FramePairer[int, str] = FramePairer(buf, budget=1.0, clock=lambda: clock[0])
    out = p.add_frame(1, 0.0063)
    assert [(x.frame, x.value, x.late) for x in out] == [(1, None, False)]
    assert p.add_frame(2, 0.0303) == []  # instant 10.3 ms: the first model may be stamped before it
    buf.put(0.010, "m10")
    assert p.release() == []  # m10 is its value, final once a later one arrives
    buf.put(0.020, "m20")
    assert [(x.frame, x.value, x.late) for x in p.release()] == [(2, "m10", False)]
