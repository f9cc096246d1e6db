"""Timing policies of the simulated hardware, apart from ROS (injected clocks).

- :class:`LockstepGate`: lockstep closed loop. Every ``sync_steps`` physics steps the
  simulation waits (bounded in wall time) for a torque command stamped at or after the
  start of the elapsed period minus ``slack``, and applies commands only at those
  boundaries: the earliest command stamped at or after the cutoff. So the loop has the
  same sim-time latency, and gives the same trajectory, whatever the machine's load.
  Commands stamped in the future (after the current sim time plus ``future_slack``) can
  never answer a period: they are ignored and counted, so one bad stamp cannot open the
  gate for the rest of a trial. Boundaries before ``start_step`` do not wait: no slip
  decision can exist before one feature window of samples has been streamed.
- :class:`RealtimePacer`: the wall-clock schedule of the ``realtime`` mode. Steps are due
  at ``wall0 + k dt / factor``; a tick runs what is due, at most ``max_steps`` of it. A
  simulation that falls behind by more than ``max_lag`` of sim time does not burst to
  catch up (a sensor never delivers a backlog at once): the schedule slips, the slip is
  counted, and the achieved factor is reported.
- :class:`CommandHold`: what a hand driver applies when the commands stop (the
  controller died, or its link): the last increment over tau_base is held for ``hold``
  of sim time after the last command, then ramped linearly to zero over ``release``,
  then tau_base alone. A command within ``freshness`` is applied as it is.
- :class:`LiveGate`: "start the traction motor once the hand is up": the graph is live
  while a controller status without watchdog and a torque command arrived within
  ``timeout`` of wall time.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Generic, TypeVar

C = TypeVar("C")


@dataclass
class LockstepGate(Generic[C]):
    """Lockstep sync of the simulation with the torque commands (see the module docstring).

    Parameters
    ----------
    sync_steps : int
        Physics steps per period (0: never wait).
    dt : float
        [s] physics step.
    slack : float
        [s] a command counts for a period if stamped >= period start - slack.
    timeout : float
        [s] longest wall wait for a command; then the loop runs open until commands catch up.
    clock : callable
        () -> [s] monotonic wall time.
    future_slack : float
        [s] a command stamped later than the current sim time plus this is ignored.
    """

    sync_steps: int
    dt: float
    slack: float
    timeout: float
    clock: Callable[[], float]
    future_slack: float = 0.5
    start_step: int = 0  # boundaries before this step do not wait (no decision can exist yet)
    first_timeout: float = 0.0  # [s] bound of the waits before the first command (0: timeout)
    pending: list[tuple[float, C]] = field(default_factory=list)
    newest_stamp: float = -math.inf
    lost: bool = False  # a wait timed out: open loop until the graph answers again
    timeouts: int = 0
    resumes: int = 0
    ignored_future: int = 0
    _waiting_since: float | None = None
    _lost_stamp: float = -math.inf  # newest stamp when the wait timed out
    _resuming: bool = False

    def offer(self, stamp: float, command: C, sim_t: float) -> bool:
        """A command arrived; False if ignored (stamped in the future)."""
        if stamp > sim_t + self.future_slack:
            self.ignored_future += 1
            return False
        self.newest_stamp = max(self.newest_stamp, stamp)
        self.pending.append((stamp, command))
        return True

    def boundary(self, k: int) -> bool:
        """True if step ``k`` ends a period (a decision point)."""
        return self.sync_steps > 0 and k > 0 and k >= self.start_step and k % self.sync_steps == 0

    def check(self, k: int) -> tuple[str, C | None]:
        """May step ``k`` run? ("go" | "wait" | "timeout" | "resumed", command to apply or None).

        After a timeout the loop runs open (``lost``: "go" without waiting) until a command
        newer than every one before the timeout arrives: the graph answers again (a node
        restarted). From then on the boundaries wait again, so the loop catches up with
        the graph instead of running ahead of it; "resumed" is returned when a wait is
        first answered.
        """
        if not self.boundary(k):
            return "go", None
        start = (k - self.sync_steps) * self.dt
        cutoff = start - self.slack - 1e-9
        if self.lost and self.newest_stamp > self._lost_stamp:
            self.lost, self._resuming = False, True
        if self.newest_stamp >= cutoff:
            state = "resumed" if (self.lost or self._resuming) else "go"
            if state == "resumed":
                self.resumes += 1
            self.lost = self._resuming = False
            self._waiting_since = None
            return state, self._take(cutoff)
        if self.lost:
            return "go", None
        if self.wait_expired():
            self.lost, self._resuming = True, False
            self._lost_stamp = self.newest_stamp
            return "timeout", None
        return "wait", None

    def wait_expired(self) -> bool:
        """Start or continue a bounded wait; True (and counted) once it timed out.

        Until the first command has been offered the bound is ``first_timeout``: the first
        decision of a graph (a detector's first inference, JIT and allocations included)
        takes far longer than the next ones, on a loaded machine seconds.
        """
        now = self.clock()
        if self._waiting_since is None:
            self._waiting_since = now
        bound = self.timeout if math.isfinite(self.newest_stamp) else max(self.timeout, self.first_timeout)
        if now - self._waiting_since >= bound:
            self.timeouts += 1
            self._waiting_since = None
            return True
        return False

    def stop_waiting(self) -> None:
        self._waiting_since = None

    def _take(self, cutoff: float) -> C | None:
        """The EARLIEST command stamped >= cutoff (it surely arrived: the wait saw it or a
        later one from the same in-order publisher); later ones wait for the next boundary."""
        keep = [(s, c) for s, c in self.pending if s >= cutoff]
        cmd = None
        if keep:
            i = min(range(len(keep)), key=lambda j: keep[j][0])
            cmd = keep.pop(i)[1]
        self.pending = keep
        return cmd


@dataclass
class RealtimePacer:
    """Wall-clock schedule of the realtime mode (see the module docstring).

    Parameters
    ----------
    dt : float
        [s] physics step.
    factor : float
        Sim seconds per wall second.
    max_steps : int
        Steps per tick at most.
    max_lag : float
        [s] of sim time behind schedule before the schedule slips.
    clock : callable
        () -> [s] monotonic wall time.
    """

    dt: float
    factor: float
    max_steps: int
    max_lag: float
    clock: Callable[[], float]
    wall0: float | None = None
    k0: int = 0
    slipped_s: float = 0.0  # [s] of sim time the schedule slipped in total
    slips: int = 0

    def start(self, k: int = 0) -> None:
        self.wall0, self.k0 = self.clock(), k

    @property
    def started(self) -> bool:
        return self.wall0 is not None

    def due(self, k: int) -> int:
        """Steps to run now (k = steps done so far)."""
        if self.wall0 is None:
            return 0
        target = self.k0 + int((self.clock() - self.wall0) * self.factor / self.dt)
        behind = target - k
        if behind * self.dt > self.max_lag:
            # Slip the schedule: keep max_lag of backlog, forget the rest.
            keep = int(self.max_lag / self.dt)
            slip = behind - keep
            self.wall0 += slip * self.dt / self.factor
            self.slipped_s += slip * self.dt
            self.slips += 1
            behind = keep
        return max(0, min(behind, self.max_steps))

    def achieved_factor(self, k: int) -> float:
        """Sim seconds per wall second since the start."""
        if self.wall0 is None:
            return math.nan
        wall = self.clock() - (self.wall0 - self.slipped_s / self.factor)
        return (k - self.k0) * self.dt / wall if wall > 0 else math.nan


@dataclass
class CommandHold:
    """The hand driver's safe state when torque commands stop (see the module docstring).

    Parameters
    ----------
    freshness : float
        [s] sim time after its arrival during which a command is applied as it is.
    hold : float
        [s] sim time after that during which its increment over tau_base is held.
    release : float
        [s] sim time of the linear ramp of the held increment to zero after the hold.
    """

    freshness: float
    hold: float
    release: float
    arrival: float = -math.inf
    effort: object = None
    delta: object = None  # increment over tau_base carried by the command (or None)
    holding: bool = False  # the last decision was a hold or a release (for the log)

    def __post_init__(self) -> None:
        for name in ("freshness", "hold", "release"):
            v = getattr(self, name)
            if not (math.isfinite(v) and v >= 0.0):
                raise ValueError(f"CommandHold.{name} must be finite and >= 0, got {v!r}")

    def command(self, effort: object, delta: object, t: float) -> None:
        """A command (effort, increment or None) arrived at sim time ``t`` [s]."""
        self.effort, self.delta, self.arrival = effort, delta, t

    def decide(self, t: float) -> tuple[str, float]:
        """What to apply at sim time ``t``: ("command", 1) the last command as it is (while
        fresh); ("hold", scale) tau_base plus the last increment times ``scale`` in (0, 1];
        ("base", 0) tau_base alone, when there is nothing (left) to apply.

        A command without an increment (a ``replace``-mode controller) is held as it is
        for ``hold``, with no ramp (there is no increment to ramp)."""
        age = t - self.arrival
        if self.effort is None or age < 0.0:
            return self._set("base", 0.0)
        if age <= self.freshness:
            return self._set("command", 1.0, holding=False)
        age -= self.freshness
        if age <= self.hold:
            return self._set("command" if self.delta is None else "hold", 1.0)
        if self.delta is not None and self.release > 0.0 and age < self.hold + self.release:
            return self._set("hold", 1.0 - (age - self.hold) / self.release)
        return self._set("base", 0.0)

    def _set(self, kind: str, scale: float, holding: bool = True) -> tuple[str, float]:
        self.holding = holding and kind != "base"
        return kind, scale


@dataclass
class LiveGate:
    """Is the graph live? (see the module docstring)

    Parameters
    ----------
    timeout : float
        [s] wall time within which a healthy status and a command must have arrived.
    clock : callable
        () -> [s] monotonic wall time.
    """

    timeout: float
    clock: Callable[[], float]
    last_healthy_status: float = -math.inf
    last_command: float = -math.inf
    last_reason: str = "no controller status received"

    def on_status(self, watchdog_active: bool, reason: str = "") -> None:
        if watchdog_active:
            self.last_reason = f"controller watchdog: {reason or 'active'}"
            self.last_healthy_status = -math.inf
        else:
            self.last_healthy_status = self.clock()

    def on_command(self) -> None:
        self.last_command = self.clock()

    def live(self) -> bool:
        now = self.clock()
        return now - self.last_healthy_status <= self.timeout and now - self.last_command <= self.timeout

    def why_not(self) -> str:
        now = self.clock()
        parts = []
        if now - self.last_healthy_status > self.timeout:
            parts.append(self.last_reason)
        if now - self.last_command > self.timeout:
            parts.append("no torque command")
        return "; ".join(parts) or "live"
