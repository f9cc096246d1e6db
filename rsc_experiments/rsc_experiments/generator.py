"""Scenario generator: whole simulator trials drawn from a seed (ROS-free, deterministic).

:func:`draw` picks a grasp template (a *family*: object, posture, grasping fingers and
pads), the physics and sensor conditions (friction, texture, pad resonances, PzE/PzR
gains, amplifier noise, mains hum), the grip level, a load profile that slips or not
(step, ramp or slow creep across the friction capacity, or loads inside the friction
cone), no-slip confounders (finger flicks, knocks, grip jumps) and the emulated reactive
grip. The result is a :class:`Draw`: a scenario and the dotted-key overrides that
:func:`rsc_sim_bridge.sim.run_trial` accepts::

    d = draw(17, "train")
    rec = run_trial(d.scenario, d.sim_seed, d.duration, overrides=d.overrides)

Splits: ``train`` and ``val`` (and ``test``, held out by seed) draw the training
distribution; ``ood`` draws each trial with exactly one held-out condition
(:data:`HELD_OUT_FAMILIES` or one of :data:`HELD_OUT_RANGES`), every other factor from
the training distribution, and names it in ``factors["held_out"]``. The training splits
never draw a held-out family or a value in a held-out range. ``family`` draws a held-out
family with every other factor from the training distribution (the ood split's "family"
group on other seeds): a plan that trains on every pad of the hand adds these to its
training trials (``RunPlan.n_train_family``), and the ood split's family group is then no
longer out of distribution for that model. :func:`describe` says it in words.

Families are the five shipped scenarios plus the grasp templates in ``families/*.yaml``
(same schema). The load levels are set from each family's friction capacity: the sum of
``mu_pad * target_force`` over the grasping pads times a calibrated factor
(:attr:`Family.capacity`, the traction at which the first pad slips > 1 mm/s in a slow
ramp, measured in the simulator: the 3-contact and 4-contact grasps share the load
unevenly, so one pad slips before the Coulomb sum is reached).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path
from typing import Any

import numpy as np

from rsc_description.paths import shipped_path

SPLITS: tuple[str, ...] = ("train", "val", "test", "ood", "family")
_SPLIT_CODE = {"train": 0x7A11, "val": 0x7A12, "test": 0x7A13, "ood": 0x7A14, "family": 0x7A15}

_FAMILY_DIR = Path(__file__).resolve().parent / "families"


def family_dir() -> Path:
    """Folder of the grasp templates (installed share folder or source tree)."""
    return shipped_path("rsc_experiments", "families", _FAMILY_DIR.parent)


# ----------------------------------------------------------------------------- families

_CURLED = {"j1": 1.5, "j2": 0.4, "j3": 0.3}  # fingers 2 and 4 curled under the object
_CURLED_FLICK = {"j1": 1.15, "j2": 0.9, "j3": 0.9}  # top of a flick: curl in (free air)


def _curl(fingers: tuple[int, ...], pose: dict[str, float]) -> dict[str, float]:
    return {f"f{f}_{j}": v for f in fingers for j, v in pose.items()}


@dataclass(frozen=True)
class Family:
    """A grasp template.

    Attributes
    ----------
    name : str
    scenario : str
        Shipped scenario name, or a file name in :func:`family_dir`.
    capacity : float
        [1] traction at which the first grasping pad slips, over sum(mu * target_force)
        (lowest value measured over grip x0.4-1.5 and mu 0.3-1.0, slow ramp).
    flick : dict
        Joint angles [rad] of the free (non-grasping) fingers at the top of a flick;
        their rest posture is the family's ``hand.q0``. Empty: no free finger can move.
    weight : float
        Relative probability in the family draw.
    """

    name: str
    scenario: str
    capacity: float
    flick: dict[str, float] = field(default_factory=dict)
    weight: float = 1.0

    @property
    def path(self) -> str | Path:
        """What :func:`rsc_sim_bridge.sim.run_trial` accepts: the shipped name or the YAML."""
        return self.scenario if not self.scenario.endswith(".yaml") else family_dir() / self.scenario


#: Every grasp template, by name. The three shipped scenarios on the sym2 geometry
#: (2 fingers, intermediate pads, 29 mm rod) share its weight.
FAMILIES: dict[str, Family] = {
    f.name: f
    for f in (
        Family("sym2_intermediate_20N", "sym2_intermediate_20N", 1.0, _curl((2, 4), _CURLED_FLICK), 0.5),
        Family("controlled_trials", "controlled_trials", 1.0, _curl((2, 4), _CURLED_FLICK), 0.25),
        Family("manipulation_no_slip", "manipulation_no_slip", 1.0, _curl((2, 4), _CURLED_FLICK), 0.25),
        Family("distal2_2to6N", "distal2_2to6N", 0.95, _curl((2, 4), _CURLED_FLICK)),
        Family("tri_asym_10N", "tri_asym_10N", 0.72, _curl((4,), _CURLED_FLICK)),
        Family("tri_thick_intermediate", "tri_thick_intermediate.yaml", 0.72, _curl((4,), _CURLED_FLICK)),
        # The 38 mm rod's bottom is at z = 0.041: a shallower curl keeps fingers 2 and 4 clear.
        Family("sym2_wide_intermediate", "sym2_wide_intermediate.yaml", 1.0,
               _curl((2, 4), {"j1": 1.3, "j2": 0.75, "j3": 0.75})),
        Family("quad_box", "quad_box.yaml", 0.7),
        # Finger 4 straight: a flick bends it back (away from the rod) and curls its tip.
        Family("tri_proximal", "tri_proximal.yaml", 0.6, {"f4_j1": -0.3, "f4_j2": 0.6, "f4_j3": 0.6}),
    )
}

#: Families never drawn in train/val/test; the ood split draws them.
HELD_OUT_FAMILIES: tuple[str, ...] = ("tri_proximal",)
TRAIN_FAMILIES: tuple[str, ...] = tuple(n for n in FAMILIES if n not in HELD_OUT_FAMILIES)

# ----------------------------------------------------------------------------- factor ranges

#: Training ranges of the continuous factors (factor name -> (low, high), factor units).
TRAIN_RANGES: dict[str, tuple[float, float]] = {
    "friction": (0.25, 1.0),  # [1] object Coulomb coefficient
    "pad_friction": (0.85, 1.15),  # [1] per grasping pad factor
    "texture_wavelength_mm": (0.1, 0.8),  # [mm] per-pad texture wavelength range
    "resonance_hz": (500.0, 2500.0),  # [Hz] per-pad first mode range
    "pze_gain": (0.5, 2.0),  # [x default] texture, stick-slip, incipient, impact gains (log-uniform)
    "nuisance_gain": (0.5, 2.0),  # [x default] motion noise, actuation noise, bench PWM
    "pzr_noise": (0.5, 3.0),  # [x default 0.3 kPa] PzR read noise (log-uniform)
    "pzr_offset_kpa": (0.3, 2.0),  # [kPa] rms per-taxel PzR offset (log-uniform; calibrated pads: 0.3)
    "pzr_gain_spread": (0.03, 0.15),  # [1] rms per-taxel PzR gain mismatch (log-uniform)
    "pzr_lag_ms": (3.0, 15.0),  # [ms] PzR response time constant (log-uniform)
    "amp_noise": (0.5, 4.0),  # [x default 1.5 mV] amplifier noise (log-uniform)
    "hum_amplitude": (0.5, 5.0),  # [x default 0.4 mV] mains hum (log-uniform), 50 or 60 Hz
    "grip": (0.4, 1.5),  # [x family target forces]
    "step_rise_s": (0.003, 0.010),
    "ramp_rise_s": (0.05, 0.4),
    "creep_rise_s": (0.5, 1.0),
    "slip_peak_ratio": (1.3, 2.0),  # [x Coulomb capacity at the highest grip] final traction of a slip load
    "preload_ratio": (0.0, 0.5),  # [x no-slip capacity] traction held before a slip load
    "no_slip_peak_ratio": (0.2, 0.75),  # [x no-slip capacity] largest traction of a no-slip load
    "knock_width_s": (0.002, 0.005),
    "knock_peak_ratio": (0.4, 0.8),  # [x no-slip capacity] peak of a knock
    "flick_step_s": (0.03, 0.08),  # keyframe spacing of a flick
    "grip_jump_scale": (0.75, 1.35),  # force_schedule level after a jump
}

#: Held-out conditions (group -> {factor: (low, high)}): the ood split draws each trial
#: with one group's factors inside its range; the training splits never do.
HELD_OUT_RANGES: dict[str, dict[str, tuple[float, float]]] = {
    "amp_noise": {"amp_noise": (4.0, 6.0)},
    "hum": {"hum_amplitude": (5.0, 8.0)},  # at 60 Hz
    "creep_rise": {"creep_rise_s": (1.0, 1.5)},
    "texture_wavelength": {"texture_wavelength_lo_mm": (0.8, 1.2), "texture_wavelength_hi_mm": (0.8, 1.2)},
    "resonance": {"resonance_lo_hz": (300.0, 500.0), "resonance_hi_hz": (300.0, 500.0)},
}

#: The ood groups: one held-out family draw, then the held-out ranges.
HELD_OUT_GROUPS: tuple[str, ...] = ("family", *HELD_OUT_RANGES)

#: Names of the factors recorded in every Draw.factors (values: float or str).
FACTORS: tuple[str, ...] = (
    "family", "n_fingers", "pads", "object_shape", "object_size_mm",
    "friction", "pad_friction_min", "pad_friction_max",
    "texture_wavelength_lo_mm", "texture_wavelength_hi_mm", "resonance_lo_hz", "resonance_hi_hz",
    "texture_gain", "stickslip_gain", "incipient_gain", "impact_gain",
    "motion_noise_gain", "actuation_noise", "bench_pwm_gain", "pzr_noise", "pzr_offset_kpa", "pzr_gain_spread",
    "pzr_lag_ms",
    "amp_noise", "hum_amplitude", "hum_freq",
    "grip", "grip_per_pad_n", "capacity_n",
    "load", "load_rise_s", "load_peak_ratio", "preload_ratio", "slip_time_s", "expect_slip",
    "flicks", "knocks", "grip_jumps", "reflex", "reflex_false_rate", "reflex_limit",
    "duration", "held_out",
)

# Designed without slip; about 1 in 10 slip designs with the reactive grip does not slip
# either (a spontaneous trigger squeezed just before the load), so ~35 % of all trials
# have no slip in the simulated truth.
_NO_SLIP_PROBABILITY = 0.30
_LOADS = ("step", "ramp", "creep")
_REFLEX_PROBABILITY = 0.6
_CONFOUNDER_PROBABILITY = 0.35  # each of flicks, knocks, grip jumps
_PZE_GAINS = ("texture_gain", "stickslip_gain", "incipient_gain", "impact_gain")
_NUISANCE = ("motion_noise_gain", "actuation_noise", "bench_pwm_gain")
_MAX_DURATION = 3.0
_TORQUE_MARGIN = 0.85  # squeezes up to this fraction of the force that saturates a joint
_MIN_DURATION = 1.5


# ----------------------------------------------------------------------------- the draw


@dataclass(frozen=True)
class Draw:
    """One generated trial.

    Attributes
    ----------
    family : str
        Grasp template (a :data:`FAMILIES` key).
    scenario : str or Path
        What :func:`rsc_sim_bridge.sim.run_trial` takes (shipped name or family YAML).
    overrides : dict
        Dotted scenario keys -> values (``run_trial(..., overrides=...)``).
    factors : dict
        The drawn value of every factor of :data:`FACTORS`.
    duration : float
        [s] simulated time.
    sim_seed : int
        Seed for ``run_trial`` (distinct for every (seed, split)).
    split : str
    seed : int
    """

    family: str
    scenario: str | Path
    overrides: dict[str, Any]
    factors: dict[str, float | str]
    duration: float
    sim_seed: int = 0
    split: str = "train"
    seed: int = 0

    @property
    def expect_slip(self) -> bool:
        """The load was designed to cross the friction capacity. The simulated truth is the
        label: with the reactive grip, about 1 slip design in 10 does not slip (a
        spontaneous trigger squeezed just before the load)."""
        return bool(self.factors["expect_slip"])


class _Rng:
    def __init__(self, seed: int, split: str) -> None:
        self.g = np.random.default_rng(np.random.SeedSequence([int(seed), _SPLIT_CODE[split], 0x6E47]))

    def uniform(self, lo: float, hi: float) -> float:
        """Uniform in [lo, hi) (never hi: training ranges end where a held-out one starts)."""
        v = float(self.g.uniform(lo, hi))
        return v if v < hi else float(np.nextafter(hi, lo))

    def loguniform(self, lo: float, hi: float) -> float:
        v = float(np.exp(self.g.uniform(math.log(lo), math.log(hi))))
        return min(max(v, lo), float(np.nextafter(hi, lo)))

    def closed(self, lo: float, hi: float, log: bool = False) -> float:
        """Uniform in [lo, hi] (held-out ranges)."""
        v = self.loguniform(lo, hi) if log else self.uniform(lo, hi)
        return min(max(v, lo), hi)

    def chance(self, p: float) -> bool:
        return bool(self.g.random() < p)

    def choice(self, items, weights=None):
        if weights is None:
            return items[int(self.g.integers(len(items)))]
        w = np.asarray(weights, dtype=float)
        return items[int(self.g.choice(len(items), p=w / w.sum()))]

    def integer(self, lo: int, hi: int) -> int:
        """Integer in [lo, hi]."""
        return int(self.g.integers(lo, hi + 1))


def _r(x: float, nd: int = 4) -> float:
    return float(round(float(x), nd))


def _outside(v: float, nd: int, rng_: tuple[float, float]) -> float:
    """``v`` rounded to ``nd`` decimals, moved out of the closed held-out range ``rng_``."""
    lo, hi = rng_
    r = _r(v, nd)
    if lo <= r <= hi:
        r = _r(lo - 10.0**-nd, nd) if r - lo < hi - r else _r(hi + 10.0**-nd, nd)
    return r


def _interval(rng: _Rng, held: bool, group: str, train_key: str, nd: int, log: bool) -> tuple[float, float]:
    """A per-pad range [a, b]: a centre and a spread of up to +-30 %, inside the held-out
    range of ``group`` (``held``) or inside the training range and outside the held-out one."""
    hlo, hhi = next(iter(HELD_OUT_RANGES[group].values()))
    lo, hi = (hlo, hhi) if held else TRAIN_RANGES[train_key]
    c = rng.closed(lo, hi, log) if held else (rng.loguniform(lo, hi) if log else rng.uniform(lo, hi))
    w = c * rng.uniform(0.0, 0.3)
    a, b = max(lo, c - w), min(hi, c + w)
    if held:
        return max(_r(a, nd), hlo), min(_r(b, nd), hhi)
    return _outside(a, nd, (hlo, hhi)), _outside(b, nd, (hlo, hhi))


@cache
def _family_base(name: str) -> dict[str, Any]:
    """The family's typed scenario (fingers, q0, friction, fixture, PzE), resolved for seed 0.

    The seed matters only for keys a draw overrides (loads, schedules, postures) and for
    controlled_trials' target forces, which the grip factor rescales anyway.
    """
    from rsc_sim_bridge.scenarios import load_scenario

    sc = load_scenario(FAMILIES[name].path, 0)
    cfg = sc.config
    return {
        "fingers": [{"finger": f.finger, "pad": f.pad, "target_force": f.target_force, "approach": dict(f.approach)}
                    for f in cfg.grasp.fingers],
        "q0": dict(cfg.hand.q0),
        "pad_friction": dict(cfg.hand.pad_friction),
        "release_end": max([cfg.fixture.release_end, *(r[2] for r in cfg.fixture.rehold)]),
        "has_open": bool(cfg.grasp.open),
        "has_rehold": bool(cfg.fixture.rehold),
        "shape": cfg.object.shape,
        "size_mm": 1e3 * (cfg.object.radius if cfg.object.shape == "cylinder" else 0.5 * min(cfg.object.size[:2])),
        "pze": cfg.pze,
        "pzr_noise": cfg.pzr.noise,
        "pad_force_max": {f.pad: _pad_force_max(f.pad) for f in cfg.grasp.fingers},
    }


def _pad_force_max(pad: str) -> float:
    """[N] normal force at the centre of ``pad`` that saturates a flexion joint of its
    finger (effort / lever, the lever being the distance along the straight finger)."""
    from rsc_description.hand import default_hand, pad_phalanx_index

    ph = default_hand().phalanges
    k = pad_phalanx_index(pad)
    levers = [sum(p.length for p in ph[j:k]) + 0.5 * ph[k].length for j in range(k + 1)]
    return min(ph[j].effort / lv for j, lv in enumerate(levers))


def draw(seed: int, split: str) -> Draw:
    """The trial of ``seed`` in ``split`` ("train", "val", "test", "ood" or "family").

    Raises
    ------
    ValueError
        An unknown split (named) or a negative / non-integer seed.
    """
    if split not in SPLITS:
        raise ValueError(f"unknown split {split!r}; splits are {', '.join(SPLITS)}")
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    seed = int(seed)
    rng = _Rng(seed, split)
    held = rng.choice(HELD_OUT_GROUPS) if split == "ood" else "family" if split == "family" else "none"
    sim_seed = 4 * seed + SPLITS.index(split)
    f: dict[str, float | str] = {}
    ov: dict[str, Any] = {}

    # -- family
    if held == "family":
        fam = FAMILIES[rng.choice(HELD_OUT_FAMILIES)]
    else:
        fam = FAMILIES[rng.choice(TRAIN_FAMILIES, [FAMILIES[n].weight for n in TRAIN_FAMILIES])]
    base = _family_base(fam.name)
    pads = sorted({g["pad"].split("_", 1)[1] for g in base["fingers"]})
    f.update(family=fam.name, n_fingers=float(len(base["fingers"])), pads="+".join(pads),
             object_shape="rod" if base["shape"] == "cylinder" else "box", object_size_mm=_r(base["size_mm"], 2))

    # -- friction: object and grasping pads
    mu = rng.uniform(*TRAIN_RANGES["friction"])
    pad_mu = {g["pad"]: _r(rng.uniform(*TRAIN_RANGES["pad_friction"]), 3) for g in base["fingers"]}
    ov["object.friction"] = _r(mu, 3)
    ov["hand.pad_friction"] = {**base["pad_friction"], **pad_mu}
    f.update(friction=_r(mu, 3), pad_friction_min=min(pad_mu.values()), pad_friction_max=max(pad_mu.values()))

    # -- PzE / PzR conditions
    pze = base["pze"]
    a, b = _interval(rng, held == "texture_wavelength", "texture_wavelength", "texture_wavelength_mm", 4, log=False)
    ov["pze.texture_wavelength"] = [_r(a * 1e-3, 7), _r(b * 1e-3, 7)]
    f.update(texture_wavelength_lo_mm=a, texture_wavelength_hi_mm=b)
    a, b = _interval(rng, held == "resonance", "resonance", "resonance_hz", 1, log=True)
    ov["pze.resonance_hz"] = [a, b]
    f.update(resonance_lo_hz=a, resonance_hi_hz=b)
    for name in _PZE_GAINS + _NUISANCE:
        x = _r(rng.loguniform(*TRAIN_RANGES["pze_gain" if name in _PZE_GAINS else "nuisance_gain"]), 3)
        ov[f"pze.{name}"] = _r(getattr(pze, name) * x, 9)
        f[name] = x
    x = _r(rng.loguniform(*TRAIN_RANGES["pzr_noise"]), 3)
    ov["pzr.noise"] = _r(base["pzr_noise"] * x, 5)
    f["pzr_noise"] = x
    if held == "amp_noise":
        x = _r(rng.closed(*HELD_OUT_RANGES["amp_noise"]["amp_noise"], log=True), 3)
    else:
        x = _outside(rng.loguniform(*TRAIN_RANGES["amp_noise"]), 3, HELD_OUT_RANGES["amp_noise"]["amp_noise"])
    ov["pze.amp_noise"] = _r(pze.amp_noise * x, 9)
    f["amp_noise"] = x
    if held == "hum":
        x, hz = _r(rng.closed(*HELD_OUT_RANGES["hum"]["hum_amplitude"], log=True), 3), 60.0
    else:
        x = _outside(rng.loguniform(*TRAIN_RANGES["hum_amplitude"]), 3, HELD_OUT_RANGES["hum"]["hum_amplitude"])
        hz = rng.choice((50.0, 60.0))
    ov["pze.hum_amplitude"] = _r(pze.hum_amplitude * x, 9)
    ov["pze.hum_freq"] = hz
    f.update(hum_amplitude=x, hum_freq=hz)

    # -- grip level
    grip = rng.uniform(*TRAIN_RANGES["grip"])
    fingers = [{**g, "target_force": _r(g["target_force"] * grip, 3)} for g in base["fingers"]]
    ov["grasp.fingers"] = fingers
    coulomb = sum(mu * pad_mu[g["pad"]] * g["target_force"] for g in fingers)  # [N] at schedule scale 1
    f.update(grip=_r(grip, 3), grip_per_pad_n=_r(np.mean([g["target_force"] for g in fingers]), 2),
             capacity_n=_r(fam.capacity * coulomb, 3))

    # -- load design
    t_a = base["release_end"] + 0.1  # loads start 100 ms after the fixture has let go
    if held == "creep_rise":
        load = "creep"
    else:
        load = "none" if rng.chance(_NO_SLIP_PROBABILITY) else rng.choice(_LOADS)

    # grip jumps first: the capacities below use the schedule's lowest / highest scale
    jumps: list[tuple[float, float, float]] = []  # (t, width, new scale)
    if rng.chance(_CONFOUNDER_PROBABILITY):
        t = t_a + rng.uniform(0.0, 0.3)
        for _ in range(rng.integer(1, 3)):
            jumps.append((t, rng.uniform(0.002, 0.01), rng.uniform(*TRAIN_RANGES["grip_jump_scale"])))
            t += rng.uniform(0.15, 0.5)
    scales = [1.0, *(s for _, _, s in jumps)]
    cap_ns = fam.capacity * coulomb * min(scales)  # [N] first-pad slip at the lowest grip
    cap_slip = coulomb * max(scales)  # [N] Coulomb sum at the highest grip

    profile: list[list[float]] = [[0.0, 0.0], [t_a, 0.0]]
    holds: list[tuple[float, float, float]] = []  # (t0, t1, level): knock windows
    if load == "none":
        duration = rng.uniform(_MIN_DURATION, 2.5)
        peak = rng.uniform(*TRAIN_RANGES["no_slip_peak_ratio"])
        t, level = t_a, 0.0
        while t < duration - 0.25:
            kind = rng.choice(("step", "ramp", "creep"))
            rise = rng.uniform(*TRAIN_RANGES[f"{kind}_rise_s"])
            level = peak * cap_ns * rng.uniform(0.3, 1.0) * (-1.0 if rng.chance(0.3) else 1.0)
            hold = rng.uniform(0.1, 0.5)
            profile += [[t + rise, level], [t + rise + hold, level]]
            holds.append((t + rise, t + rise + hold, level))
            t += rise + hold
        profile.append([10.0, level])
        f.update(load_rise_s=0.0, load_peak_ratio=_r(peak, 3), preload_ratio=0.0, slip_time_s=-1.0, expect_slip=0.0)
    else:
        if load == "creep":
            if held == "creep_rise":
                rise = _r(rng.closed(*HELD_OUT_RANGES["creep_rise"]["creep_rise_s"]), 4)
            else:
                rise = _outside(rng.uniform(*TRAIN_RANGES["creep_rise_s"]), 4, HELD_OUT_RANGES["creep_rise"]["creep_rise_s"])
            t0 = rng.uniform(0.7, 0.9)
        else:
            rise = rng.uniform(*TRAIN_RANGES[f"{load}_rise_s"])
            t0 = rng.uniform(0.7, 1.5)
        pre = rng.uniform(*TRAIN_RANGES["preload_ratio"])
        f_pre = pre * cap_ns
        ratio = rng.uniform(*TRAIN_RANGES["slip_peak_ratio"])
        f1 = ratio * cap_slip
        profile += [[t_a + 0.1, f_pre], [t0, f_pre], [t0 + rise, f1], [10.0, f1]]
        holds.append((t_a + 0.1, t0, f_pre))
        # nominal slip time: the traction reaches the first-pad capacity at the grip then
        cap_t = fam.capacity * coulomb * _scale_at(jumps, t0)
        t_slip = t0 + rise * (cap_t - f_pre) / (f1 - f_pre)
        # end 0.4-0.8 s after the nominal slip (the object reaches the slide's end stop
        # ~0.5 s after a gross slip), at least 0.3 s after the load starts to rise
        duration = min(_MAX_DURATION, max(_MIN_DURATION, t0 + 0.3, t_slip + rng.uniform(0.4, 0.8)))
        f.update(load_rise_s=_r(rise, 4), load_peak_ratio=_r(ratio, 3), preload_ratio=_r(pre, 3),
                 slip_time_s=_r(t_slip, 4), expect_slip=1.0)
    f["load"] = load
    duration = _r(duration, 3)

    # -- knocks: 2-5 ms traction pulses below capacity, on holds of the load
    knocks = 0
    if rng.chance(_CONFOUNDER_PROBABILITY):
        for _ in range(rng.integer(1, 3)):
            w = rng.uniform(*TRAIN_RANGES["knock_width_s"])
            ok = [(a0, min(a1, duration - 0.1), lv) for a0, a1, lv in holds if min(a1, duration - 0.1) - a0 > w + 0.04]
            if not ok:
                break
            a0, a1, lv = rng.choice(ok)
            tk = rng.uniform(a0 + 0.02, a1 - w - 0.02)
            pk = rng.uniform(*TRAIN_RANGES["knock_peak_ratio"]) * cap_ns * (-1.0 if rng.chance(0.3) else 1.0)
            if any(tk - 0.005 <= p[0] <= tk + w + 0.005 for p in profile):
                continue  # too close to another knock
            profile += [[tk, lv], [tk + 0.5 * w, pk], [tk + w, lv]]
            knocks += 1
    profile.sort(key=lambda p: p[0])
    ov["bench.profile"] = [[_r(t, 4), _r(v, 4)] for t, v in profile]

    # -- flicks of the free fingers (posture keyframes 30-80 ms apart)
    posture: list[list[Any]] = []
    flicks = 0
    if fam.flick and rng.chance(_CONFOUNDER_PROBABILITY):
        free = sorted({k[:2] for k in fam.flick})
        t = t_a + rng.uniform(0.0, 0.4)
        for _ in range(rng.integer(1, 3)):
            step = rng.uniform(*TRAIN_RANGES["flick_step_s"])
            if t + 2 * step + 0.05 > duration - 0.1:
                break
            who = rng.choice([*free, "all"])
            amp = rng.uniform(0.5, 1.0)
            rest = {j: base["q0"].get(j, 0.0) for j in fam.flick}
            top = {j: _r(rest[j] + amp * (v - rest[j]), 4) if who in ("all", j[:2]) else rest[j]
                   for j, v in fam.flick.items()}
            dwell = rng.uniform(0.0, 0.05)
            posture += [[_r(t, 4), rest], [_r(t + step, 4), top], [_r(t + step + dwell, 4), top],
                        [_r(t + 2 * step + dwell, 4), rest]]
            flicks += 1
            t += 2 * step + dwell + rng.uniform(0.1, 0.4)
    ov["grasp.posture"] = posture

    # -- grip jumps (force_schedule steps)
    sched: list[list[float]] = []
    if jumps:
        s_prev = 1.0
        sched.append([0.0, 1.0])
        for t, w, s in jumps:
            sched += [[_r(t, 4), _r(s_prev, 4)], [_r(t + w, 4), _r(s, 4)]]
            s_prev = s
        sched.append([10.0, _r(s_prev, 4)])
    ov["grasp.force_schedule"] = sched
    if base["has_open"]:
        ov["grasp.open"] = []  # the regrasp of manipulation_no_slip is not part of the draw
    if base["has_rehold"]:
        ov["fixture.rehold"] = []

    # -- the reactive grip
    from rsc_experiments.sim_trials import _REFLEX_RANGES

    reflex = rng.chance(_REFLEX_PROBABILITY)
    if reflex:
        rp = {k: _r(rng.uniform(lo, hi), 4) for k, (lo, hi) in _REFLEX_RANGES.items()}
        # The squeeze stays below the joint torque limits: a saturated finger stops pushing
        # while the others go on, and the unbalanced grasp pushes the object out (a slip
        # the squeeze itself causes).
        room = min(_TORQUE_MARGIN * base["pad_force_max"][g["pad"]] / (g["target_force"] * max(scales))
                   for g in fingers)
        rp["limit"] = _r(max(0.0, min(rp["limit"], room - 1.0)), 4)
        ov["grasp.reflex"] = rp
    f.update(flicks=float(flicks), knocks=float(knocks), grip_jumps=float(len(jumps)), reflex=float(reflex),
             reflex_false_rate=float(ov["grasp.reflex"]["false_rate"]) if reflex else 0.0,
             reflex_limit=float(ov["grasp.reflex"]["limit"]) if reflex else 0.0,
             duration=duration, held_out=held)
    # -- PzR conditions beyond the read noise (drawn last: the factors above keep their values)
    offset, gain, lag = (_r(rng.loguniform(*TRAIN_RANGES[k]), 4) for k in ("pzr_offset_kpa", "pzr_gain_spread",
                                                                          "pzr_lag_ms"))
    ov.update({"pzr.offset_spread": offset, "pzr.gain_spread": gain, "pzr.lag": _r(lag * 1e-3, 6)})
    f.update(pzr_offset_kpa=offset, pzr_gain_spread=gain, pzr_lag_ms=lag)
    ov["duration"] = duration
    return Draw(fam.name, fam.path, ov, {k: f[k] for k in FACTORS}, duration, sim_seed, split, seed)


def _scale_at(jumps: list[tuple[float, float, float]], t: float) -> float:
    s = 1.0
    for tj, w, sj in jumps:
        if t >= tj + w:
            s = sj
    return s


def held_out_groups(factors: dict[str, float | str]) -> list[str]:
    """The held-out groups (:data:`HELD_OUT_GROUPS`) a draw's factors fall in."""
    out = []
    if factors["family"] in HELD_OUT_FAMILIES:
        out.append("family")
    for group, ranges in HELD_OUT_RANGES.items():
        if group == "creep_rise" and factors["load"] != "creep":
            continue
        name = "load_rise_s" if group == "creep_rise" else None
        vals = [(float(factors[name or k]), lo, hi) for k, (lo, hi) in ranges.items()]
        if group == "hum" and factors["hum_freq"] != 60.0:
            continue
        if any(lo <= v <= hi for v, lo, hi in vals):
            out.append(group)
    return out


