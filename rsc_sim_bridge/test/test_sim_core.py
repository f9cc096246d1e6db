"""Simulator core: physics sanity, determinism, PzE/PzR signals (DIRECT mode, short trials)."""

from __future__ import annotations

import numpy as np
import pytest

from rsc_description.hand import JOINT_NAMES, PAD_NAMES, default_hand
from rsc_sim_bridge.pzr import PzrParams, PzrSynth, centroid
from rsc_sim_bridge.scenarios import list_scenarios, load_scenario, randomize_trial
from rsc_sim_bridge.sim import Simulation, run_trial

F1, F3 = PAD_NAMES.index("f1_intermediate"), PAD_NAMES.index("f3_intermediate")


def _band_energy(x: np.ndarray, fs: float = 10000.0, lo: float = 30.0, hi: float = 2500.0) -> float:
    """Mean power [V^2] in [lo, hi] of a signal (Hann-windowed FFT)."""
    w = np.hanning(x.size)
    spec = np.abs(np.fft.rfft((x - x.mean()) * w)) ** 2
    f = np.fft.rfftfreq(x.size, 1 / fs)
    return float(spec[(f >= lo) & (f <= hi)].sum() / (w**2).sum())


def test_sim_shipped_scenarios_load_and_randomize():
    names = list_scenarios()
    for n in ("controlled_trials", "sym2_intermediate_20N", "distal2_2to6N", "tri_asym_10N", "manipulation_no_slip"):
        assert n in names
    a, b = randomize_trial("controlled_trials", 4), randomize_trial("controlled_trials", 5)
    assert a != b and a == randomize_trial("controlled_trials", 4)
    assert 1.0 <= a["F_init"] <= 5.0 and 10.0 <= a["F_step"] <= 12.0 and 14.0 <= a["Fn1"] <= 16.0
    sc = load_scenario("controlled_trials", 4)
    assert sc.get("grasp.fingers")[0]["target_force"] == pytest.approx(a["Fn0"])
    with pytest.raises(ValueError, match="unknown scenario"):
        load_scenario("no_such_scenario")


def test_sim_rejects_bad_torque_command():
    with Simulation("sym2_intermediate_20N", 0, tactile=False) as sim:
        with pytest.raises(ValueError, match="shape"):
            sim.step(np.zeros(3))
        with pytest.raises(ValueError, match="finite"):
            sim.step(np.full(len(JOINT_NAMES), np.nan))
        out = sim.step(np.full(len(JOINT_NAMES), 100.0))
        np.testing.assert_array_less(out.tau_applied, sim.tau_max + 1e-12)
        with pytest.raises(ValueError, match="delta must have shape"):
            sim.step(delta=np.zeros(3))
        with pytest.raises(ValueError, match="finite"):
            sim.step(delta=np.full(len(JOINT_NAMES), np.inf))
        with pytest.raises(ValueError, match="not both"):
            sim.step(np.zeros(len(JOINT_NAMES)), delta=np.zeros(len(JOINT_NAMES)))
        out = sim.step(delta=np.full(len(JOINT_NAMES), 100.0))
        np.testing.assert_array_less(out.tau_applied, sim.tau_max + 1e-12)


def test_sim_delta_adds_to_this_steps_tau_base():
    """``delta`` is applied on top of the step's own (fresh) tau_base, not a stale copy."""
    with Simulation("sym2_intermediate_20N", 0, tactile=False, overrides={"hand.torque_ripple": 0.0}) as a, \
            Simulation("sym2_intermediate_20N", 0, tactile=False, overrides={"hand.torque_ripple": 0.0}) as b:
        d = np.zeros(len(JOINT_NAMES))
        d[JOINT_NAMES.index("f1_j2")] = 0.05
        ob = b.step()
        a.step()
        for _ in range(300):
            oa = a.step(delta=d)
            ob = b.step(np.clip(ob.tau_base + d, b.tau_min, b.tau_max))
        np.testing.assert_allclose(oa.tau_applied, np.clip(oa.tau_base + d, a.tau_min, a.tau_max), atol=1e-12)
        # b applied the previous step's tau_base + d: a different trajectory.
        assert not np.allclose(oa.q, ob.q)


