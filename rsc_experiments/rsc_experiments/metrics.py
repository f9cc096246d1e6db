"""Trial metrics of the closed-loop experiments (ROS-free), with DESIGN.md's definitions.

- slip events, onset and offset delays, false alarms: exactly as the detector's own
  scoring (:mod:`rsc_slip_detector.metrics`), in sensor time, from ``t_start`` on (the
  fingers close on the fixture-held object before; contact making is not a grasp slip).
- arrest: the object's speed along the traction axis stays below 1 mm/s for
  ``ARREST_HOLD`` s; travel before arrest: displacement from truth onset to arrest.
- reaction: the first controller cycle, stamped no earlier than the truth onset minus
  the detection tolerance (50 ms, so an incipient-slip detection counts and an unrelated
  earlier false alarm does not), whose intensity grows and whose increment is non-zero;
  latency = its sensor stamp + the time it took to reach the hand, minus truth onset.
- grip: ``peak_normal_force_N`` = peak of the total (sum over pads) true normal force
  from the fixture's release (``release_t``, the scenario's ``fixture.release_start``) on;
  ``nominal_grip_N`` = the same total under tau_base: the measured median over the
  ``NOMINAL_WINDOW`` before the release if the controller added nothing then (alpha 0,
  or no controller recorded), else the scenario's target (sum of
  ``grasp.fingers[].target_force``); ``over_squeeze`` = peak / nominal;
  ``peak_pad_normal_force_N`` = the largest single-pad normal force of the whole trial.
- re-slips: ``reslip_events`` = the scored slip events after the first (the object slips
  again once held: a regulation that releases a grip still needed makes them);
  ``travel_after_arrest_mm`` = the displacement from the arrest to the end of the trial.
- ``alpha_at_limit_without_slip``: some controller cycle has alpha >= 99 % of the
  controller's ``alpha_limit`` while no scored truth slip is running: outside every
  event's [onset - 50 ms, offset + 50 ms + ``alpha_hold`` + ``ALPHA_SETTLE``] (the
  controller holds alpha ``hold_time`` after the flag falls, the prototype's
  ``single_step`` mode for ever; ``ALPHA_SETTLE`` allows the detector's offset delay and
  the decay below 99 %).
- verdict: ``motion_stopped`` = no scored slip event, or its arrest (the criterion above);
  ``arrested`` = ``motion_stopped`` and no failure of the grip: alpha at its limit without
  slip, or ``over_squeeze`` > ``OVER_SQUEEZE_LIMIT`` (1.5) in a trial without a slip event
  (an object squeezed that hard for nothing is a failure, not an arrest).
  ``failure_reason``: "" if arrested, else the reasons joined by ", " of
  ``not_stopped`` (the slip was not arrested), ``alpha_at_limit_without_slip``,
  ``over_squeeze``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rsc_controller.intensity import IntensityParams
from rsc_slip_detector.metrics import SCORE_START, SLIP_SPEED, TOLERANCE, score_trial, truth_events

ARREST_HOLD = 0.1  # [s] slip must stay stopped this long to count as arrested
RELEASE_START = 0.3  # [s] default fixture.release_start of rsc_sim_bridge.scenario_config
NOMINAL_WINDOW = 0.05  # [s] the nominal grip is measured over this window before the release
ALPHA_LIMIT = IntensityParams().alpha_limit  # [N] default of the controller's alpha_limit
ALPHA_HOLD = IntensityParams().hold_time  # [s] default of the controller's hold_time
ALPHA_AT_LIMIT = 0.99  # alpha >= this fraction of alpha_limit is at the limit
ALPHA_SETTLE = 0.25  # [s] after a slip's hold: the detector's offset delay and alpha's decay
OVER_SQUEEZE_LIMIT = 1.5  # peak / nominal grip above this without a slip event: a failure


@dataclass
class TrialTrace:
    """Time series of one trial (all times in sensor/simulation seconds).

    Attributes
    ----------
    t : array, shape (T,)
        Ground-truth sample times [s].
    slipping : array of bool, shape (T,)
        Truth: any contact slipping (> 1 mm/s).
    displacement : array, shape (T,)
        Object travel along the traction axis since the trial start [m].
    axial_speed : array, shape (T,)
        Object speed along the traction axis [m/s].
    off_axis : array, shape (T,)
        Object displacement orthogonal to the traction axis [m].
    rotation_deg : array, shape (T,)
        Object rotation angle since the trial start [deg].
    normal_forces : array, shape (T, P)
        True normal force per pad [N] (0 when not in contact).
    traction : array, shape (T,)
        Traction force applied [N].
    slip_t, slip_flag : arrays, shape (S,)
        Slip states: sensor stamp [s] and flag.
    react_t : float or None
        Sensor stamp of the first reacting torque command [s].
    react_applied_t : float or None
        Sim time at which that command was applied by the hand [s].
    max_torque_violation : float
        Largest amount by which any commanded torque exceeded its limit [N m] (0 = never).
    t_start : float
        Scoring starts here [s].
    net_force_perp : array, shape (T, 3), optional
        Net contact force on the object orthogonal to the traction axis [N] (the grasp's
        own wrench disturbance; the axial part balances the pull).
    alpha_t, alpha : arrays, shape (A,), optional
        Controller cycles (``controller/status``): sensor stamp [s] and alpha [N]; empty
        when no controller was recorded.
    alpha_limit : float
        The controller's ``alpha_limit`` parameter [N].
    alpha_hold : float
        The controller's ``hold_time`` parameter [s] (inf in ``single_step`` mode).
    release_t : float
        The fixture's release start [s] (the grasp alone holds the object from then on).
    target_grip : float or None
        The scenario's total target normal force (sum of ``grasp.fingers[].target_force``) [N].
    """

    t: np.ndarray
    slipping: np.ndarray
    displacement: np.ndarray
    axial_speed: np.ndarray
    off_axis: np.ndarray
    rotation_deg: np.ndarray
    normal_forces: np.ndarray
    traction: np.ndarray
    slip_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    slip_flag: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    react_t: float | None = None
    react_applied_t: float | None = None
    max_torque_violation: float = 0.0
    t_start: float = SCORE_START
    net_force_perp: np.ndarray | None = None
    alpha_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    alpha: np.ndarray = field(default_factory=lambda: np.zeros(0))
    alpha_limit: float = ALPHA_LIMIT
    alpha_hold: float = ALPHA_HOLD
    release_t: float = RELEASE_START
    target_grip: float | None = None


def set_trial_context(tr: TrialTrace, alpha_t=None, alpha=None, controller: dict | None = None,
                      scenario: str | None = None, seed: int = 0) -> TrialTrace:
    """Fill in ``tr`` what the grip figures need: the controller's cycles (stamps and
    alpha), its ``alpha_limit`` / ``hold_time`` parameters (``controller``: the node's
    parameters; defaults where absent) and the scenario's release time and target grip.
    Returns ``tr``."""
    if alpha_t is not None and alpha is not None:
        tr.alpha_t = np.asarray(alpha_t, dtype=float)
        tr.alpha = np.asarray(alpha, dtype=float)
    ctrl = controller or {}
    tr.alpha_limit = float(ctrl.get("alpha_limit", tr.alpha_limit))
    tr.alpha_hold = float(ctrl.get("hold_time", tr.alpha_hold))
    if ctrl.get("single_step"):
        tr.alpha_hold = math.inf  # the prototype's steps are held, by design
    if scenario is not None:
        from rsc_sim_bridge.scenarios import load_scenario

        cfg = load_scenario(scenario, seed).config
        tr.release_t = float(cfg.fixture.release_start)
        tr.target_grip = float(sum(f.target_force for f in cfg.grasp.fingers)) or None
    return tr


def grip_figures(tr: TrialTrace) -> dict[str, float | str]:
    """peak_normal_force_N, nominal_grip_N (and its source), over_squeeze,
    peak_pad_normal_force_N (see the module docstring)."""
    nan = float("nan")
    f = np.asarray(tr.normal_forces, dtype=float)
    total = f.sum(axis=1) if f.ndim == 2 else f
    t = np.asarray(tr.t, dtype=float)
    after = t >= tr.release_t
    peak = float(np.max(total[after])) if after.any() else nan
    win = (t >= tr.release_t - NOMINAL_WINDOW) & (t <= tr.release_t)
    measured = float(np.median(total[win])) if win.any() else nan
    # A reinforcement at the release (alpha > 0) inflates the measured grip: then the
    # scenario's target is the grip under tau_base.
    reinforced = False
    if tr.alpha.size:
        at = np.asarray(tr.alpha_t) <= tr.release_t
        recent = at & (np.asarray(tr.alpha_t) >= tr.release_t - NOMINAL_WINDOW)
        if not recent.any() and at.any():
            recent = np.asarray(tr.alpha_t) == np.max(np.asarray(tr.alpha_t)[at])
        reinforced = bool(np.any(np.asarray(tr.alpha)[recent] > 1e-3 * max(tr.alpha_limit, 1.0)))
    if math.isfinite(measured) and measured > 0.0 and not reinforced:
        nominal, source = measured, "measured"
    elif tr.target_grip:
        nominal, source = float(tr.target_grip), "scenario"
    else:
        nominal, source = nan, ""
    return {
        "peak_normal_force_N": peak,
        "nominal_grip_N": nominal,
        "nominal_grip_source": source,
        "over_squeeze": peak / nominal if math.isfinite(nominal) and nominal > 0.0 else nan,
        "peak_pad_normal_force_N": float(np.max(f)) if f.size else nan,
    }


def alpha_at_limit_without_slip(tr: TrialTrace) -> bool:
    """True if a controller cycle had alpha >= ALPHA_AT_LIMIT * alpha_limit outside every
    scored slip event's window (see the module docstring)."""
    if tr.alpha.size == 0 or tr.alpha_limit <= 0.0:
        return False
    a_t = np.asarray(tr.alpha_t, dtype=float)
    a = np.asarray(tr.alpha, dtype=float)
    at = (a > 0.0) & (a >= ALPHA_AT_LIMIT * tr.alpha_limit)
    scored = tr.t >= tr.t_start
    for on, off in truth_events(tr.t[scored], tr.slipping[scored]):
        at &= ~((a_t >= on - TOLERANCE) & (a_t <= off + TOLERANCE + tr.alpha_hold + ALPHA_SETTLE))
    return bool(at.any())


