"""Run the streaming detectors over labelled trials and score them (DESIGN.md metrics).

Everything here goes through the same one-frame-at-a-time ``step`` the node uses.
ROS-free.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Sequence
from dataclasses import asdict
from pathlib import Path

import numpy as np
from tqdm import tqdm

from rsc_sensing.pze_features import FeatureConfig
from rsc_slip_detector.baseline import BaselineParams, BaselineSlipDetector, default_baseline_path, load_baseline
from rsc_slip_detector.detector import DecisionConfig, SlipDecision, StreamingDetector
from rsc_slip_detector.factors import against_targets, per_event_travel, per_factor, summary
from rsc_slip_detector.gru import GruSlipDetector, default_model_path
from rsc_slip_detector.metrics import aggregate, score_trial
from rsc_slip_detector.train import (
    decision_grid,
    no_slip_false_alarms_per_min,
    pick_setting,
    score_sets,
    setting_summary,
)
from rsc_slip_detector.trials import FrameSet


def make_detector(
    kind: str,
    model_path: str | Path | None = None,
    baseline_path: str | Path | None = None,
    feature_config: FeatureConfig | None = None,
) -> StreamingDetector:
    """The GRU from a model file, or the baseline from its tuned file (or defaults)."""
    if kind == "gru":
        return GruSlipDetector.load(model_path or default_model_path())
    if kind == "baseline":
        path = Path(baseline_path) if baseline_path else default_baseline_path()
        if baseline_path or path.is_file():
            params, dec = load_baseline(path)
        else:
            params, dec = BaselineParams(), DecisionConfig()
        return BaselineSlipDetector(feature_config or FeatureConfig(), params, dec)
    raise ValueError(f"detector must be 'gru' or 'baseline', got {kind!r}")


def run_detector(det: StreamingDetector, fs: FrameSet) -> list[SlipDecision]:
    """Decisions of ``det`` over one trial, from a fresh state."""
    det.reset()
    loads = fs.pad_loads()
    return [det.step(f, fs.effort[k], None, loads[k]) for k, f in enumerate(fs.frames)]


def evaluate(
    det: StreamingDetector, sets: Sequence[FrameSet], progress: bool = False, with_operating_points: bool = False
) -> tuple[dict, list[list[SlipDecision]]]:
    """Report of ``det`` over ``sets`` (aggregate of :func:`metrics.score_trial`), with its
    :func:`factors.summary` against the targets and, for generated trials, per factor; with
    ``with_operating_points``, :func:`operating_points` too."""
    scores, all_dec = [], []
    for fs in tqdm(sets, desc=f"evaluate {det.name}", unit="trial", disable=not progress):
        dec = run_detector(det, fs)
        all_dec.append(dec)
        tr = fs.trial
        flags = np.array([d.slip for d in dec], bool)
        prob = np.array([d.probability for d in dec], float).reshape(len(dec), len(det.channel_names))
        scores.append(score_trial(fs.stamp, flags, tr.truth_t, tr.truth_slip, tr.scenario, t_start=tr.score_start,
                                  pad_probability=prob, on_threshold=det.decision_config.on_threshold,
                                  pad_names=det.channel_names, pad_truth=tr.slip_speed, pad_truth_t=tr.truth_t,
                                  truth_speed=np.asarray(tr.slip_speed).max(axis=1)))
    rep = aggregate(scores, det.name)
    rep["summary"] = summary(scores, det.name)
    rep["summary"]["targets"] = against_targets(rep["summary"])
    rep["per_event_travel"] = per_event_travel(scores)
    factors = [fs.trial.info.get("factors") for fs in sets]
    if sets and all(factors):
        rep["per_factor"] = per_factor(scores, factors, det.name)
    if with_operating_points:
        rep["operating_points"] = operating_points(all_dec, sets, det.name)
    ct = np.array([d.compute_time_ms for dd in all_dec for d in dd])
    rep["compute_ms_per_frame"] = {"median": float(np.median(ct)), "p99": float(np.percentile(ct, 99))} if ct.size else {}
    return rep, all_dec


#: [false alarms / min of no-slip trials] the caps of :func:`operating_points`.
FA_CAPS = (1.0, 5.0, 20.0)


def operating_points(decisions: Sequence[Sequence[SlipDecision]], sets: Sequence[FrameSet], name: str,
                     caps: Sequence[float] = FA_CAPS, warmup_frames: int = 3) -> dict:
    """What a detector's probabilities could give at equal false alarms: for each cap, the
    hysteresis setting of :func:`train.decision_grid` with the best recall among those at or
    under ``cap`` false alarms per minute of no-slip trials, chosen **on these trials** (an
    oracle: it compares models at a matched false-alarm rate, which a comparison at each
    model's own tuned threshold does not; it is not a tuning), with its onset delays and
    flag-on time without slip. The decisions' grasp probability (max over the gated pads) is
    re-decided, so the node's own settings do not enter."""
    p = _grasp_probabilities(decisions)
    rows = []
    for dec in decision_grid(warmup_frames):
        rep = score_sets(p, sets, dec, name)
        rows.append((no_slip_false_alarms_per_min(rep), rep, dec))
    out = {}
    for cap in caps:
        ok = [r for r in rows if r[0] <= cap]
        if not ok:
            out[f"{cap:g}"] = None
            continue
        _fa, rep, dec = max(ok, key=lambda r: (round(r[1]["recall"] or 0.0, 4), -(r[1]["onset_delay_ms"]["p95"] or 1e9)))
        out[f"{cap:g}"] = _point(rep, dec)
    return out


def _grasp_probabilities(decisions: Sequence[Sequence[SlipDecision]]) -> list[np.ndarray]:
    return [np.array([d.probability.max() for d in dd], float) for dd in decisions]


def _point(rep: dict, dec: DecisionConfig) -> dict:
    return {"recall": rep["recall"], "onset_median_ms": rep["onset_delay_ms"]["median"],
            "onset_p95_ms": rep["onset_delay_ms"]["p95"], "false_alarms_per_min_no_slip": no_slip_false_alarms_per_min(rep),
            "no_slip_minutes": rep["no_slip_trials_minutes"],
            "false_alarms_per_min_no_slip_upper95": rep["false_alarms_per_min_no_slip_trials_upper95"],
            "flag_on_no_slip_fraction": rep["flag_on_no_slip_fraction"], "decision": asdict(dec)}


def at_decision(decisions: Sequence[Sequence[SlipDecision]], sets: Sequence[FrameSet], name: str,
                decision: DecisionConfig) -> dict:
    """The figures of :func:`operating_points` at one given hysteresis ``decision`` (the
    decisions' grasp probabilities re-decided): what another setting of the same model gives
    on these trials, e.g. the tuning rule's when the shipped decision is fixed by the plan."""
    return _point(score_sets(_grasp_probabilities(decisions), sets, decision, name), decision)


def baseline_probabilities(feature_config: FeatureConfig, params: BaselineParams, sets: Sequence[FrameSet]) -> list:
    """Grasp probability sequences of the baseline (adaptive floor follows its own output)."""
    out = []
    det = BaselineSlipDetector(feature_config, params)
    for fs in sets:
        det.reset()
        p = []
        loads = fs.pad_loads()
        for k, f in enumerate(fs.frames):
            p.append(float(det.step(f, fs.effort[k], None, loads[k]).probability.max()))
        out.append(np.array(p))
    return out


def tune_baseline(
    feature_config: FeatureConfig, sets: Sequence[FrameSet], warmup_frames: int = 3, progress: bool = False
) -> tuple[BaselineParams, DecisionConfig, list[dict]]:
    """Grid over the baseline's z threshold, floor time constant and load normalization, and its hysteresis.

    Same rule as the GRU's tuning: recall >= 99 % and <= 1 false alarm per minute on the
    validation trials, then the smallest onset p95 + offset median.
    """
    results = []
    # Load normalization off or on (energy per squared newton above 0.5 N).
    grid = list(itertools.product((3.0, 4.0, 5.0, 6.0, 8.0), (0.3, 1.0), (0.0, 0.5)))
    for z, tau, load_ref in tqdm(grid, desc="tune baseline", unit="setting", disable=not progress):
        params = BaselineParams(z_threshold=z, floor_time_constant=tau, load_reference=load_ref)
        p = baseline_probabilities(feature_config, params, sets)
        for on, off, n_on, n_off in itertools.product((0.5, 0.7, 0.9), (0.3, 0.5), (1, 2, 3), (1, 2, 4)):
            if off > on:
                continue
            dec = DecisionConfig(on, off, n_on, n_off, warmup_frames)
            rep = score_sets(p, sets, dec, "baseline")
            results.append({"params": params.to_dict(), "decision": asdict(dec), "report": rep})

    best = pick_setting(results)
    return BaselineParams(**best["params"]), DecisionConfig(**best["decision"]), [setting_summary(g) for g in results]


def detection_timeline(fs: FrameSet, decisions: Sequence[SlipDecision]) -> dict[str, np.ndarray]:
    """Arrays for plots: stamp, grasp probability, flag, truth at frames."""
    return {
        "stamp": fs.stamp,
        "p": np.array([d.probability.max() for d in decisions]),
        "slip": np.array([d.slip for d in decisions]),
        "truth": fs.labels.any(axis=1),
    }


DetectorFactory = Callable[[], StreamingDetector]
