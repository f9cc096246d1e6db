"""Detection metrics of DESIGN.md, all in sensor time.

- Truth events: maximal intervals where some pad slips faster than 1 mm/s; two intervals
  closer than ``merge_gap`` (50 ms) are one event (stick-slip chatter). Onset: first
  instant of the event; offset: its last instant.
- Detections: maximal runs of published ``slip=true``; a run starts at the stamp of its
  first true decision and ends at the stamp of the first false decision after it (the
  last stamp if it lasts to the end). The flag holds from one decision to the next.
- A detection matches an event when it overlaps [onset - 50 ms, offset + 50 ms] (the
  event's matching window). Recall: fraction of events with a matching detection. Onset
  delay: start of the first matching detection - onset. Offset delay: end of the last
  matching detection - offset.
- False alarm: a detection that matches no scored event (no truth slip within 50 ms of
  it). Rate per minute of scored sensor time.
- Scoring starts at ``t_start`` (simulated trials: 0.2 s, after the fingers have closed
  on the object held by the fixture; the contacts' making is a > 1 mm/s relative motion
  but not a slip of the grasp) or at the first decision if that is later; it ends at the
  last decision. Events starting earlier are not scored. A detection that started
  earlier but is still on at ``t_start`` is clipped to start at ``t_start`` and scored
  like any other: it matches an event (its onset delay can then be negative) or it is a
  false alarm; a detection that ended by ``t_start`` is ignored. An event still running
  at the end of the recording has no offset delay.
- Flag on without slip (what recall and false-alarm counts cannot show: a flag stuck on
  is one "detection" that matches every event): ``scored_s`` = scored time;
  ``outside_events_s`` = scored time outside every scored event's matching window;
  ``flag_on_s`` = scored time with the flag on; ``flag_on_no_slip_s`` = scored time with
  the flag on outside every matching window; ``flag_on_no_slip_fraction`` =
  ``flag_on_no_slip_s / outside_events_s`` (None when ``outside_events_s`` is 0).
- Stuck from start: the flag is on at ``t_start`` (a detection starts there, clipped or
  not) and on for more than 90 % of the scored time.
- Per-pad false alarms (only when per-pad probabilities, the on threshold and per-pad
  truth are given): per pad, maximal runs of probability >= the on threshold (no
  hysteresis), clipped at ``t_start`` as detections are; the pad's truth events (its
  slip > 1 mm/s, merged as above). A run that overlaps no matching window of its own
  pad's truth events is a false alarm of that pad (every truth event of the pad counts,
  also one that started before ``t_start``): ``false_alarms_per_pad`` {pad: count}.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

TOLERANCE = 0.050  # [s]
MERGE_GAP = 0.050  # [s]
SLIP_SPEED = 1e-3  # [m/s] a pad slips above this speed (DESIGN.md)
#: [s] scoring (and training loss) start of a simulated trial: the fingers have closed on the
#: fixture-held object by then. Flags raised before it are still reported (stuck_from_start).
SCORE_START = 0.2


def intervals(t: np.ndarray, flag: np.ndarray, merge_gap: float = 0.0) -> list[tuple[float, float]]:
    """Maximal runs of ``flag`` as (start, end) stamps [s].

    ``end`` is the stamp of the first false sample after the run (the last stamp if the
    run lasts to the end). Runs separated by less than ``merge_gap`` are merged.
    """
    t = np.asarray(t, dtype=float)
    f = np.asarray(flag, dtype=bool)
    if t.shape != f.shape or t.ndim != 1:
        raise ValueError(f"t and flag must be 1-D of equal length, got {t.shape} and {f.shape}")
    out: list[tuple[float, float]] = []
    if f.size == 0:
        return out
    d = np.diff(np.concatenate([[0], f.astype(np.int8), [0]]))
    rises = np.nonzero(d == 1)[0]
    falls = np.nonzero(d == -1)[0]
    for r, fl in zip(rises, falls, strict=True):
        end = t[fl] if fl < t.size else t[-1]
        if out and t[r] - out[-1][1] < merge_gap:
            out[-1] = (out[-1][0], end)
        else:
            out.append((float(t[r]), float(end)))
    return out


def truth_events(t: np.ndarray, slipping: np.ndarray, merge_gap: float = MERGE_GAP) -> list[tuple[float, float]]:
    """Truth slip events (onset, offset) [s]; offset = last slipping instant."""
    t = np.asarray(t, dtype=float)
    s = np.asarray(slipping, dtype=bool)
    ev: list[tuple[float, float]] = []
    if s.size == 0:
        return ev
    d = np.diff(np.concatenate([[0], s.astype(np.int8), [0]]))
    for r, fl in zip(np.nonzero(d == 1)[0], np.nonzero(d == -1)[0], strict=True):
        on, off = float(t[r]), float(t[fl - 1])
        if ev and on - ev[-1][1] < merge_gap:
            ev[-1] = (ev[-1][0], off)
        else:
            ev.append((on, off))
    return ev


@dataclass
class TrialScore:
    events: int = 0
    detected: int = 0
    onset_delays: list[float] = field(default_factory=list)  # [s]
    offset_delays: list[float] = field(default_factory=list)  # [s]
    false_alarms: int = 0
    duration: float = 0.0  # [s] scored sensor time
    scenario: str = ""
    scored_s: float = 0.0  # [s] scored sensor time (= duration)
    outside_events_s: float = 0.0  # [s] scored time outside every event's matching window
    flag_on_s: float = 0.0  # [s] scored time with the flag on
    flag_on_no_slip_s: float = 0.0  # [s] scored time with the flag on outside every matching window
    flag_on_no_slip_fraction: float | None = None  # flag_on_no_slip_s / outside_events_s (None if 0 / 0)
    stuck_from_start: bool = False  # on at t_start and on for > STUCK_FRACTION of the scored time
    false_alarms_per_pad: dict[str, int] | None = None  # {pad: count}; None when not scored per pad
    # Per scored event, when the truth slip speed is given: its travel [m] (speed integrated
    # over the event) and its onset delay [s] (None: missed).
    event_travel: list[float] = field(default_factory=list)
    event_onset_delay: list[float | None] = field(default_factory=list)


#: A flag on at t_start and on for more than this fraction of the scored time is stuck.
STUCK_FRACTION = 0.9


def _clip_runs(runs: list[tuple[float, float]], start: float) -> list[tuple[float, float]]:
    """Runs that are on at or after ``start``, those still on at ``start`` clipped to it."""
    return [(max(a, start), b) for a, b in runs if a >= start or b > start]


def _union(iv: Iterable[tuple[float, float]]) -> list[tuple[float, float]]:
    """Disjoint sorted union of closed intervals."""
    out: list[tuple[float, float]] = []
    for a, b in sorted((float(a), float(b)) for a, b in iv if b >= a):
        if out and a <= out[-1][1]:
            out[-1] = (out[-1][0], max(out[-1][1], b))
        else:
            out.append((a, b))
    return out


def _intersect(x: list[tuple[float, float]], y: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Intersection of two disjoint sorted interval lists."""
    out, i, j = [], 0, 0
    while i < len(x) and j < len(y):
        a, b = max(x[i][0], y[j][0]), min(x[i][1], y[j][1])
        if a < b:
            out.append((a, b))
        if x[i][1] < y[j][1]:
            i += 1
        else:
            j += 1
    return out


