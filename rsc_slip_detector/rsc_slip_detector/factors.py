"""Detection scores per factor of the trial generator, and the targets they are held to.

Every generated trial carries the value of each factor it was drawn with
(``trial.info["factors"]``, :mod:`rsc_experiments.generator`). :func:`per_factor` groups
the trials by each factor (categories as they are; numbers in tertiles of the values
present) and scores every group with the same definitions as the whole set
(:mod:`rsc_slip_detector.metrics`), so a weakness on one condition (a creeping load, a
noisy amplifier, a light grip) is not averaged away. :func:`summary` is the compact row
of one group; :func:`against_targets` says which targets of issue 12 a row meets. ROS-free.
"""

from __future__ import annotations

import itertools
from collections.abc import Sequence

import numpy as np

from rsc_slip_detector.metrics import TrialScore, aggregate

#: The targets of issue 12 (held-out families): recall, onset median / p95 [ms], false
#: alarms per minute of no-slip trials, share of no-slip time with the flag on.
TARGETS = {"recall": 0.97, "onset_median_ms": 8.0, "onset_p95_ms": 20.0, "false_alarms_per_min_no_slip": 1.0,
           "flag_on_no_slip_fraction": 0.005}


def summary(scores: Sequence[TrialScore], name: str = "") -> dict:
    """Headline figures of a group of trials.

    ``false_alarms_per_min_no_slip`` counts the false alarms of the trials without any slip
    event over their scored minutes (the no-slip manipulation figure of the targets), with
    those minutes and the rate's exact 95 % upper bound beside it;
    ``stuck_trials`` the trials whose flag was stuck on from the scoring start.
    """
    rep = aggregate(scores, name)
    return {
        "trials": rep["trials"],
        "no_slip_trials": rep["no_slip_trials"],
        "events": rep["events"],
        "recall": rep["recall"],
        "onset_median_ms": rep["onset_delay_ms"]["median"],
        "onset_p95_ms": rep["onset_delay_ms"]["p95"],
        "false_alarms": rep["false_alarms"],
        "false_alarms_per_min_no_slip": rep["false_alarms_per_min_no_slip_trials"],
        "no_slip_minutes": rep["no_slip_trials_minutes"],  # the time behind the rate, and its 95 % upper bound
        "false_alarms_per_min_no_slip_upper95": rep["false_alarms_per_min_no_slip_trials_upper95"],
        "false_alarms_per_min_all": rep["false_alarms_per_min_all"],
        "flag_on_no_slip_fraction": rep.get("flag_on_no_slip_fraction"),
        "stuck_trials": rep.get("stuck_trials", 0),
    }


def against_targets(row: dict) -> dict[str, bool | None]:
    """For each target: met (True), missed (False) or not measurable in this group (None)."""
    out: dict[str, bool | None] = {}
    for key, bound in TARGETS.items():
        v = row.get(key)
        if v is None:
            out[key] = None
        else:
            out[key] = bool(v >= bound) if key == "recall" else bool(v <= bound)
    return out


#: Numeric factors with at most this many distinct values are grouped per value (counts
#: such as knocks 0-3: tertiles of a factor that is 0 in most trials put every trial in one
#: group, and the report said nothing about knocks).
MAX_VALUE_GROUPS = 5


def _groups(values: list) -> list[tuple[str, list[int]]]:
    """(label, trial indices) per category, per value of a numeric factor with few values,
    else per tertile of the numeric values."""
    idx = [k for k, v in enumerate(values) if v is not None]
    if not idx:
        return []
    if all(isinstance(values[k], (bool, str)) for k in idx):
        labels = sorted({str(values[k]) for k in idx})
        return [(lab, [k for k in idx if str(values[k]) == lab]) for lab in labels]
    x = np.array([float(values[k]) for k in idx])
    if np.unique(x).size <= MAX_VALUE_GROUPS:
        return [(f"{u:g}", [k for k in idx if float(values[k]) == u]) for u in np.unique(x)]
    edges = np.quantile(x, [0.0, 1 / 3, 2 / 3, 1.0])
    out = []
    for j in range(3):
        lo, hi = edges[j], edges[j + 1]
        members = [k for k in idx if lo <= float(values[k]) <= hi and (j == 2 or float(values[k]) < hi)]
        if members:
            out.append((f"{lo:.3g}..{hi:.3g}", members))
    return out


#: [mm] edges of the event-travel bins of :func:`per_event_travel`.
TRAVEL_BINS_MM = (0.0, 0.01, 0.05, 0.2, 1.0, float("inf"))


def per_event_travel(scores: Sequence[TrialScore]) -> dict[str, dict]:
    """{travel bin: events, recall, onset median / p95 [ms]} over the events of ``scores``
    that carry their travel (scored with ``truth_speed``): how far the object moved
    during an event, so the misses can be told apart (a 5 um creep that lasts 3 ms, or a
    millimetre slip)."""
    travel = np.array([x * 1e3 for s in scores for x in s.event_travel])
    delay = np.array([np.nan if d is None else d * 1e3 for s in scores for d in s.event_onset_delay])
    hit = ~np.isnan(delay)
    out: dict[str, dict] = {}
    for lo, hi in itertools.pairwise(TRAVEL_BINS_MM):
        m = (travel >= lo) & (travel < hi)
        if not m.any():
            continue
        d = delay[m & hit]
        label = f">= {lo:g} mm" if hi == float("inf") else f"{lo:g}-{hi:g} mm"
        out[label] = {
            "events": int(m.sum()),
            "recall": float(hit[m].mean()),
            "onset_median_ms": float(np.median(d)) if d.size else None,
            "onset_p95_ms": float(np.percentile(d, 95)) if d.size else None,
        }
    return out


def per_factor(scores: Sequence[TrialScore], factors: Sequence[dict], name: str = "") -> dict[str, dict[str, dict]]:
    """{factor: {group label: summary row + "targets"}} over trials with their factor dicts."""
    if len(scores) != len(factors):
        raise ValueError(f"{len(scores)} scores for {len(factors)} factor sets")
    keys = sorted({k for f in factors for k in f})
    out: dict[str, dict[str, dict]] = {}
    for key in keys:
        rows = {}
        for label, members in _groups([f.get(key) for f in factors]):
            row = summary([scores[k] for k in members], name)
            row["targets"] = against_targets(row)
            rows[label] = row
        if rows:
            out[key] = rows
    return out
