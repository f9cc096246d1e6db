"""The scenario generator (rsc_experiments.generator) and its grasp families.

Simulations are short and run without tactile synthesis (the truth does not depend on
it): the whole file takes about a minute.
"""

from __future__ import annotations

import numpy as np
import pytest
from rsc_experiments.generator import FACTORS, FAMILIES, HELD_OUT_FAMILIES, HELD_OUT_RANGES, SPLITS, describe, draw

from rsc_description.hand import PAD_NAMES
from rsc_experiments import generator as gen
from rsc_sim_bridge.scenarios import load_scenario
from rsc_sim_bridge.sim import Simulation, run_trial

SLIP = 1e-3  # [m/s] DESIGN.md slip threshold
NEW_FAMILIES = ("tri_proximal", "quad_box", "sym2_wide_intermediate", "tri_thick_intermediate")

# ----------------------------------------------------------------------------- families


def _family(name: str):
    fam = FAMILIES[name]
    sc = load_scenario(fam.path, 0)
    fingers = sc.config.grasp.fingers
    coulomb = sc.config.object.friction * sum(f.target_force for f in fingers)
    return fam, sc, {f.pad for f in fingers}, coulomb


def _flick(fam, q0: dict, t: float, step: float) -> list:
    rest = {j: q0.get(j, 0.0) for j in fam.flick}
    return [[t, rest], [t + step, dict(fam.flick)], [t + step + 0.02, dict(fam.flick)], [t + 2 * step + 0.02, rest]]


def _base_overrides(sc) -> dict:
    ov = {"grasp.force_schedule": [], "grasp.posture": []}
    if sc.config.grasp.open:
        ov["grasp.open"] = []
    if sc.config.fixture.rehold:
        ov["fixture.rehold"] = []
    return ov


def test_new_family_files_are_shipped_with_the_package():
    files = sorted(p.stem for p in gen.family_dir().glob("*.yaml"))
    assert set(NEW_FAMILIES) <= set(files)
    for name in NEW_FAMILIES:
        assert FAMILIES[name].path == gen.family_dir() / f"{name}.yaml"


@pytest.mark.parametrize("name", list(FAMILIES))
def test_family_holds_inside_capacity_with_flicks(name):
    """After the fixture lets go the intended pads touch, no other pad does, and nothing
    slips after 0.2 s: at zero traction, then under a 5 ms step to 0.8 x the calibrated
    first-pad capacity (the no-slip ceiling of the generator, knocks included), while the
    free fingers flick at full amplitude (30 ms keyframes)."""
    fam, sc, pads, coulomb = _family(name)
    load = 0.8 * fam.capacity * coulomb
    ov = {**_base_overrides(sc), "bench.profile": [[0.0, 0.0], [0.6, 0.0], [0.605, load], [10.0, load]]}
    if fam.flick:
        ov["grasp.posture"] = _flick(fam, dict(sc.config.hand.q0), 0.65, 0.03)
    rec = run_trial(fam.path, 0, 1.0, tactile=False, overrides=ov)
    intended = np.array([n in pads for n in PAD_NAMES])
    released = (rec.t >= sc.config.fixture.release_end + 0.02) & (rec.t < 0.6)
    assert rec.pad_in_contact[released][:, intended].all(), f"{name}: an intended pad lost contact"
    stray = rec.pad_in_contact[rec.t >= 0.2][:, ~intended].any(axis=0)
    assert not stray.any(), f"{name}: stray contact on {[PAD_NAMES[i] for i in np.flatnonzero(stray)]}"
    vmax = rec.pad_slip_speed[rec.t >= 0.2].max()
    assert vmax < SLIP, f"{name}: slips at {1e3 * vmax:.2f} mm/s under {load:.2f} N"


@pytest.mark.parametrize("name", list(FAMILIES))
def test_family_slips_above_capacity(name):
    """A traction step to 1.3 x the Coulomb capacity (the generator's lowest slip load)
    makes a pad slip within 100 ms."""
    fam, sc, _, coulomb = _family(name)
    load = 1.3 * coulomb
    ov = {**_base_overrides(sc), "bench.profile": [[0.0, 0.0], [0.6, 0.0], [0.605, load], [10.0, load]]}
    rec = run_trial(fam.path, 0, 0.8, tactile=False, overrides=ov)
    assert rec.slip_onset(0.2) is not None
    assert 0.6 <= rec.slip_onset(0.2) <= 0.7


