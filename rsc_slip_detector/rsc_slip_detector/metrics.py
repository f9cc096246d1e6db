"""Detection metrics of DESIGN.md, all in sensor time.

- Truth events: maximal intervals where some pad slips faster than 1 mm/s; two intervals
  closer than ``merge_gap`` (50 ms) are one event (stick-slip chatter). Onset: first
  instant of the event; offset: its last instant.
- Detections: maximal runs of published ``slip=true``; a run starts at the stamp of its
  first true decision and ends at the stamp of the first false decision after it.
- A detection matches an event when it overlaps [onset - 50 ms, offset + 50 ms].
  Recall: fraction of events with a matching detection. Onset delay: start of the first
  matching detection - onset. Offset delay: end of the last matching detection - offset.
- False alarm: a detection that matches no event (no truth slip within 50 ms of it).
  Rate per minute of scored sensor time.
- Scoring starts at ``t_start`` (simulated trials: 0.2 s, after the fingers have closed
  on the object held by the fixture; the contacts' making is a > 1 mm/s relative motion
  but not a slip of the grasp). Events starting earlier and detections that start
  earlier are not scored. An event still running at the end of the recording has no
  offset delay.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

TOLERANCE = 0.050  # [s]
MERGE_GAP = 0.050  # [s]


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


def score_trial(
    decision_t: np.ndarray,
    decision_slip: np.ndarray,
    truth_t: np.ndarray,
    truth_slipping: np.ndarray,
    scenario: str = "",
    tolerance: float = TOLERANCE,
    t_start: float = 0.0,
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
    """
    dec_t = np.asarray(decision_t, dtype=float)
    det = [d for d in intervals(dec_t, decision_slip) if d[0] >= t_start]
    ev = truth_events(truth_t, truth_slipping)
    t_end = float(np.asarray(truth_t)[-1]) if len(truth_t) else 0.0
    # Score only truth inside the decision time span (a replay can start late).
    if dec_t.size:
        t_end = min(t_end, float(dec_t[-1]))
        ev = [e for e in ev if e[0] >= max(dec_t[0], t_start) and e[0] <= dec_t[-1]]
    span = float(dec_t[-1] - max(dec_t[0], t_start)) if dec_t.size > 1 else 0.0
    s = TrialScore(events=len(ev), duration=max(span, 0.0), scenario=scenario)
    matched = [False] * len(det)
    for on, off in ev:
        hits = [j for j, (a, b) in enumerate(det) if a <= off + tolerance and b >= on - tolerance]
        if not hits:
            continue
        s.detected += 1
        for j in hits:
            matched[j] = True
        s.onset_delays.append(det[hits[0]][0] - on)
        if off < t_end - 1e-3:  # the event ended inside the recording
            s.offset_delays.append(det[hits[-1]][1] - off)
    s.false_alarms = matched.count(False)
    return s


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


def aggregate(scores: Iterable[TrialScore], detector: str, no_slip_scenario: str = "manipulation_no_slip") -> dict:
    """Report of the issue: onset/offset delay stats [ms], recall, false alarms per minute."""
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
        "scored_minutes": minutes,
        "no_slip_minutes": ns_min,
        "per_scenario": per_scen,
    }
