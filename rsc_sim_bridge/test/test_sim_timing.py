"""Timing policies of the simulated hardware (rsc_sim_bridge.timing), on injected clocks."""

from __future__ import annotations

import math

from rsc_sim_bridge.timing import LiveGate, LockstepGate, RealtimePacer


class Clock:
    def __init__(self) -> None:
        self.t = 0.0

    def __call__(self) -> float:
        return self.t


def gate(clock: Clock, timeout: float = 1.0) -> LockstepGate:
    return LockstepGate(sync_steps=2, dt=0.001, slack=0.0016, timeout=timeout, clock=clock)


def test_lockstep_gate_waits_at_boundaries_and_applies_the_earliest_command_of_the_period():
    clk = Clock()
    g = gate(clk)
    assert g.check(1) == ("go", None)  # not a boundary
    assert g.check(2)[0] == "wait"  # nothing stamped >= 0 - slack yet
    g.offer(0.0005, "a", sim_t=0.002)
    g.offer(0.0012, "b", sim_t=0.002)
    assert g.check(2) == ("go", "a")  # the earliest counting one
    assert g.check(4) == ("go", "b")  # period start 2 ms - 1.6 ms slack: b (1.2 ms) still counts


def test_a_command_stamped_in_the_future_cannot_open_the_gate():
    clk = Clock()
    g = gate(clk)
    assert not g.offer(2**31 - 1.0, "bad", sim_t=0.01)
    assert g.ignored_future == 1
    assert g.check(12)[0] == "wait"  # still waiting for a real answer
    g.offer(0.0095, "ok", sim_t=0.012)
    assert g.check(12) == ("go", "ok")


def test_a_wait_times_out_once_then_runs_open_loop_until_commands_catch_up():
    clk = Clock()
    g = gate(clk, timeout=0.2)
    assert g.check(2)[0] == "wait"
    clk.t = 0.25
    assert g.check(2)[0] == "timeout" and g.timeouts == 1 and g.lost
    assert g.check(4) == ("go", None)  # open loop, no further waits
    g.offer(0.0041, "c", sim_t=0.006)
    assert g.check(6) == ("resumed", "c") and not g.lost


def test_realtime_pacer_runs_what_is_due_and_slips_instead_of_bursting():
    clk = Clock()
    p = RealtimePacer(dt=0.001, factor=1.0, max_steps=20, max_lag=0.02, clock=clk)
    assert p.due(0) == 0  # not started
    p.start(0)
    clk.t = 0.0051
    assert p.due(0) == 5
    clk.t = 0.5  # the process stalled half a second
    n = p.due(5)
    assert n == 20 and p.slips == 1  # at most max_steps, and the backlog beyond max_lag is dropped
    assert math.isclose(p.slipped_s, 0.5 - 0.005 - 0.02, abs_tol=1.5e-3)
    assert p.due(25) == 0  # caught up with the slipped schedule, no burst
    assert 0.0 < p.achieved_factor(25) < 0.1


def test_realtime_pacer_at_twice_real_time():
    clk = Clock()
    p = RealtimePacer(dt=0.001, factor=2.0, max_steps=100, max_lag=0.02, clock=clk)
    p.start(0)
    clk.t = 0.01
    assert p.due(0) == 20
    assert math.isclose(p.achieved_factor(20), 2.0)


def test_live_gate_needs_a_healthy_status_and_a_command_recently():
    clk = Clock()
    g = LiveGate(timeout=0.05, clock=clk)
    assert not g.live() and "no controller status" in g.why_not()
    g.on_status(False)
    assert not g.live() and "no torque command" in g.why_not()
    g.on_command()
    assert g.live()
    g.on_status(True, "slip state stale")
    assert not g.live() and "slip state stale" in g.why_not()
    g.on_status(False)
    clk.t = 0.06
    assert not g.live()  # both are old now


def test_boundaries_before_the_start_step_do_not_wait():
    clk = Clock()
    g = LockstepGate(sync_steps=2, dt=0.001, slack=0.0016, timeout=1.0, clock=clk, start_step=8)
    assert [g.check(k)[0] for k in (2, 4, 6)] == ["go", "go", "go"]
    assert g.check(8)[0] == "wait"