def _measure(iv: list[tuple[float, float]]) -> float:
    return float(sum(b - a for a, b in iv))


def _overlaps(run: tuple[float, float], events: list[tuple[float, float]], tolerance: float) -> bool:
    a, b = run
    return any(a <= off + tolerance and b >= on - tolerance for on, off in events)


def score_trial(
    decision_t: np.ndarray,
    decision_slip: np.ndarray,
    truth_t: np.ndarray,
    truth_slipping: np.ndarray,
    scenario: str = "",
    tolerance: float = TOLERANCE,
    t_start: float = 0.0,
    pad_probability: np.ndarray | None = None,
    on_threshold: float | None = None,
    pad_names: Sequence[str] | None = None,
    pad_truth: np.ndarray | None = None,
    pad_truth_t: np.ndarray | None = None,
    truth_speed: np.ndarray | None = None,
) -> TrialScore:
    """Score one trial's decisions against its ground truth (see module docstring).

    Parameters
    ----------
    decision_t : ndarray, shape (F,)
        [s] decision stamps (sensor time), increasing.
    decision_slip : ndarray, shape (F,), bool
    truth_t : ndarray, shape (k,)
        [s] truth stamps.
    truth_slipping : ndarray, shape (k,), bool
        Grasp-level truth (any pad > 1 mm/s).
    pad_probability : ndarray, shape (F, C), optional
        [0..1] per-pad probability of each decision; with ``on_threshold`` and
        ``pad_truth``, scores ``false_alarms_per_pad``.
    on_threshold : float, optional
        [1] probability at or above which a pad's run is on.
    pad_names : sequence of str, shape (C,), optional
        Pad of each channel (default: rsc_description PAD_NAMES when C matches).
    pad_truth : ndarray, shape (F, C) or (k', C), optional
        Per-pad truth: bool (slipping) or the slip speed [m/s] (slipping above 1 mm/s).
    pad_truth_t : ndarray, shape (k',), optional
        [s] stamps of ``pad_truth`` (default: ``decision_t``).
    truth_speed : ndarray, shape (k,), optional
        [m/s] the grasp's slip speed at ``truth_t`` (fastest pad); with it, each event's
        travel and onset delay are kept (``event_travel``, ``event_onset_delay``).
    """
    dec_t = np.asarray(decision_t, dtype=float)
    s0 = max(float(dec_t[0]), t_start) if dec_t.size else t_start
    # A run still on at the scoring start is clipped to it (a flag stuck on from the
    # first frame is scored, not dropped).
    det = _clip_runs(intervals(dec_t, decision_slip), s0)
    ev = truth_events(truth_t, truth_slipping)
    t_end = float(np.asarray(truth_t)[-1]) if len(truth_t) else 0.0
    # Score only truth inside the decision time span (a replay can start late).
    if dec_t.size:
        t_end = min(t_end, float(dec_t[-1]))
        ev = [e for e in ev if e[0] >= s0 and e[0] <= dec_t[-1]]
    span = float(dec_t[-1] - s0) if dec_t.size > 1 else 0.0
    s = TrialScore(events=len(ev), duration=max(span, 0.0), scenario=scenario)
    s.scored_s = s.duration
    matched = [False] * len(det)
    tt = np.asarray(truth_t, dtype=float)
    speed = None if truth_speed is None else np.asarray(truth_speed, dtype=float)
    if speed is not None and speed.shape != tt.shape:
        raise ValueError(f"truth_speed must have the shape of truth_t {tt.shape}, got {speed.shape}")
    for on, off in ev:
        hits = [j for j, (a, b) in enumerate(det) if a <= off + tolerance and b >= on - tolerance]
        if speed is not None:
            inside = (tt >= on) & (tt <= off)
            s.event_travel.append(float(np.trapezoid(speed[inside], tt[inside])) if inside.sum() > 1 else 0.0)
            s.event_onset_delay.append(det[hits[0]][0] - on if hits else None)
        if not hits:
            continue
        s.detected += 1
        for j in hits:
            matched[j] = True
        s.onset_delays.append(det[hits[0]][0] - on)
        if off < t_end - 1e-3:  # the event ended inside the recording
            s.offset_delays.append(det[hits[-1]][1] - off)
    s.false_alarms = matched.count(False)
    if s.duration > 0.0:
        scored = [(s0, float(dec_t[-1]))]
        windows = _intersect(_union((on - tolerance, off + tolerance) for on, off in ev), scored)
        flag = _intersect(_union(det), scored)
        s.outside_events_s = max(s.duration - _measure(windows), 0.0)
        s.flag_on_s = _measure(flag)
        s.flag_on_no_slip_s = max(s.flag_on_s - _measure(_intersect(flag, windows)), 0.0)
        s.flag_on_no_slip_fraction = s.flag_on_no_slip_s / s.outside_events_s if s.outside_events_s > 1e-9 else None
        s.stuck_from_start = bool(det) and det[0][0] <= s0 and s.flag_on_s > STUCK_FRACTION * s.duration
    if pad_probability is not None:
        s.false_alarms_per_pad = _pad_false_alarms(dec_t, s0, tolerance, pad_probability, on_threshold, pad_names,
                                                   pad_truth, pad_truth_t)
    return s


