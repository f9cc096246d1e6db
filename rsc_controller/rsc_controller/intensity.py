"""Force intensity alpha regulated from the slip state (ROS-free).

alpha [N] is the magnitude of the internal-force increment Delta f0 = alpha f0*
(||f0*||_2 = 1). Continuous regulation (this project):

- while slip is flagged, alpha grows at ``rate * confidence * (1 + duration_gain * d)``
  [N/s], d [s] the slip duration (longer slips are answered faster);
- after slip stops, alpha is held for ``hold_time`` [s], then decays linearly at
  ``decay_rate`` [N/s] down to 0;
- a slip that starts again while alpha decays (a re-slip: the reinforcement, once
  released, was not enough for the load still there) sets a *floor* ``reslip_margin`` [N]
  above the alpha it started at: the decay stops at the floor, which itself decays at
  ``floor_decay_rate`` [N/s] (after the hold), so a grip that is no longer needed is still
  released, slowly. Without it a sustained load makes a limit cycle: hold, decay, re-slip,
  squeeze, every ~0.25 s (measured in the closed loop, rsc_controller/README.md);
- a stale input (watchdog: the slip state or the grasp model stopped coming) is the
  safe state of a broken graph: no growth, alpha is *held* for ``stale_hold`` [s] (the
  object stays gripped while a node restarts), then decays linearly at
  ``stale_decay_rate`` [N/s]; fresh inputs resume the regulation from the alpha reached;
- alpha never exceeds ``alpha_limit`` nor the torque-margin cap ``alpha_max`` given at
  each step (see :func:`alpha_cap`).

The paper's prototype (``single_step=True``): each slip onset (rising edge of the flag)
adds one step of ``step_size`` [N], which is then held (no decay, no growth); only the
watchdog's decay (after its hold) brings it back to 0.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from rsc_common.config import setting, validate


def alpha_cap(tau_base: np.ndarray, direction: np.ndarray, tau_min: np.ndarray, tau_max: np.ndarray) -> float:
    """Largest alpha >= 0 with tau_min <= tau_base + alpha * direction <= tau_max.

    Exact per-joint ratio: for d_j > 0 the bound is (tau_max_j - tau_base_j) / d_j, for
    d_j < 0 it is (tau_min_j - tau_base_j) / d_j; joints with d_j = 0 do not bound it.
    0 when tau_base is already outside the limits along the direction; inf when the
    direction is zero.

    Parameters
    ----------
    tau_base, direction, tau_min, tau_max : array-like, shape (m,)
        [N m] base torque, torque per unit alpha [N m / N], limits.
    """
    tb = np.asarray(tau_base, dtype=float)
    d = np.asarray(direction, dtype=float)
    lo = np.asarray(tau_min, dtype=float)
    hi = np.asarray(tau_max, dtype=float)
    if not (tb.shape == d.shape == lo.shape == hi.shape) or tb.ndim != 1:
        raise ValueError(
            f"alpha_cap: shapes must be equal (m,), got tau_base {tb.shape}, direction {d.shape}, "
            f"tau_min {lo.shape}, tau_max {hi.shape}"
        )
    pos = d > 0.0
    neg = d < 0.0
    cap = math.inf
    if np.any(pos):
        cap = min(cap, float(np.min((hi[pos] - tb[pos]) / d[pos])))
    if np.any(neg):
        cap = min(cap, float(np.min((lo[neg] - tb[neg]) / d[neg])))
    return max(cap, 0.0)


@dataclass
class IntensityParams:
    """Parameters of the alpha regulation; each field is also the controller node's
    parameter of the name given by ``param`` (one source: :mod:`rsc_common.config`)."""

    rate: float = setting(200.0, "Growth rate of the force intensity while slipping, at confidence 1", unit="N/s",
                          low=0.0, high=10000.0, param="alpha_rate")
    duration_gain: float = setting(0.0, "Extra relative growth per second of ongoing slip", unit="1/s",
                                   low=0.0, high=1000.0)
    hold_time: float = setting(0.2, "Time alpha is held after slip stops", unit="s", low=0.0, high=60.0)
    decay_rate: float = setting(30.0, "Linear decay of alpha after the hold", unit="N/s", low=0.0, high=10000.0)
    alpha_limit: float = setting(40.0, "Absolute cap on the force intensity", unit="N", low=0.0, high=1000.0)
    single_step: bool = setting(False, "The paper's prototype: one step of step_size per slip onset, held",
                                unit="bool")
    step_size: float = setting(10.0, "Intensity step per slip onset when single_step is true", unit="N",
                               low=0.0, high=1000.0)
    max_dt: float = setting(0.05, "Longest integration step of alpha (gaps are not integrated)", unit="s",
                            low=0.0, high=1.0)
    stale_hold: float = setting(
        2.0, "Safe state of a broken graph: while the slip state or the grasp model is stale (watchdog), the "
        "reinforcement is held this long (a node restarting), then decays at stale_decay_rate", unit="s",
        low=0.0, high=60.0)
    stale_decay_rate: float = setting(5.0, "Linear decay of alpha after the stale hold", unit="N/s",
                                      low=0.0, high=10000.0)
    reslip_margin: float = setting(
        2.0, "A slip that starts while alpha decays sets a floor this far above the alpha it started at; the "
        "decay stops at the floor (0: no floor, alpha decays to 0)", unit="N", low=0.0, high=1000.0)
    floor_decay_rate: float = setting(1.0, "Linear decay of the re-slip floor after the hold", unit="N/s",
                                      low=0.0, high=10000.0)

    def validate(self) -> None:
        """Raise ValueError naming the first field out of its type or range."""
        validate(self)


class IntensityRegulator:
    """Stateful alpha regulation; call :meth:`step` once per control cycle."""

    def __init__(self, params: IntensityParams | None = None) -> None:
        self.params = params or IntensityParams()
        self.params.validate()
        self.alpha = 0.0
        #: [N] the decay stops here (set by a re-slip, see the module docstring).
        self.floor = 0.0
        #: Slips that started while alpha decayed (each raised the floor).
        self.reslips = 0
        self._t: float | None = None
        self._last_slip_t: float | None = None
        self._was_slipping = False
        self._stale_since: float | None = None

    def reset(self) -> None:
        self.alpha = 0.0
        self.floor = 0.0
        self._t = None
        self._last_slip_t = None
        self._was_slipping = False
        self._stale_since = None

    def step(
        self,
        t: float,
        slip: bool,
        confidence: float,
        slip_duration: float,
        alpha_max: float,
        stale: bool = False,
    ) -> float:
        """Advance to time ``t`` [s] and return alpha [N].

        Parameters
        ----------
        t : float
            [s] time of this cycle (monotonic; a step back is treated as dt = 0).
        slip : bool
            Grasp-level slip flag.
        confidence : float
            [0..1] confidence of the flag (clipped).
        slip_duration : float
            [s] time since the flag rose (0 when not slipping).
        alpha_max : float
            [N] torque-margin cap for this cycle (>= 0, may be inf).
        stale : bool
            An input is stale: no growth; alpha held for ``stale_hold`` from the first
            stale cycle, then decays at ``stale_decay_rate``.
        """
        p = self.params
        if not math.isfinite(t):
            raise ValueError(f"time must be finite, got {t!r}")
        dt = 0.0 if self._t is None else min(max(t - self._t, 0.0), p.max_dt)
        self._t = t
        conf = min(max(float(confidence), 0.0), 1.0) if math.isfinite(confidence) else 0.0
        dur = max(float(slip_duration), 0.0) if math.isfinite(slip_duration) else 0.0
        slip = bool(slip) and not stale
        a = self.alpha
        if stale:
            if self._stale_since is None:
                self._stale_since = t
            # Gaps are not integrated (max_dt): the hold counts from the first stale
            # cycle, the decay only the time after it.
            held_until = self._stale_since + p.stale_hold
            if t > held_until:
                a -= p.stale_decay_rate * min(dt, t - held_until)
            self.floor = min(self.floor, max(a, 0.0))  # a broken graph's release is not stopped by it
            self._was_slipping = False
        else:
            if self._stale_since is not None:
                # Inputs are back: the regulation resumes from the alpha reached, with the
                # normal hold (then decay) counted from now.
                self._stale_since = None
                if a > 0.0:
                    self._last_slip_t = t
            # Past the hold of the last slip: alpha decays (a > 0 implies a last slip).
            past_hold = self._last_slip_t is None or t - self._last_slip_t > p.hold_time
            if p.single_step:
                if slip and not self._was_slipping:
                    a += p.step_size
                if slip:
                    self._last_slip_t = t
            elif slip:
                if not self._was_slipping and past_hold and a > 0.0 and p.reslip_margin > 0.0:
                    # A re-slip: what was released was needed.
                    self.floor = max(self.floor, min(a + p.reslip_margin, p.alpha_limit))
                    self.reslips += 1
                a += p.rate * conf * (1.0 + p.duration_gain * dur) * dt
                self._last_slip_t = t
            elif past_hold:
                self.floor = max(self.floor - p.floor_decay_rate * dt, 0.0)
                # The decay stops at the floor; it never lifts alpha up to it.
                a = max(a - p.decay_rate * dt, min(a, self.floor))
        self._was_slipping = slip
        cap = min(p.alpha_limit, alpha_max if alpha_max >= 0.0 else 0.0)
        # The stored level does not grow past the cap (no wind-up), but a cap that drops
        # for a few cycles (one grasp model without a usable profile, tau_base near a
        # limit) does not erase the reinforcement already built: it returns with the cap.
        if a > self.alpha:
            a = min(a, max(self.alpha, cap))
        self.alpha = min(max(a, 0.0), p.alpha_limit)
        return min(self.alpha, cap)