def test_sim_static_grasp_stays_put():
    r = run_trial("sym2_intermediate_20N", 0, duration=0.9, tactile=False, overrides={"bench.profile": [[0.0, 0.0]]})
    after = r.t > 0.45
    assert r.pad_in_contact[-1, F1] and r.pad_in_contact[-1, F3]
    assert abs(r.displacement[-1]) < 1e-4
    assert np.linalg.norm(r.object_position[-1] - r.object_position[0]) < 2e-4
    assert not r.slipping[after].any()
    assert r.pad_normal_force[-1, F1] == pytest.approx(9.0, rel=0.1)


@pytest.mark.parametrize("factor, slips", [(0.8, False), (1.25, True)])
def test_sim_slips_only_above_mu_times_normal_force(factor, slips):
    mu = 0.8
    with Simulation("sym2_intermediate_20N", 0, tactile=False, overrides={"bench.profile": [[0.0, 0.0]]}) as sim:
        for _ in range(450):
            out = sim.step()
        total_fn = out.pad_array("normal_force").sum()
        load = factor * mu * total_fn
        sim._prof_t, sim._prof_f = np.array([0.45, 0.5, 5.0]), np.array([0.0, load, load])
        slipped = []
        for _ in range(450):
            out = sim.step()
            slipped.append(out.slipping)
        assert any(slipped[150:]) == slips, f"load {load:.2f} N vs mu*N = {mu * total_fn:.2f} N"
        if slips:
            assert out.displacement > 2e-3
        else:
            assert abs(out.displacement) < 5e-4


def test_sim_slip_velocity_matches_finite_differences():
    with Simulation(
        "sym2_intermediate_20N",
        0,
        tactile=False,
        overrides={"bench.profile": [[0.0, 0.0], [0.45, 0.0], [0.5, 22.0], [5.0, 22.0]]},
    ) as sim:
        rows = []
        for _ in range(800):
            out = sim.step()
            c = {x.pad: x for x in out.contacts}.get(F1)
            if c is None:
                continue
            o, _ = sim.physics.pad_frames([F1])
            rows.append((out.t, out.object_position.copy(), o[0].copy(), c.slip_velocity.copy(), c.normal.copy()))
    dt = sim.dt
    checked = 0
    for k in range(1, len(rows) - 1):
        t, _, _, v, n = rows[k]
        if t < 0.6 or np.linalg.norm(v) < 5e-3:
            continue
        v_obj = (rows[k + 1][1] - rows[k - 1][1]) / (2 * dt)
        v_pad = (rows[k + 1][2] - rows[k - 1][2]) / (2 * dt)
        rel = v_obj - v_pad
        rel -= np.dot(rel, n) * n
        np.testing.assert_allclose(v, rel, atol=5e-4 + 0.05 * np.linalg.norm(v))
        checked += 1
    assert checked > 50


def test_sim_same_seed_same_trial_in_lockstep():
    a = run_trial("tri_asym_10N", 7, duration=1.15)
    b = run_trial("tri_asym_10N", 7, duration=1.15)
    np.testing.assert_array_equal(a.object_position, b.object_position)
    np.testing.assert_array_equal(a.pad_normal_force, b.pad_normal_force)
    np.testing.assert_array_equal(a.pze, b.pze)
    np.testing.assert_array_equal(a.pzr, b.pzr)
    c = run_trial("tri_asym_10N", 8, duration=0.2)
    assert not np.array_equal(a.pze[: c.pze.shape[0]], c.pze)