# ----------------------------------------------------------------------------- draws (no simulation)

_N = 200


@pytest.fixture(scope="module")
def draws() -> dict[str, list[gen.Draw]]:
    return {split: [draw(s, split) for s in range(_N)] for split in SPLITS}


def test_unknown_split_and_bad_seed():
    with pytest.raises(ValueError, match="'training'"):
        draw(0, "training")
    with pytest.raises(ValueError, match="seed"):
        draw(-1, "train")


def test_deterministic():
    for split in SPLITS:
        assert draw(7, split) == draw(7, split)
    assert draw(7, "train") != draw(8, "train")
    assert draw(7, "train").overrides != draw(7, "test").overrides
    assert len({draw(7, s).sim_seed for s in SPLITS}) == len(SPLITS)


def test_factors_recorded(draws):
    for split, ds in draws.items():
        for d in ds:
            assert tuple(d.factors) == FACTORS
            assert all(isinstance(v, (float, str)) for v in d.factors.values()), d.factors
            assert d.family == d.factors["family"]
            assert d.duration == d.factors["duration"] == d.overrides["duration"]
            assert 1.5 <= d.duration <= 3.0
            if split not in ("ood", "family"):
                assert d.factors["held_out"] == "none"


def test_training_splits_never_draw_held_out_conditions(draws):
    for split in ("train", "val", "test"):
        for d in draws[split]:
            assert d.family not in HELD_OUT_FAMILIES
            assert gen.held_out_groups(d.factors) == [], (split, d.seed, gen.held_out_groups(d.factors))
            # the overrides themselves, not only the recorded factors
            lo, hi = d.overrides["pze.texture_wavelength"]
            assert hi < 0.8e-3 and lo >= 0.1e-3
            lo, hi = d.overrides["pze.resonance_hz"]
            assert lo > 500.0 and hi <= 2500.0
            assert d.overrides["pze.amp_noise"] < 4.0 * 1.5e-3
            assert d.overrides["pze.hum_amplitude"] < 5.0 * 4e-4
            assert 0.3 <= d.overrides["pzr.offset_spread"] <= 2.0 and 0.03 <= d.overrides["pzr.gain_spread"] <= 0.15
            assert 3e-3 <= d.overrides["pzr.lag"] <= 15e-3 and d.overrides["pzr.noise"] <= 3.0 * 0.3


def test_ood_draws_have_exactly_one_held_out_condition(draws):
    seen = set()
    for d in draws["ood"]:
        groups = gen.held_out_groups(d.factors)
        assert groups == [d.factors["held_out"]], (d.seed, groups, d.factors["held_out"])
        seen.add(groups[0])
        if groups[0] == "hum":
            assert d.overrides["pze.hum_freq"] == 60.0
        if groups[0] == "creep_rise":
            assert d.factors["load"] == "creep" and d.factors["load_rise_s"] >= 1.0
        if groups[0] == "texture_wavelength":
            assert min(d.overrides["pze.texture_wavelength"]) >= 0.8e-3
    assert seen == {"family", *HELD_OUT_RANGES}


def test_family_split_draws_held_out_families_with_training_factors_only(draws):
    """The trials a plan adds to cover every pad: a held-out family, nothing else held out,
    and the ood split's family group on other seeds (same family, training-range factors)."""
    for d in draws["family"]:
        assert d.family in HELD_OUT_FAMILIES
        assert d.factors["held_out"] == "family"
        assert gen.held_out_groups(d.factors) == ["family"], (d.seed, gen.held_out_groups(d.factors))
        lo, hi = d.overrides["pze.texture_wavelength"]
        assert hi < 0.8e-3 and lo >= 0.1e-3
        assert d.overrides["pze.amp_noise"] < 4.0 * 1.5e-3
    loads = {d.factors["load"] for d in draws["family"]}
    assert loads == {"none", "step", "ramp", "creep"}, loads
    assert draws["family"][0] != draws["ood"][0]