def _pad_false_alarms(dec_t: np.ndarray, s0: float, tolerance: float, pad_probability: np.ndarray,
                      on_threshold: float | None, pad_names: Sequence[str] | None, pad_truth: np.ndarray | None,
                      pad_truth_t: np.ndarray | None) -> dict[str, int]:
    """{pad: false alarms} of the per-pad runs (see module docstring)."""
    p = np.asarray(pad_probability, dtype=float)
    if on_threshold is None or pad_truth is None:
        raise ValueError("per-pad scoring needs on_threshold and pad_truth with pad_probability")
    if p.ndim != 2 or p.shape[0] != dec_t.size:
        raise ValueError(f"pad_probability must have shape ({dec_t.size}, C), got {p.shape}")
    truth = np.asarray(pad_truth)
    tt = dec_t if pad_truth_t is None else np.asarray(pad_truth_t, dtype=float)
    if truth.shape != (tt.size, p.shape[1]):
        raise ValueError(f"pad_truth must have shape ({tt.size}, {p.shape[1]}), got {truth.shape}")
    slipping = truth if truth.dtype == bool else truth > SLIP_SPEED
    if pad_names is None:
        from rsc_description.hand import PAD_NAMES

        pad_names = PAD_NAMES if len(PAD_NAMES) == p.shape[1] else [f"channel_{c}" for c in range(p.shape[1])]
    if len(pad_names) != p.shape[1]:
        raise ValueError(f"{len(pad_names)} pad names for {p.shape[1]} channels")
    out: dict[str, int] = {}
    for c, name in enumerate(pad_names):
        runs = _clip_runs(intervals(dec_t, p[:, c] >= on_threshold), s0)
        events = truth_events(tt, slipping[:, c])
        out[str(name)] = sum(not _overlaps(r, events, tolerance) for r in runs)
    return out