def test_sim_pze_slip_energy_exceeds_static_grasp_energy():
    r = run_trial("sym2_intermediate_20N", 0, duration=1.5)
    onset = r.slip_onset(0.45)
    assert onset is not None
    t = r.pze_t
    for ch in (F1, F3):
        static = _band_energy(r.pze[(t > 0.65) & (t < 0.85), ch])
        slip = _band_energy(r.pze[(t > onset + 0.1) & (t < onset + 0.3), ch])
        assert slip > 10 * static, f"{PAD_NAMES[ch]}: slip {slip:.3g} vs static {static:.3g} V^2"


def test_sim_pze_finger_motion_without_slip_is_a_confounder():
    r = run_trial("manipulation_no_slip", 0, duration=0.95)
    assert not r.slipping[r.t > 0.45].any()
    t = r.pze_t
    ch = PAD_NAMES.index("f2_distal")
    quiet = _band_energy(r.pze[(t > 0.4) & (t < 0.6), ch])
    moving = _band_energy(r.pze[(t > 0.65) & (t < 0.85), ch])
    assert moving > 5 * quiet, f"moving {moving:.3g} vs quiet {quiet:.3g} V^2"


@pytest.mark.parametrize("u, s", [(0.0, 0.0), (0.003, -0.002), (-0.004, 0.0035)])
def test_sim_pzr_centroid_of_a_known_contact(u, s):
    pad = default_hand().pad
    synth = PzrSynth(PzrParams(noise=0.0, offset_spread=0.0, gain_spread=0.0, lag=0.0), pad, 0.029, seed=1)
    frame = synth.frame(0.0, {0: (np.array([u]), np.array([s]), np.array([5.0]))})
    cu, cs = centroid(frame[0], pad)
    assert abs(cu - u) < 3e-4 and abs(cs - s) < 3e-4
    assert frame[1:].max() == 0.0


def test_sim_pzr_centroid_lands_on_the_simulated_contact():
    with Simulation("tri_asym_10N", 0) as sim:
        last = None
        for _ in range(500):
            out = sim.step()
            if out.pzr is not None:
                last = out
        pad = sim.hand.pad
        for c in last.contacts:
            u, s = sim.pad_surface_coords(c.pad, c.position)
            got = centroid(last.pzr[c.pad], pad, threshold=3.0)
            assert got is not None, c.pad_name
            assert abs(got[0] - u) < 1e-3 and abs(got[1] - s) < 1e-3, (c.pad_name, got, (u, s))
        idle = [k for k in range(len(PAD_NAMES)) if k not in {c.pad for c in last.contacts}]
        assert last.pzr[idle].max() < 3.0


def test_sim_box_object_is_grasped_and_held():
    # 58 mm wide (x), 30 mm high (z, the intermediate pads only), 100 mm long (y, the axis).
    box = {
        "object.shape": "box",
        "object.size": [0.058, 0.03, 0.1],
        "bench.profile": [[0.0, 0.0], [0.5, 0.0], [0.6, 8.0]],
    }
    r = run_trial("sym2_intermediate_20N", 0, duration=0.9, tactile=False, overrides=box)
    assert set(np.flatnonzero(r.pad_in_contact[-1])) == {F1, F3}
    assert not r.slipping[r.t > 0.45].any() and abs(r.displacement[-1]) < 5e-4
    with pytest.raises(ValueError, match=r"object\.shape"):
        Simulation("sym2_intermediate_20N", 0, overrides={"object.shape": "sphere"})


def test_sim_controller_in_the_loop_stops_the_slip():
    """run_trial's controller hook: squeezing harder on truth slip arrests the 20 N load."""
    j = [JOINT_NAMES.index(n) for n in ("f1_j1", "f1_j2", "f3_j1", "f3_j2")]

    def squeeze(out):
        if not out.slipping and out.t < 1.0:
            return None
        tau = out.tau_base.copy()
        tau[j] *= 1.8
        return tau

    base = run_trial("sym2_intermediate_20N", 0, duration=1.6, tactile=False)
    ctrl = run_trial("sym2_intermediate_20N", 0, duration=1.6, tactile=False, controller=squeeze)
    assert base.slipping[-50:].all() and not ctrl.slipping[-50:].any()
    assert ctrl.displacement[-1] < 0.3 * base.displacement[-1]