def run(d: Draw, **kwargs: Any):
    """``run_trial`` of a draw (``kwargs``: tactile, controller, ...)."""
    from rsc_sim_bridge.sim import run_trial

    return run_trial(d.scenario, d.sim_seed, d.duration, overrides=d.overrides, **kwargs)


def describe(held_out_families_trained: bool = False) -> list[str]:
    """What the training distribution covers and what it was never shown, in plain words.

    ``held_out_families_trained``: the plan added ``family``-split trials to its training
    (every pad of the hand seen), so the held-out families are listed as trained on."""
    t = TRAIN_RANGES
    fam_lines = []
    for name in FAMILIES:
        b = _family_base(name)
        pads = sorted({g["pad"].split("_", 1)[1] for g in b["fingers"]})
        fingers = ", ".join(str(g["finger"]) for g in b["fingers"])
        shape = "rod" if b["shape"] == "cylinder" else "box"
        size = f"radius {b['size_mm']:.1f} mm" if shape == "rod" else f"half-width {b['size_mm']:.1f} mm"
        forces = "/".join(f"{g['target_force']:.3g}" for g in b["fingers"])
        tag = " [HELD OUT]" if name in HELD_OUT_FAMILIES else ""
        fam_lines.append(f"  - {name}{tag}: fingers {fingers} on the {'+'.join(pads)} pads of a {shape} ({size}), "
                         f"{forces} N")
    if held_out_families_trained:
        trained = [ln.replace(" [HELD OUT]", " [from the family split]") for ln in fam_lines]
        families = [f"- grasp families ({len(FAMILIES)} of {len(FAMILIES)}; the held-out ones from the family split, "
                    "so the ood split's family group is NOT out of distribution for this model):", *trained]
        never = []
    else:
        families = [f"- grasp families ({len(TRAIN_FAMILIES)} of {len(FAMILIES)}):",
                    *[ln for ln in fam_lines if "[HELD OUT]" not in ln]]
        never = [ln for ln in fam_lines if "[HELD OUT]" in ln]
    return [
        "Training distribution (train, val and test splits; test is held out by seed):",
        *families,
        f"- object friction {t['friction'][0]}-{t['friction'][1]}, each grasping pad x{t['pad_friction'][0]}-"
        f"{t['pad_friction'][1]}",
        f"- texture wavelength {t['texture_wavelength_mm'][0]}-{t['texture_wavelength_mm'][1]} mm, pad resonances "
        f"{t['resonance_hz'][0]:g}-{t['resonance_hz'][1]:g} Hz",
        f"- PzE texture, stick-slip, incipient-slip and impact gains x{t['pze_gain'][0]}-{t['pze_gain'][1]}; motion, "
        f"actuation and bench PWM noise x{t['nuisance_gain'][0]}-{t['nuisance_gain'][1]}",
        f"- PzR read noise x{t['pzr_noise'][0]}-{t['pzr_noise'][1]} (of 0.3 kPa), per-taxel offsets "
        f"{t['pzr_offset_kpa'][0]}-{t['pzr_offset_kpa'][1]} kPa rms (tared by the pad loads), gain mismatch "
        f"{100 * t['pzr_gain_spread'][0]:g}-{100 * t['pzr_gain_spread'][1]:g} % rms, response "
        f"{t['pzr_lag_ms'][0]:g}-{t['pzr_lag_ms'][1]:g} ms",
        f"- amplifier noise x{t['amp_noise'][0]}-{t['amp_noise'][1]} (below x4), mains hum "
        f"x{t['hum_amplitude'][0]}-{t['hum_amplitude'][1]} (below x5) at 50 or 60 Hz",
        f"- grip x{t['grip'][0]}-{t['grip'][1]} of the family's target forces (down to ~1.6-4 N per pad)",
        f"- {round(100 * _NO_SLIP_PROBABILITY)} % of trials designed without slip (~35 % without slip in the truth, "
        "see the reactive grip below): traction steps, ramps and creeps inside the friction cone "
        f"(up to {t['no_slip_peak_ratio'][1]:g} x the first-pad capacity, both directions)",
        f"- slip loads from a held preload: steps (rise {1e3 * t['step_rise_s'][0]:g}-{1e3 * t['step_rise_s'][1]:g} "
        f"ms), ramps ({t['ramp_rise_s'][0]:g}-{t['ramp_rise_s'][1]:g} s) and slow creeps "
        f"({t['creep_rise_s'][0]:g}-{t['creep_rise_s'][1]:g} s), to {t['slip_peak_ratio'][0]:g}-"
        f"{t['slip_peak_ratio'][1]:g} x the friction capacity, starting 0.7-1.5 s",
        f"- confounders, each in {round(100 * _CONFOUNDER_PROBABILITY)} % of trials: flicks of the free fingers "
        f"(keyframes {1e3 * t['flick_step_s'][0]:g}-{1e3 * t['flick_step_s'][1]:g} ms apart), knocks "
        f"({1e3 * t['knock_width_s'][0]:g}-{1e3 * t['knock_width_s'][1]:g} ms traction pulses to "
        f"{t['knock_peak_ratio'][0]:g}-{t['knock_peak_ratio'][1]:g} x capacity), grip jumps (x"
        f"{t['grip_jump_scale'][0]}-{t['grip_jump_scale'][1]} in 2-10 ms)",
        f"- the emulated reactive grip in {round(100 * _REFLEX_PROBABILITY)} % of trials (its squeeze capped below "
        "the joint torque limits); its spontaneous triggers sometimes squeeze before a slip load and prevent "
        "the slip (labels come from the simulated truth, not from the design)",
        "Never shown in training (the ood split, one condition per trial):",
        *never,
        "  - amplifier noise x4-x6",
        "  - mains hum x5-x8 at 60 Hz",
        "  - slow creeps rising over 1.0-1.5 s",
        "  - smooth textures: wavelengths 0.8-1.2 mm",
        "  - low pad resonances: 300-500 Hz",
    ]


__all__ = [
    "FACTORS", "FAMILIES", "HELD_OUT_FAMILIES", "HELD_OUT_GROUPS", "HELD_OUT_RANGES", "SPLITS", "TRAIN_FAMILIES",
    "TRAIN_RANGES", "Draw", "Family", "describe", "draw", "family_dir", "held_out_groups", "run",
]