def _stats(values_s: Sequence[float]) -> dict:
    v = np.asarray(values_s, dtype=float) * 1e3
    if v.size == 0:
        return {"median": None, "p95": None, "mean": None, "std": None, "max": None, "n": 0}
    return {
        "median": float(np.median(v)),
        "p95": float(np.percentile(v, 95)),
        "mean": float(v.mean()),
        "std": float(v.std()),
        "max": float(v.max()),
        "n": int(v.size),
    }


def _pad_sums(scores: Sequence[TrialScore]) -> dict[str, int] | None:
    per = [s.false_alarms_per_pad for s in scores if s.false_alarms_per_pad is not None]
    if not per:
        return None
    out: dict[str, int] = {}
    for d in per:
        for k, v in d.items():
            out[k] = out.get(k, 0) + int(v)
    return out


def _flag_on_figures(scores: Sequence[TrialScore]) -> dict:
    """Sums over trials of the flag-on-without-slip figures, their fraction, stuck trials."""
    no_slip = sum(s.outside_events_s for s in scores)
    on_no_slip = sum(s.flag_on_no_slip_s for s in scores)
    out = {
        "scored_s": sum(s.scored_s for s in scores),
        "outside_events_s": no_slip,
        "flag_on_s": sum(s.flag_on_s for s in scores),
        "flag_on_no_slip_s": on_no_slip,
        "flag_on_no_slip_fraction": (on_no_slip / no_slip) if no_slip > 1e-9 else None,
        "stuck_trials": sum(bool(s.stuck_from_start) for s in scores),
    }
    pads = _pad_sums(scores)
    if pads is not None:
        out["false_alarms_per_pad"] = pads
    return out