def object_motion(pos: np.ndarray, quat: np.ndarray, net_force: np.ndarray,
                  axis: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(off-axis travel [m], rotation since the start [deg], net contact force orthogonal
    to the pull [N]) of an object trajectory: positions (T, 3), quaternions (T, 4) as
    (x, y, z, w), net contact forces (T, 3), unit traction ``axis``."""
    rel = pos - pos[0]
    off = np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)
    d = np.minimum(np.abs(quat @ quat[0]), 1.0)
    rot = np.degrees(2.0 * np.arccos(d))
    return off, rot, net_force - np.outer(net_force @ axis, axis)


def truth_onset(t: np.ndarray, slipping: np.ndarray, t_start: float = SCORE_START) -> float | None:
    """[s] the first scored truth slip onset, or None."""
    scored = t >= t_start
    events = truth_events(t[scored], slipping[scored])
    return events[0][0] if events else None


def reaction_index(stamps: np.ndarray, alpha: np.ndarray, active: np.ndarray, onset: float | None) -> int | None:
    """Index of the controller cycle that reacts to the slip starting at ``onset``.

    The first cycle stamped >= onset - TOLERANCE whose alpha grew over the previous
    cycle's and whose torque increment is non-zero (``active``); None if there is none.
    """
    if onset is None:
        return None
    prev = np.concatenate([[0.0], alpha[:-1]])
    ok = (stamps >= onset - TOLERANCE) & (alpha > prev) & active
    idx = np.flatnonzero(ok)
    return int(idx[0]) if idx.size else None


def arrest_time(t: np.ndarray, speed: np.ndarray, after: float) -> float | None:
    """First time >= ``after`` from which |speed| < SLIP_SPEED for ARREST_HOLD s."""
    slow = np.abs(speed) < SLIP_SPEED
    start = None
    for i in np.flatnonzero(t >= after):
        if slow[i]:
            if start is None:
                start = i
            if t[i] - t[start] >= ARREST_HOLD:
                return float(t[start])
        else:
            start = None
    return None


def trial_metrics(tr: TrialTrace) -> dict[str, float | bool | str | None]:
    """Every per-trial figure of the experiment reports (NaN where undefined)."""
    out: dict[str, float | bool | str | None] = {}
    nan = float("nan")
    scored = tr.t >= tr.t_start
    onset = truth_onset(tr.t, tr.slipping, tr.t_start)
    score = score_trial(tr.slip_t, tr.slip_flag, tr.t, tr.slipping & scored, t_start=tr.t_start)
    out["truth_onset_s"] = onset if onset is not None else nan
    out["onset_delay_ms"] = score.onset_delays[0] * 1e3 if score.onset_delays else nan
    out["offset_delay_ms"] = score.offset_delays[0] * 1e3 if score.offset_delays else nan
    out["false_alarms"] = float(score.false_alarms)
    out["reslip_events"] = float(max(score.events - 1, 0))
    # What a flag stuck on hides from the counts (rsc_slip_detector.metrics).
    out["flag_on_no_slip_fraction"] = (score.flag_on_no_slip_fraction
                                       if score.flag_on_no_slip_fraction is not None else nan)
    out["stuck_from_start"] = bool(score.stuck_from_start)
    reaction_keys = ("reaction_latency_ms", "displacement_during_reaction_mm", "reaction_to_stop_ms",
                     "induced_off_axis_mm", "induced_rotation_deg", "induced_net_force_N")
    if onset is None:
        for k in ("time_to_arrest_ms", "travel_mm", "travel_after_arrest_mm", *reaction_keys):
            out[k] = nan
        out["arrested"] = True
    else:
        arrest = arrest_time(tr.t, tr.axial_speed, onset)
        out["arrested"] = arrest is not None
        out["time_to_arrest_ms"] = (arrest - onset) * 1e3 if arrest is not None else nan
        last = len(tr.t) - 1
        i0 = int(np.searchsorted(tr.t, onset))
        i1 = min(int(np.searchsorted(tr.t, arrest)), last) if arrest is not None else last
        out["travel_mm"] = float(tr.displacement[i1] - tr.displacement[i0]) * 1e3
        out["travel_after_arrest_mm"] = (float(tr.displacement[last] - tr.displacement[i1]) * 1e3
                                         if arrest is not None else nan)
        if tr.react_applied_t is not None:
            j0 = min(int(np.searchsorted(tr.t, tr.react_applied_t)), last)
            out["reaction_latency_ms"] = (tr.react_applied_t - onset) * 1e3
            out["displacement_during_reaction_mm"] = float(tr.displacement[i1] - tr.displacement[j0]) * 1e3
            out["reaction_to_stop_ms"] = (arrest - tr.react_applied_t) * 1e3 if arrest is not None else nan
            # Motion the correction induced: off-axis travel and rotation after it began.
            out["induced_off_axis_mm"] = float(np.max(np.abs(tr.off_axis[j0:] - tr.off_axis[j0]))) * 1e3
            out["induced_rotation_deg"] = float(np.max(np.abs(tr.rotation_deg[j0:] - tr.rotation_deg[j0])))
            if tr.net_force_perp is not None and len(tr.net_force_perp) == len(tr.t):
                d = tr.net_force_perp[j0:] - tr.net_force_perp[j0]
                out["induced_net_force_N"] = float(np.max(np.linalg.norm(d, axis=1)))
            else:
                out["induced_net_force_N"] = nan
        else:
            for k in reaction_keys:
                out[k] = nan
    out.update(grip_figures(tr))
    out["alpha_at_limit_without_slip"] = alpha_at_limit_without_slip(tr)
    # The verdict: a slip stopped (or none) by a grip that did not fail.
    out["motion_stopped"] = bool(out["arrested"])
    reasons = [] if out["motion_stopped"] else ["not_stopped"]
    if out["alpha_at_limit_without_slip"]:
        reasons.append("alpha_at_limit_without_slip")
    if onset is None and out["over_squeeze"] > OVER_SQUEEZE_LIMIT:  # NaN compares False
        reasons.append("over_squeeze")
    out["arrested"] = not reasons
    out["failure_reason"] = ", ".join(reasons)
    out["peak_rotation_deg"] = float(np.max(np.abs(tr.rotation_deg))) if tr.rotation_deg.size else nan
    out["max_torque_violation_Nm"] = float(tr.max_torque_violation)
    return out


def summarize(values: list[float]) -> dict[str, float]:
    """median, p95, mean, std, n of the finite values (NaN when none)."""
    v = np.asarray([x for x in values if x is not None and np.isfinite(x)], dtype=float)
    if v.size == 0:
        return {"median": float("nan"), "p95": float("nan"), "mean": float("nan"), "std": float("nan"), "n": 0}
    return {
        "median": float(np.median(v)),
        "p95": float(np.percentile(v, 95)),
        "mean": float(np.mean(v)),
        "std": float(np.std(v)),
        "n": int(v.size),
    }