def test_distribution_shares(draws):
    ds = draws["train"]
    share = np.mean([d.factors["load"] == "none" for d in ds])
    assert 0.25 <= share <= 0.45, share
    assert not any(d.expect_slip for d in ds if d.factors["load"] == "none")
    assert {d.factors["load"] for d in ds} == {"none", "step", "ramp", "creep"}
    assert 0.5 <= np.mean([d.factors["reflex"] for d in ds]) <= 0.7
    assert {d.family for d in ds} == set(FAMILIES) - set(HELD_OUT_FAMILIES)
    # low grips of ~4-5 N per pad on a 2-finger grasp, and the box near 5 N per pad
    assert any(d.factors["grip_per_pad_n"] <= 5.0 and d.factors["n_fingers"] == 2.0 for d in ds)
    assert any(d.family == "quad_box" and 4.0 <= d.factors["grip_per_pad_n"] <= 6.0 for d in ds)
    for key in ("flicks", "knocks", "grip_jumps"):
        assert 0.15 <= np.mean([d.factors[key] > 0 for d in ds]) <= 0.5, key
    assert {d.factors["hum_freq"] for d in ds} == {50.0, 60.0}
    steps = [d.factors["load_rise_s"] for d in ds if d.factors["load"] == "step"]
    assert min(steps) >= 0.003 and max(steps) <= 0.010
    for d in ds:  # the load starts after the fixture has let go
        assert all(v == 0.0 for t, v in d.overrides["bench.profile"] if t <= 0.5)


def test_overrides_are_accepted_by_the_typed_scenario(draws):
    for ds in draws.values():
        for d in ds[:50]:
            sc = load_scenario(d.scenario, d.sim_seed, d.overrides)  # raises ConfigError on a bad key/value
            assert sc.config.duration == d.duration
            assert sc.config.object.friction == d.overrides["object.friction"]
            assert (sc.config.grasp.reflex is not None) == bool(d.factors["reflex"])
        for d in ds[:5]:  # and by the simulator (PzE synthesis with the drawn parameters)
            with Simulation(d.scenario, d.sim_seed, overrides=d.overrides) as sim:
                for _ in range(3):
                    out = sim.step()
                assert out.pze.shape[1] == len(PAD_NAMES)


def test_describe():
    lines = describe()
    text = "\n".join(lines)
    assert all(isinstance(ln, str) for ln in lines)
    for word in ("tri_proximal", "x4-x6", "60 Hz", "0.8-1.2 mm", "300-500 Hz", "1.0-1.5 s"):
        assert word in text
    never = text.split("Never shown")[1]
    assert "tri_proximal" in never
    # A plan trained on the family split: the held-out family is listed as trained on.
    trained = "\n".join(describe(held_out_families_trained=True))
    shown, never = trained.split("Never shown")
    assert "tri_proximal [from the family split]" in shown and "NOT out of distribution" in shown
    assert "tri_proximal" not in never and "x4-x6" in never


# ----------------------------------------------------------------------------- draws, simulated


def _first(split: str, pred) -> gen.Draw:
    for s in range(500):
        d = draw(s, split)
        if pred(d.factors):
            return d
    raise AssertionError("no such draw")


_CASES = {
    "step slip, reactive grip": ("train", lambda f: f["load"] == "step" and f["reflex"] == 1.0),
    "ramp slip": ("train", lambda f: f["load"] == "ramp" and f["reflex"] == 0.0),
    "creep slip": ("train", lambda f: f["load"] == "creep" and f["reflex"] == 0.0),
    "held-out slow creep": ("ood", lambda f: f["held_out"] == "creep_rise" and f["reflex"] == 0.0),
    "no slip, knocks": ("train", lambda f: f["load"] == "none" and f["knocks"] > 0),
    "no slip, flicks and grip jumps": ("train", lambda f: f["load"] == "none" and f["flicks"] > 0
                                       and f["grip_jumps"] > 0),
}


@pytest.mark.parametrize("case", list(_CASES))
def test_simulated_truth_agrees_with_the_draw(case):
    split, pred = _CASES[case]
    d = _first(split, pred)
    rec = gen.run(d, tactile=False)
    release = float(load_scenario(d.scenario, d.sim_seed, d.overrides).config.fixture.release_end)
    onset = rec.slip_onset(release)
    if d.expect_slip:
        assert onset is not None, (d.seed, d.factors)
        # the slip comes with the load, near the nominal time
        assert onset >= d.factors["slip_time_s"] - 0.2, (onset, d.factors["slip_time_s"])
    else:
        vmax = rec.pad_slip_speed[rec.t >= 0.2].max()
        assert vmax < SLIP, (d.seed, 1e3 * vmax, d.factors)
