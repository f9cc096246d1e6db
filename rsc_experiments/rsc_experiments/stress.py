"""``rsc eval stress``: the detector on held-out draws under sensor conditions outside the training.

The generator's held-out ranges (``rsc eval detector --split ood``) stop where the training
ranges stop plus a margin. A lab's sensors go further: taxels drift, amplifiers get noisier,
mains hum couples in, a gain is set wrong, an amplifier clips. This battery takes held-out
draws of one split and simulates each again under every condition of :data:`CONDITIONS`. A
condition is set on top of the draw's own factors, and the draws are the same for every
condition. It scores each condition as ``rsc eval detector`` does (sensor time, the
streaming detector) and reports it beside ``base``, the same draws as drawn.

The conditions, and why a lab meets each:

- ``pzr_offset_x10``: 3 kPa rms per-taxel PzR offsets (the pads are calibrated to 0.3, the
  training draws 0.3-2): temperature, creep of the elastomer, a pad recalibrated long ago.
- ``pzr_noise_x5``: 1.5 kPa rms PzR read noise (0.3; the training draws up to 0.9): a longer
  cable, a noisy supply.
- ``pzr_gain_x6``: 30 % rms per-taxel PzR gain mismatch (5 %; the training draws 3-15 %).
- ``pzr_lag_x6``: a 30 ms PzR response (5 ms; the training draws 3-15): a softer skin.
- ``amp_noise_x10``: ten times the drawn PzE amplifier noise (at least x5 of the default,
  beyond the training's x4).
- ``hum_x20``: twenty times the drawn mains hum, at 60 Hz (at least x10, beyond the
  training's x5).
- ``pze_clip_50mV``: the PzE amplifier clips at +/-50 mV (a gain set 100 times too high).
- ``weak_signal_x0.25`` / ``strong_signal_x4``: the slip signatures (texture, stick-slip,
  incipient; and impacts for the strong one) a quarter / four times as strong: other
  surfaces and skins.
"""

from __future__ import annotations

import argparse
import dataclasses
import time
from concurrent.futures import ProcessPoolExecutor
from typing import Any

#: Condition name -> scenario overrides set on each draw. A value ``("x", k)`` multiplies the
#: draw's own value (or the simulator's default) by ``k``.
CONDITIONS: dict[str, dict[str, Any]] = {
    "base": {},
    "pzr_offset_x10": {"pzr.offset_spread": 3.0},
    "pzr_noise_x5": {"pzr.noise": 1.5},
    "pzr_gain_x6": {"pzr.gain_spread": 0.3},
    "pzr_lag_x6": {"pzr.lag": 0.03},
    "amp_noise_x10": {"pze.amp_noise": ("x", 10.0)},
    "hum_x20": {"pze.hum_amplitude": ("x", 20.0), "pze.hum_freq": 60.0},
    "pze_clip_50mV": {"pze.full_scale": 0.05},
    "weak_signal_x0.25": {"pze.texture_gain": ("x", 0.25), "pze.stickslip_gain": ("x", 0.25),
                          "pze.incipient_gain": ("x", 0.25)},
    "strong_signal_x4": {"pze.texture_gain": ("x", 4.0), "pze.stickslip_gain": ("x", 4.0),
                         "pze.incipient_gain": ("x", 4.0), "pze.impact_gain": ("x", 4.0)},
}

#: What each condition's report keeps (``rsc_slip_detector.evaluation.evaluate``'s keys).
_KEYS = ("trials", "events", "detected", "recall", "no_slip_trials", "no_slip_trials_minutes",
         "no_slip_trials_false_alarms", "false_alarms_per_min_no_slip_trials", "false_alarms",
         "flag_on_no_slip_fraction", "stuck_trials")


def overrides(draw_overrides: dict[str, Any], condition: str) -> dict[str, Any]:
    """A draw's scenario overrides with ``condition`` set on top."""
    from rsc_sim_bridge.pze import PzeParams
    from rsc_sim_bridge.pzr import PzrParams

    defaults = {"pze": dataclasses.asdict(PzeParams()), "pzr": dataclasses.asdict(PzrParams())}
    out = dict(draw_overrides)
    for key, value in CONDITIONS[condition].items():
        if isinstance(value, tuple):
            group, name = key.split(".", 1)
            value = float(out.get(key, defaults[group][name])) * value[1]
        out[key] = value
    return out


def stress_trial(job: tuple[int, str, str, Any]) -> list[Any]:
    """The frame sets of draw ``seed`` of ``split`` under ``condition``, one per feature
    configuration of ``configs`` (one simulation; one worker's job)."""
    from rsc_experiments.sim_trials import generated_trial
    from rsc_slip_detector.trials import frame_dataset

    seed, split, condition, configs = job
    trial = generated_trial(split, seed, lambda drawn: overrides(drawn, condition))
    trial.info["condition"] = condition
    return [frame_dataset(trial, c) for c in configs]


