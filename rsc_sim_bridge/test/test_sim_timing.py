"""Timing policies of the simulated hardware (rsc_sim_bridge.timing), on injected clocks."""

from __future__ import annotations

import math

from rsc_sim_bridge.timing import CommandHold, LiveGate, LockstepGate, RealtimePacer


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
    assert g.check(6) == ("resumed", "c") and not g.lost and g.resumes == 1


def test_after_a_timeout_a_live_answer_makes_the_gate_wait_again_until_it_catches_up():
    """A node restarted: its first answers are late (a backlog), but they show the graph is
    alive. The gate waits again (the loop must not run ahead of a live graph) and reports
    "resumed" at the first wait answered."""
    clk = Clock()
    g = gate(clk, timeout=0.2)
    g.offer(0.0001, "old", sim_t=0.002)
    assert g.check(2) == ("go", "old")
    assert g.check(4)[0] == "wait"
    clk.t = 0.25
    assert g.check(4)[0] == "timeout" and g.lost
    assert g.check(6) == ("go", None) and g.check(8) == ("go", None)  # open loop: the graph is dead
    g.offer(0.0012, "late answer", sim_t=0.010)  # newer than before the timeout, older than the period
    assert g.check(10)[0] == "wait" and not g.lost  # alive again: wait for it
    g.offer(0.0081, "answer", sim_t=0.010)
    state, cmd = g.check(10)
    assert state == "resumed" and cmd == "answer" and g.resumes == 1
    assert g.check(12)[0] == "wait"  # lockstep again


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


def test_command_hold_applies_fresh_commands_then_holds_then_releases_the_increment():
    """The hand driver's safe state when the controller dies: the last increment over
    tau_base is held, then ramped to zero; a new command ends it at once."""
    h = CommandHold(freshness=0.02, hold=1.0, release=0.5)
    assert h.decide(0.0) == ("base", 0.0) and not h.holding  # nothing received yet
    h.command("effort", "delta", 1.0)
    assert h.decide(1.0) == ("command", 1.0) and h.decide(1.019) == ("command", 1.0) and not h.holding
    assert h.decide(1.03) == ("hold", 1.0) and h.holding
    assert h.decide(2.02) == ("hold", 1.0)
    kind, scale = h.decide(2.27)
    assert kind == "hold" and math.isclose(scale, 0.5, rel_tol=1e-9)
    assert h.decide(2.52) == ("base", 0.0) and not h.holding
    h.command("effort2", "delta2", 2.6)
    assert h.decide(2.6) == ("command", 1.0) and h.delta == "delta2"


def test_command_hold_of_a_replace_mode_command_holds_it_as_is_without_ramp():
    h = CommandHold(freshness=0.02, hold=0.5, release=2.0)
    h.command("effort", None, 0.0)
    assert h.decide(0.3) == ("command", 1.0) and h.holding
    assert h.decide(0.53) == ("base", 0.0)


def test_command_hold_refuses_bad_durations():
    for bad in (-1.0, math.inf, math.nan):
        try:
            CommandHold(0.02, bad, 1.0)
        except ValueError as exc:
            assert "hold" in str(exc)
        else:
            raise AssertionError(f"hold={bad} accepted")
