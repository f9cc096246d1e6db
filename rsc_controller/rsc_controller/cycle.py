"""When the internal-force controller commands, and with which stamp (ROS-free).

:class:`ControllerCycle` owns the timing policy around
:class:`~rsc_controller.controller.InternalForceController`; the node only converts
messages and publishes what a cycle returns (one TorqueCommand + one ControllerStatus).

- **A slip state drives a cycle** (the decision): the regulation advances and the
  command is stamped with the slip state's stamp (the PzE sensor time of the newest
  sample of its feature window).
- **tau_base only updates the stored base** (``on_base``): a hand in
  ``command_mode: add`` applies its own fresh tau_base plus the command's delta_effort,
  so a command per tau_base would add nothing but messages.
- **When the slip state is stale** (never received, or older than
  ``watchdog_timeout``), the command follows tau_base, stamped with tau_base's stamp:
  ``follow()``, called every ``base_period`` on a *steady* clock, emits a cycle if a
  tau_base arrived since the last command (so a ``replace``-mode hand still gets its
  base, at most once per period). Steady, because under a lockstep simulator the node
  clock stops while the simulator waits for a command; a period on that clock would
  never end (a deadlock until the simulator's sync timeout). A tau_base repeated with
  the same stamp counts as a new one: a parked simulator repeats it to be answered.
- **The watchdog** (``on_timer``, called every ``watchdog_period``) decays alpha while
  an input is stale; when it is the first to see the fresh -> stale transition it
  emits a cycle at once, stamped with tau_base's stamp. Whichever cycle sees the
  transition carries the stale state and reports it (``tripped``), once per transition.
- **One time per cycle**: each call reads the injected clock once; the watchdog
  verdict and the returned cycle use that ``now``.
- **The regulation runs on sensor time**: a slip cycle integrates alpha up to its slip
  state's stamp; a timer cycle extrapolates from the last slip stamp by the clock time
  elapsed since it (monotonic). So the force profile depends on the stamps of the slip
  states only, not on when they arrived (a lockstep trial is the same on any load), and
  the clock base of the node (sim or wall time) does not matter.

Times are float seconds of the injected clock; stamps are integer nanoseconds (sensor
time), passed through unchanged.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from rsc_controller.controller import ControlOutput, GraspModelView, InternalForceController, watchdog

#: What drove a cycle.
SLIP_STATE, TAU_BASE, WATCHDOG = "slip_state", "tau_base", "watchdog"


@dataclass(frozen=True)
class SlipInput:
    """The fields of a slip state the controller uses."""

    slip: bool
    confidence: float  # [0..1]
    slip_duration: float  # [s]
    stamp_ns: int  # sensor time of the decision [ns]


@dataclass(frozen=True)
class Cycle:
    """What one control cycle produces.

    Attributes
    ----------
    out : ControlOutput
        The control law's answer (tau_cmd in the model's joint order).
    stamp_ns : int
        [ns] stamp of the command and the status of this cycle.
    cause : str
        ``slip_state``, ``tau_base`` or ``watchdog``.
    now : float
        [s] the (injected) clock time of the cycle, used for all of it.
    has_base : bool
        A tau_base is known: publish the command (else the status only: the controller
        only adds to tau_base).
    tripped : str
        The watchdog's reason when this cycle is the first to see an input go stale, "".
    """

    out: ControlOutput
    stamp_ns: int
    cause: str
    now: float
    has_base: bool
    tripped: str = ""


class ControllerCycle:
    """The controller's timing policy (see the module docstring).

    Parameters
    ----------
    ctrl : InternalForceController
        The control law (its limits give the joint count while no model is known).
    clock : callable returning float
        [s] the node clock (sim time under a simulator): input ages, regulation.
    watchdog_timeout : float
        [s] age beyond which a slip state or grasp model is stale.
    """

    def __init__(self, ctrl: InternalForceController, clock: Callable[[], float], watchdog_timeout: float) -> None:
        if not (watchdog_timeout > 0.0 and math.isfinite(watchdog_timeout)):
            raise ValueError(f"watchdog_timeout must be > 0, got {watchdog_timeout!r}")
        self.ctrl = ctrl
        self.clock = clock
        self.watchdog_timeout = float(watchdog_timeout)
        self.slip: SlipInput | None = None
        self.slip_time: float | None = None
        self.model_time: float | None = None
        self.tau_base: np.ndarray | None = None
        self.tau_base_stamp_ns = 0
        # Stale at start, so the start is no transition (there is nothing to fall back from).
        self.stale = True
        self.stale_reason = "no slip state received; no grasp model received"
        # The slip state was stale at the last evaluation (follow() has work to do).
        self.following = True
        # tau_base messages received, and the count when a command last carried one.
        self._bases = 0
        self._followed = 0
        # Sensor time of the regulation: (last slip stamp [s], clock time of that cycle).
        self._anchor: tuple[float, float] | None = None
        self.sensor_t = 0.0

    # -- inputs ---------------------------------------------------------------------------
    def set_model(self, view: GraspModelView) -> None:
        """A new grasp model (solves the profile QP); its reception time counts for the watchdog."""
        self.ctrl.set_model(view)
        self.model_time = self.clock()

    def clear_base(self) -> None:
        """Forget tau_base (e.g. the joint order changed): no command until the next one."""
        self.tau_base = None

    def on_slip(self, slip: SlipInput) -> Cycle:
        """A slip state: advance the regulation; the cycle carries the slip state's stamp."""
        now = self.clock()
        self.slip, self.slip_time = slip, now
        self.sensor_t = max(self.sensor_t, slip.stamp_ns * 1e-9)
        self._anchor = (self.sensor_t, now)
        return self._cycle(now, SLIP_STATE, slip.stamp_ns, advance=True)

    def on_base(self, tau_base: np.ndarray, stamp_ns: int) -> None:
        """A tau_base (model joint order): stored for the next cycle, no cycle of its own."""
        self.tau_base = np.asarray(tau_base, dtype=float)
        self.tau_base_stamp_ns = int(stamp_ns)
        self._bases += 1

    def follow(self) -> Cycle | None:
        """Call every ``base_period`` (steady clock): while the slip state is stale, a cycle
        that follows the newest tau_base, if one arrived since the last command."""
        if self.tau_base is None or self._bases == self._followed:
            return None
        now = self.clock()
        self.following = self.slip_stale(now)
        if not self.following:
            return None
        return self._cycle(now, TAU_BASE, self.tau_base_stamp_ns, advance=False)

    def on_timer(self) -> Cycle | None:
        """The watchdog check (every ``watchdog_period``, node clock): while stale, alpha
        decays; a cycle on the fresh -> stale transition."""
        now = self.clock()
        self.following = self.slip_stale(now)
        stale, why = self._check(now)
        if stale and not self.stale:
            # Fall back now: the hand must not keep the increment until the next follow().
            return self._cycle(now, WATCHDOG, self.tau_base_stamp_ns, advance=True)
        self.stale, self.stale_reason = stale, why
        if stale:
            self.ctrl.step(self._sensor_now(now), *self._slip_args(), self._base(), stale=True, watchdog_reason=why,
                           advance=True)
        return None

    # -- helpers --------------------------------------------------------------------------
    def _sensor_now(self, now: float) -> float:
        """Sensor time of a timer cycle: the last slip stamp plus the clock time since it."""
        if self._anchor is not None:
            self.sensor_t = max(self.sensor_t, self._anchor[0] + (now - self._anchor[1]))
        return self.sensor_t

    def slip_stale(self, now: float) -> bool:
        return self.slip_time is None or now - self.slip_time > self.watchdog_timeout

    def _check(self, now: float) -> tuple[bool, str]:
        return watchdog(now, self.slip_time, self.model_time, self.watchdog_timeout)

    def _slip_args(self) -> tuple[bool, float, float]:
        s = self.slip
        return (bool(s.slip), float(s.confidence), float(s.slip_duration)) if s is not None else (False, 0.0, 0.0)

    def _base(self) -> np.ndarray:
        lo = self.ctrl.tau_limits[0]
        tb = self.tau_base
        return tb if tb is not None and tb.shape == lo.shape else np.zeros(lo.shape)

    def _cycle(self, now: float, cause: str, stamp_ns: int, advance: bool) -> Cycle:
        stale, why = self._check(now)
        tripped = why if (stale and not self.stale) else ""
        self.stale, self.stale_reason = stale, why
        self.following = self.slip_stale(now)
        self._followed = self._bases
        tb = self.tau_base
        has_base = tb is not None and tb.shape == self.ctrl.tau_limits[0].shape
        t_reg = self.sensor_t if cause == SLIP_STATE else self._sensor_now(now)
        out = self.ctrl.step(t_reg, *self._slip_args(), self._base(), stale=stale, watchdog_reason=why, advance=advance)
        return Cycle(out=out, stamp_ns=int(stamp_ns), cause=cause, now=now, has_base=has_base, tripped=tripped)