def level_flagged(detector: Any, fs: Any) -> bool | None:
    """Whether the noise-level check of ``detector``'s model (its training ranges,
    :mod:`rsc_slip_detector.input_range`) reports a pad at any time of a trial (None: the
    model holds no ranges), as the slip_detector node runs it."""
    from rsc_slip_detector.input_range import FloorMonitor, FloorRanges

    ranges = (getattr(detector, "metadata", None) or {}).get("input_ranges", {}).get("noise_level")
    if ranges is None:
        return None
    mon = FloorMonitor(FloorRanges.from_dict(ranges), detector.feature_config.hop_s)
    for frame in fs.log_energy:
        mon.update(frame)
        if mon.outside:
            return True
    return False


def _rows(detector: Any, names: list[str], sets: list[Any], draws: int) -> dict[str, Any]:
    from rsc_slip_detector.evaluation import evaluate

    rows: dict[str, Any] = {}
    for i, c in enumerate(names):
        group = sets[i * draws:(i + 1) * draws]
        rep, _ = evaluate(detector, group, progress=False)
        row = {k: rep.get(k) for k in _KEYS}
        flags = [level_flagged(detector, fs) for fs in group]
        # Trials in which the noise-level check reported a pad outside the training (None: no ranges).
        row["level_check_trials"] = None if None in flags else sum(flags)
        row["onset_median_ms"] = rep["onset_delay_ms"]["median"]
        row["onset_p95_ms"] = rep["onset_delay_ms"]["p95"]
        row["overrides"] = {k: list(v) if isinstance(v, tuple) else v for k, v in CONDITIONS[c].items()}
        rows[c] = row
    return rows


def run_battery(detector: Any, draws: int, split: str = "test", seed: int = 0,
                conditions: list[str] | None = None, workers: int = 2,
                compare: dict[str, Any] | None = None) -> dict[str, Any]:
    """Simulate and score every condition; the report (JSON-ready). ``compare`` (label ->
    detector): other detectors scored on the same simulated trials (``compare`` rows)."""
    names = list(conditions or CONDITIONS)
    unknown = [c for c in names if c not in CONDITIONS]
    if unknown:
        raise ValueError(f"unknown condition(s) {unknown}; known: {list(CONDITIONS)}")
    if draws < 1:
        raise ValueError(f"--draws must be >= 1, got {draws}")
    from rsc_experiments.dataset import HELD_OUT_SPLITS, SPLIT_OFFSET

    if split not in HELD_OUT_SPLITS:
        raise ValueError(f"--split must be one of {list(HELD_OUT_SPLITS)}, got {split!r}")
    dets = {"": detector, **(compare or {})}
    configs = list(dict.fromkeys(d.feature_config for d in dets.values()))  # each featurized once
    seeds = [seed + SPLIT_OFFSET[split] + k for k in range(draws)]  # rsc eval detector's held-out draws
    jobs = [(s, split, c, tuple(configs)) for c in names for s in seeds]
    t0 = time.perf_counter()
    if workers <= 1:
        sets = [stress_trial(j) for j in jobs]
    else:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            sets = list(pool.map(stress_trial, jobs))
    sim_s = time.perf_counter() - t0
    rows = {label: _rows(d, names, [s[configs.index(d.feature_config)] for s in sets], draws)
            for label, d in dets.items()}
    rep = {"clock": "sensor time", "split": split, "seeds": seeds, "conditions": rows.pop(""),
           "simulated_s": round(sim_s, 1)}
    if compare:
        rep["compare"] = rows
    return rep


def main(argv: list[str]) -> int:
    """The detector on held-out draws under sensor conditions beyond the training (JSON report)."""
    from rsc_common.errors import report
    from rsc_slip_detector.cli import write_json
    from rsc_slip_detector.evaluation import make_detector

    ap = argparse.ArgumentParser(prog="rsc eval stress", description=main.__doc__)
    ap.add_argument("--draws", type=int, default=16, help="held-out draws per condition (default 16)")
    ap.add_argument("--split", default="test", help="test (default), ood or family")
    ap.add_argument("--seed", type=int, default=0, help="base seed of the draws")
    ap.add_argument("--conditions", help=f"comma-separated subset of {','.join(CONDITIONS)}")
    ap.add_argument("--detector", choices=("gru", "baseline"), default="gru")
    ap.add_argument("--model", help="GRU model file (default: the shipped one)")
    ap.add_argument("--baseline", help="baseline JSON (default: the shipped one)")
    ap.add_argument("--compare", metavar="MODEL", help="another GRU model file scored on the same trials "
                    "(the report's compare rows), e.g. the shipped one against a candidate")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--json", help="write the report here too")
    args = ap.parse_args(argv)
    try:
        det = make_detector(args.detector, args.model, args.baseline)
        compare = {args.compare: make_detector("gru", args.compare, None)} if args.compare else None
        rep = run_battery(det, args.draws, args.split, args.seed,
                          args.conditions.split(",") if args.conditions else None, args.workers, compare)
    except ValueError as exc:
        return report("rsc eval stress", exc)
    rep["detector"] = args.detector
    write_json(args.json, rep)
    return 0