def test_sim_friction_is_configurable_per_pad():
    """Halving both pads' friction factors halves the load the grasp holds."""
    half = {"hand.pad_friction": {"f1_intermediate": 0.5, "f3_intermediate": 0.5}}
    load = 0.7 * 0.8 * 18.0  # 70 % of the nominal capacity
    profile = {"bench.profile": [[0.0, 0.0], [0.45, 0.0], [0.5, load], [5.0, load]]}
    nominal = run_trial("sym2_intermediate_20N", 0, duration=0.8, tactile=False, overrides=profile)
    halved = run_trial("sym2_intermediate_20N", 0, duration=0.8, tactile=False, overrides={**profile, **half})
    assert not nominal.slipping[nominal.t > 0.45].any()
    assert halved.slipping[halved.t > 0.6].all()
    with pytest.raises(ValueError, match="unknown pad"):
        Simulation("sym2_intermediate_20N", 0, overrides={"hand.pad_friction": {"f9_tip": 1.0}})


def test_grip_reflex_delay_growth_hold_decay():
    from rsc_sim_bridge.upstream import GripReflex, ReflexParams

    p = ReflexParams(delay=0.005, rate=10.0, limit=0.5, hold=0.02, decay=5.0)
    r = GripReflex(p, 0.001, np.random.default_rng(0))
    gains = [r.step(k * 0.001, 0.1 <= k * 0.001 < 0.2) for k in range(400)]
    g = np.array(gains)
    assert np.all(g[:105] == 1.0)  # nothing before the slip is seen (delay 5 ms)
    assert g[110] > 1.0 and g[200] == pytest.approx(1.5)  # grows, capped at 1 + limit
    assert g[220] == pytest.approx(1.5)  # held after the slip
    assert g[260] < 1.5 and g[399] == pytest.approx(1.0)  # then decays back to 1
    with pytest.raises(ValueError, match="unknown keys"):
        ReflexParams.from_dict({"gain": 1.0})
    with pytest.raises(ValueError, match="rate"):
        ReflexParams.from_dict({"rate": -1.0})


def test_grip_reflex_false_triggers_are_seeded():
    from rsc_sim_bridge.upstream import GripReflex, ReflexParams

    p = ReflexParams(false_rate=20.0, rate=10.0, limit=1.0)
    runs = []
    for seed in (1, 1, 2):
        r = GripReflex(p, 0.001, np.random.default_rng(seed))
        runs.append([r.step(k * 0.001, False) for k in range(1000)])
    assert runs[0] == runs[1] and max(runs[0]) > 1.0  # squeezes without any slip, reproducibly
    assert runs[2] != runs[0]


@pytest.mark.parametrize("hz", [50.0, 60.0, 58.8])
def test_sim_mains_hum_has_the_frequency_asked_for(hz):
    """The hum is tabulated over whole steps; 60 Hz in 10-sample steps needs 3 periods (a
    table of one period rounded to 17 steps made 58.8 Hz), an odd 58.8 Hz falls back to that."""
    from rsc_sim_bridge.pze import PzeParams, PzeSynth

    synth = PzeSynth(PzeParams(hum_freq=hz), 1e-3, 0, np.ones(len(JOINT_NAMES)))
    table = synth._hum[:, :, 0].ravel()  # one pad's hum over one table, repeated while running
    x = np.tile(table, -(-100_000 // len(table)))[:100_000]  # 10 s at 10 kHz: 0.1 Hz bins
    peak = np.argmax(np.abs(np.fft.rfft(x * np.hanning(len(x))))) * 0.1
    assert peak == pytest.approx(hz if hz != 58.8 else 10_000 / 170, abs=0.1)
