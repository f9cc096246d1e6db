"""``rsc experiment generated``: the closed loop on trials drawn by the detector's generator.

The shipped online scenarios are three grasps that the detector was tuned on. Here each
trial is a draw of :mod:`rsc_experiments.generator` (grasp family, surface, noise and
hum, grip level, load profile, knocks, flicks, grip jumps), written out as a resolved
scenario file and run through the whole graph (every node its own process, lockstep), so
the closed-loop failure modes of a detector that does not generalize show (the draw's
emulated reactive grip is left out: the controller reacts): alpha driven to
its limit without a slip, an object squeezed far beyond its nominal grip
(``over_squeeze``), a slip not stopped. Per trial: the closed-loop metrics of
:mod:`rsc_experiments.metrics` and the draw's factors. ROS-free here; the trials run processes.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rsc_experiments.experiment import TrialResult, run_trial_graph, summarize_config

#: The metrics reported per trial (besides the draw's factors).
TRIAL_KEYS = ("travel_mm", "arrested", "failure_reason", "over_squeeze", "nominal_grip_N", "peak_normal_force_N",
              "alpha_at_limit_without_slip", "false_alarms", "onset_delay_ms", "reaction_latency_ms", "reslip_events",
              "travel_after_arrest_mm")


def scenario_file(split: str, seed: int, folder: Path) -> tuple[Path, Any]:
    """The draw ``(seed, split)`` as a resolved scenario YAML in ``folder``; (path, draw)."""
    from rsc_experiments.generator import draw
    from rsc_sim_bridge.scenarios import load_scenario

    d = draw(seed, split)
    # The emulated reactive grip stands in for a controller when the detector is trained;
    # here the controller itself reacts.
    overrides = {k: v for k, v in d.overrides.items() if k != "grasp.reflex"}
    sc = load_scenario(d.scenario, d.sim_seed, {**overrides, "duration": d.duration})
    data = json.loads(json.dumps(sc.data))  # tuples to lists: plain YAML
    data["name"] = f"gen_{split}_{seed}_{d.family}"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{data['name']}.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path, d


def run_generated(split: str, seeds: list[int], work_dir: Path, config: str = "integrated",
                  progress: bool = True, overrides: list[str] | None = None) -> tuple[dict[str, Any], list[TrialResult]]:
    """Closed-loop trials of the draws ``seeds`` of ``split``; JSON-ready summary and the results."""
    from tqdm import tqdm

    results: list[TrialResult] = []
    rows = []
    for seed in tqdm(seeds, desc=f"generated {split} ({config})", unit="trial", disable=not progress):
        path, d = scenario_file(split, seed, work_dir / "scenarios")
        r = run_trial_graph(str(path), d.sim_seed, config, work_dir / f"{split}_{seed}", overrides=overrides)
        results.append(r)
        factors = {k: v for k, v in d.factors.items() if not k.startswith("reflex")}
        rows.append({"seed": seed, "family": d.family, "expect_slip": d.expect_slip,
                     **{k: r.metrics.get(k) for k in TRIAL_KEYS}, "factors": factors})
    no_slip = [row for row in rows if not row["expect_slip"]]
    summary = {
        "experiment": f"generated {split}",
        "mode": "graph: one process per node, lockstep simulation",
        "config": config,
        "seeds": seeds,
        "summary": summarize_config(results),
        "alpha_at_limit_without_slip_trials": sum(bool(row["alpha_at_limit_without_slip"]) for row in rows),
        "failures": {row["seed"]: row["failure_reason"] for row in rows if row["failure_reason"]},
        "no_slip_trials": len(no_slip),
        "no_slip_over_squeeze_max": max((row["over_squeeze"] for row in no_slip
                                         if row["over_squeeze"] is not None and np.isfinite(row["over_squeeze"])),
                                        default=None),
        "trials": rows,
    }
    return summary, results
