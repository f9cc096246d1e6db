"""Health verdicts (ROS-free): rates against the stream's own stamps, silence, warnings."""

from __future__ import annotations

from collections import Counter

from rsc_common.health import ERROR, OK, WARN, Health, summary_line


class Clock:
    t = 0.0

    def __call__(self) -> float:
        return self.t


def feed(h: Health, clock: Clock, topic: str, n: int, dt: float, keep_every: int = 1, t0: float | None = None) -> None:
    """n messages stamped dt apart (sensor time = node clock); every keep_every-th arrives."""
    start = clock.t if t0 is None else t0
    for i in range(n):
        clock.t = start + (i + 1) * dt
        if i % keep_every == 0:
            h.received(topic, clock.t)


def test_a_stream_at_its_stamped_rate_is_ok_and_one_missing_or_losing_is_not():
    clock = Clock()
    h = Health(["a", "b"], clock)
    v = h.report()
    assert v.level == WARN and "no a yet" in v.message and "no b yet" in v.message
    feed(h, clock, "a", 1000, 0.001)
    clock.t = 0.0
    for i in range(1000):  # every third message of b lost on the way
        clock.t = (i + 1) * 0.001
        if i % 3 != 2:
            h.received("b", clock.t)
    v = h.report(Counter())
    assert v.level == WARN and "b 667 Hz received, 1000 Hz nominal" in v.message and not v.message.startswith("a ")
    assert v.values["a rate [Hz]"] == "1000.0"
    feed(h, clock, "a", 1000, 0.001)
    feed(h, clock, "b", 1000, 0.001, t0=clock.t - 1.0)
    assert h.report().level == OK


def test_a_stream_that_stops_is_an_error_and_warnings_of_the_period_are_named():
    clock = Clock()
    h = Health(["a"], clock, silent_after=0.5)
    feed(h, clock, "a", 100, 0.001)
    warned = Counter({"invalid_header.stamp": 2})
    v = h.report(warned)
    assert v.level == WARN and "2 invalid_header.stamp" in v.message
    assert h.report(warned).level == OK  # the same warnings again are not new, and no time has passed
    clock.t += 2.0
    v = h.report(warned)
    assert v.level == ERROR and "no a for 2.0 s" in v.message and "invalid" not in v.message
    assert summary_line("/x", v.level, v.message).startswith("/x: ERROR no a for")


def test_findings_and_compute_figures():
    clock = Clock()
    h = Health([], clock)
    with h.timed():
        pass
    v = h.report(findings=[(ERROR, "watchdog: slip state is 60 ms old")], values={"alpha [N]": 3.5})
    assert v.level == ERROR and v.message == "watchdog: slip state is 60 ms old"
    assert v.values["callbacks"] == "1" and float(v.values["compute max [ms]"]) >= 0.0 and v.values["alpha [N]"] == "3.5"
