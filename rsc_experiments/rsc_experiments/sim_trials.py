"""Labelled trials from the rsc_sim_bridge simulator (ROS-free).

Each trial runs a shipped scenario with its own seeded randomization (loads and their
timing, grip forces, geometry of the scenario's ``random:`` section) plus, drawn from the
same seed, domain randomization of this module: object friction (x0.85-1.15) and the PzE
model's texture, stick-slip, incipient-slip, impact, motion, actuation, hum and noise
gains (x0.5-2 on log scale), and in 70 % of the trials an emulated reactive grip
(``grasp.reflex``: squeezes after the true slip and on spontaneous triggers, the torque
signature of the closed loop). Labels come from the simulator's per-pad true slip speed.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import numpy as np

from rsc_slip_detector.metrics import SCORE_START
from rsc_slip_detector.trials import Trial

# PzE model gains randomized per trial (PzeParams field -> (low, high) factor, log-uniform).
_PZE_GAINS = {
    "amp_noise": (0.5, 2.0),
    "texture_gain": (0.5, 2.0),
    "stickslip_gain": (0.5, 2.0),
    "incipient_gain": (0.5, 2.0),
    "impact_gain": (0.5, 2.0),
    "motion_noise_gain": (0.5, 2.0),
    "actuation_noise": (0.5, 2.0),
    "hum_amplitude": (0.5, 3.0),
    "bench_pwm_gain": (0.5, 2.0),
}


_REFLEX_PROBABILITY = 0.7
# ReflexParams field -> uniform range (the graph's alpha_rate 200 N/s is ~15 /s on a
# 9-13 N grip; its detection delay 3-20 ms; alpha decays after a 0.2 s hold).
_REFLEX_RANGES = {
    "delay": (0.003, 0.02),
    "rate": (3.0, 30.0),
    "limit": (0.3, 2.5),
    "hold": (0.05, 0.4),
    "decay": (0.5, 5.0),
    "false_rate": (0.0, 3.0),
}


def domain_overrides(scenario: str, seed: int) -> dict:
    """Scenario overrides of the domain randomization for ``seed`` (deterministic)."""
    from rsc_sim_bridge.pze import PzeParams
    from rsc_sim_bridge.scenarios import load_scenario

    rng = np.random.default_rng([seed, 0x5A1B])
    base = load_scenario(scenario, seed)
    friction = float(base.data.get("object", {}).get("friction", 0.5))
    defaults = PzeParams()
    pze = dict(base.data.get("pze", {}))
    out = {"object.friction": friction * float(rng.uniform(0.85, 1.15))}
    for name, (lo, hi) in _PZE_GAINS.items():
        value = float(pze.get(name, getattr(defaults, name)))
        out[f"pze.{name}"] = value * float(np.exp(rng.uniform(np.log(lo), np.log(hi))))
    # The closed loop's torque signature: in most trials a reactive grip squeezes after
    # the true slip (and on spontaneous false triggers), as RSC does, so the detector
    # learns that a grip increase is not a slip (drawn after the PzE gains: the trials
    # without it are unchanged).
    if rng.random() < _REFLEX_PROBABILITY:
        out["grasp.reflex"] = {name: float(rng.uniform(lo, hi)) for name, (lo, hi) in _REFLEX_RANGES.items()}
    return out


def sim_trial(scenario: str, seed: int, duration: float | None = None, randomize: bool = True) -> Trial:
    """Run one simulator trial (upstream torques only, no RSC) and label it."""
    from rsc_sim_bridge.sim import run_trial

    overrides = domain_overrides(scenario, seed) if randomize else None
    rec = run_trial(scenario, seed=seed, duration=duration, overrides=overrides)
    return trial_from_record(rec, overrides)


def generated_trial(split: str, seed: int, change: Callable[[dict], dict] | None = None) -> Trial:
    """A whole trial drawn by :func:`rsc_experiments.generator.draw` for ``split``, simulated
    (upstream torques only) and labelled; its drawn factors are in ``info["factors"]``.
    ``change`` maps the draw's scenario overrides to those simulated (``rsc eval stress``)."""
    from rsc_experiments.generator import draw, run

    d = draw(seed, split)
    if change is not None:
        d = dataclasses.replace(d, overrides=change(d.overrides))
    rec = run(d)
    trial = trial_from_record(rec, d.overrides)
    trial.scenario = f"gen:{d.family}"  # not a shipped scenario's name: its truth is its own
    trial.info["factors"] = dict(d.factors)
    return trial


def trial_from_record(rec, overrides: dict | None = None) -> Trial:
    """A :class:`Trial` from a ``rsc_sim_bridge.sim.TrialRecord``."""
    pze = np.asarray(rec.pze)
    pze_t = np.asarray(rec.pze_t)
    rate = 1.0 / float(pze_t[1] - pze_t[0]) if len(pze_t) > 1 else 10_000.0
    rate = float(np.round(rate, 6))
    return Trial(
        pze=pze,
        pze_t0=float(pze_t[0]),
        sample_rate=rate,
        effort_t=np.asarray(rec.t, dtype=float),
        effort=np.asarray(rec.effort, dtype=float),
        truth_t=np.asarray(rec.t, dtype=float),
        slip_speed=np.asarray(rec.pad_slip_speed, dtype=float),
        scenario=str(rec.scenario),
        seed=int(rec.seed),
        first_sample_index=round(float(pze_t[0]) * rate),
        score_start=SCORE_START,
        info={"variables": dict(getattr(rec, "variables", {}) or {}), "overrides": overrides or {}},
        pzr_t=np.asarray(rec.pzr_t, dtype=float),
        pzr=np.asarray(rec.pzr, dtype=np.float32).reshape(len(rec.pzr_t), np.asarray(rec.pzr).shape[1], -1),
    )