def rate_upper_bound(count: int, minutes: float, confidence: float = 0.95) -> float | None:
    """[1/min] One-sided exact (Poisson, chi-square) upper confidence bound of an event rate
    from ``count`` events in ``minutes``; None without time. 0 events in 1.5 min bound the
    rate at 2.0 a minute: too few minutes cannot show a budget of 1 a minute."""
    if not minutes > 0.0:
        return None
    from scipy.stats import chi2

    return float(chi2.ppf(confidence, 2 * (int(count) + 1)) / 2.0 / minutes)


def _no_slip_trials_figures(scores: list[TrialScore]) -> dict:
    """False alarms per minute of the trials without any slip event (generated trials: the
    no-slip draws), with the time behind it: its minutes, its count and the rate's 95 % upper
    bound, so that a figure from a minute of data does not read as evidence."""
    quiet = [s for s in scores if s.events == 0]
    m = sum(s.duration for s in quiet) / 60.0
    n = sum(s.false_alarms for s in quiet)
    return {"false_alarms_per_min_no_slip_trials": (n / m) if m > 0 else None,
            "no_slip_trials": len(quiet), "no_slip_trials_minutes": m, "no_slip_trials_false_alarms": n,
            "false_alarms_per_min_no_slip_trials_upper95": rate_upper_bound(n, m)}


def aggregate(scores: Iterable[TrialScore], detector: str, no_slip_scenario: str = "manipulation_no_slip") -> dict:
    """Report of the issue: onset/offset delay stats [ms], recall, false alarms per minute,
    flag-on time without slip (sums and fraction), stuck trials, per-pad false alarms (when
    scored); the same per scenario."""
    scores = list(scores)
    on = [d for s in scores for d in s.onset_delays]
    off = [d for s in scores for d in s.offset_delays]
    events = sum(s.events for s in scores)
    detected = sum(s.detected for s in scores)
    fa = sum(s.false_alarms for s in scores)
    minutes = sum(s.duration for s in scores) / 60.0
    ns = [s for s in scores if s.scenario == no_slip_scenario]
    ns_min = sum(s.duration for s in ns) / 60.0
    per_scen: dict[str, dict] = {}
    for name in sorted({s.scenario for s in scores}):
        sub = [s for s in scores if s.scenario == name]
        m = sum(s.duration for s in sub) / 60.0
        ev = sum(s.events for s in sub)
        per_scen[name] = {
            "trials": len(sub),
            "events": ev,
            "recall": (sum(s.detected for s in sub) / ev) if ev else None,
            "onset_delay_ms": _stats([d for s in sub for d in s.onset_delays]),
            "offset_delay_ms": _stats([d for s in sub for d in s.offset_delays]),
            "false_alarms": sum(s.false_alarms for s in sub),
            "false_alarms_per_min": (sum(s.false_alarms for s in sub) / m) if m > 0 else None,
            **_flag_on_figures(sub),
        }
    return {
        "detector": detector,
        "trials": len(scores),
        "events": events,
        "detected": detected,
        "recall": (detected / events) if events else None,
        "onset_delay_ms": _stats(on),
        "offset_delay_ms": _stats(off),
        "false_alarms": fa,
        # The target is stated on the no-slip manipulation scenario; without it, all trials.
        "false_alarms_per_min": (sum(s.false_alarms for s in ns) / ns_min)
        if ns_min > 0
        else ((fa / minutes) if minutes > 0 else None),
        "false_alarms_per_min_scope": no_slip_scenario if ns_min > 0 else "all",
        "false_alarms_per_min_all": (fa / minutes) if minutes > 0 else None,
        # Over the trials without any slip event (generated trials: the no-slip draws).
        **_no_slip_trials_figures(scores),
        "scored_minutes": minutes,
        "no_slip_minutes": ns_min,
        # A flag stuck on matches every event and is one false alarm at most: the time it
        # is on without slip, and the trials it is stuck in, show it.
        **_flag_on_figures(scores),
        "per_scenario": per_scen,
    }
