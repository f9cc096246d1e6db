"""Trial metrics of the closed-loop experiments (ROS-free), with DESIGN.md's definitions.

- slip onset (truth): first instant any contacting pad slips (> 1 mm/s relative speed);
  slip offset: last such instant.
- onset delay: truth onset -> first published slip=true (sensor stamps); offset likewise.
- arrest: the object's speed along the traction axis stays below 1 mm/s for
  ``ARREST_HOLD`` s; travel before arrest: displacement from truth onset to arrest.
- reaction: the first torque command whose increment is non-zero (the controller
  reacted); latency = its sensor stamp + the time it took to reach the hand, minus truth
  onset.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

SLIP_SPEED = 1e-3  # [m/s] DESIGN.md slip definition
ARREST_HOLD = 0.1  # [s] slip must stay stopped this long to count as arrested
FALSE_ALARM_WINDOW = 0.05  # [s] a detection with no truth slip within this is a false alarm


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


def truth_events(t: np.ndarray, slipping: np.ndarray, merge_gap: float = 0.05) -> list[tuple[float, float]]:
    """(onset, offset) of each truth slip episode; gaps shorter than merge_gap merge."""
    events: list[list[float]] = []
    idx = np.flatnonzero(slipping)
    for i in idx:
        if events and t[i] - events[-1][1] <= merge_gap:
            events[-1][1] = float(t[i])
        else:
            events.append([float(t[i]), float(t[i])])
    return [(a, b) for a, b in events]


def flag_edges(ts: np.ndarray, flag: np.ndarray) -> tuple[list[float], list[float]]:
    """Rising and falling edge times of a boolean series."""
    f = np.asarray(flag, bool)
    if f.size == 0:
        return [], []
    d = np.diff(f.astype(int), prepend=0)
    return [float(x) for x in ts[d == 1]], [float(x) for x in ts[d == -1]]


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


def trial_metrics(tr: TrialTrace) -> dict[str, float | bool | None]:
    """Every per-trial figure of the experiment reports (NaN where undefined)."""
    out: dict[str, float | bool | None] = {}
    events = truth_events(tr.t, tr.slipping)
    onset = events[0][0] if events else None
    rises, falls = flag_edges(tr.slip_t, tr.slip_flag)
    nan = float("nan")
    out["truth_onset_s"] = onset if onset is not None else nan
    if onset is not None:
        det = [r for r in rises if r >= onset - FALSE_ALARM_WINDOW]
        out["onset_delay_ms"] = (det[0] - onset) * 1e3 if det else nan
        # Offset: of the episode that contains the detection.
        offset = events[0][1]
        fall_after = [f for f in falls if f >= (det[0] if det else onset)]
        out["offset_delay_ms"] = (fall_after[0] - offset) * 1e3 if fall_after else nan
        arrest = arrest_time(tr.t, tr.axial_speed, onset)
        out["arrested"] = arrest is not None
        out["time_to_arrest_ms"] = (arrest - onset) * 1e3 if arrest is not None else nan
        i0 = int(np.searchsorted(tr.t, onset))
        i1 = int(np.searchsorted(tr.t, arrest)) if arrest is not None else len(tr.t) - 1
        out["travel_mm"] = float(tr.displacement[min(i1, len(tr.t) - 1)] - tr.displacement[i0]) * 1e3
        if tr.react_applied_t is not None:
            out["reaction_latency_ms"] = (tr.react_applied_t - onset) * 1e3
            j0 = int(np.searchsorted(tr.t, tr.react_applied_t))
            j0 = min(j0, len(tr.t) - 1)
            out["displacement_during_reaction_mm"] = float(tr.displacement[min(i1, len(tr.t) - 1)] - tr.displacement[j0]) * 1e3
            out["reaction_to_stop_ms"] = (arrest - tr.react_applied_t) * 1e3 if arrest is not None else nan
            # Motion the correction induced: off-axis travel and rotation after it began.
            out["induced_off_axis_mm"] = float(np.max(np.abs(tr.off_axis[j0:] - tr.off_axis[j0]))) * 1e3
            out["induced_rotation_deg"] = float(np.max(np.abs(tr.rotation_deg[j0:] - tr.rotation_deg[j0])))
        else:
            for k in ("reaction_latency_ms", "displacement_during_reaction_mm", "reaction_to_stop_ms",
                      "induced_off_axis_mm", "induced_rotation_deg"):
                out[k] = nan
    else:
        for k in ("onset_delay_ms", "offset_delay_ms", "time_to_arrest_ms", "travel_mm", "reaction_latency_ms",
                  "displacement_during_reaction_mm", "reaction_to_stop_ms", "induced_off_axis_mm",
                  "induced_rotation_deg"):
            out[k] = nan
        out["arrested"] = True
    truth_times = tr.t[tr.slipping]
    false_alarms = 0
    for r in rises:
        if truth_times.size == 0 or np.min(np.abs(truth_times - r)) > FALSE_ALARM_WINDOW:
            false_alarms += 1
    out["false_alarms"] = float(false_alarms)
    out["peak_normal_force_N"] = float(np.max(tr.normal_forces)) if tr.normal_forces.size else nan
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
