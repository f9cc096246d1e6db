"""Contact estimation core: sub-taxel location on the curved pad, blobs, edges, hysteresis,
bad inputs, and the kinematics against Pinocchio itself."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rsc_description import JOINT_NAMES, PAD_NAMES, default_hand, urdf_path
from rsc_sensing.blob_fit import blob_confidence, log_parabola_peaks
from rsc_sensing.contact_config import ContactEstimatorConfig
from rsc_sensing.contact_estimation import ContactEstimator
from rsc_sensing.contact_synthetic import SyntheticContact, render_pad
from rsc_sensing.pad_blobs import PadBlobFinder

HAND = default_hand()
#: For synthetic frames loaded from the first one: the tare would take that load for the
#: zero (the tare is tested in test_sensing_pzr_tare.py).
NO_TARE = ContactEstimatorConfig(tare_max_kpa=0.0)
PAD = HAND.pad
CFG = ContactEstimatorConfig()


def finder(**kw: object) -> PadBlobFinder:
    return PadBlobFinder(PAD, ContactEstimatorConfig(**kw))


def error_mm(c, u: float, s: float) -> float:
    return float(np.linalg.norm(c.position_pad - PAD.surface_point(u, s)) * 1e3)


def angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    return math.degrees(math.acos(min(1.0, abs(float(np.dot(a, b))) / (np.linalg.norm(a) * np.linalg.norm(b)))))


def q_mid() -> np.ndarray:
    lim = HAND.joint_limits()
    return np.array([0.5 * (lim[n][0] + lim[n][1]) for n in JOINT_NAMES])


# -- a single known contact ----------------------------------------------------------------


# Taxel centres, half-pitch and quarter-pitch offsets, both signs, across the interior.
PLACES = [(0.0, 0.0), (0.001, 0.0), (-0.0005, 0.0015), (0.003, -0.0025), (-0.004, 0.0035), (0.0025, 0.0045)]


@pytest.mark.parametrize(("u", "s"), PLACES)
@pytest.mark.parametrize(("shape", "size"), [("gaussian", 0.0012), ("gaussian", 0.002), ("hertz", 0.003)])
def test_single_contact_is_located_sub_millimetre(u, s, shape, size):
    p = render_pad(PAD, [SyntheticContact(u, s, 2.0, size, shape)])
    contacts, held = finder().find(p, 0, "f1_distal")
    assert len(contacts) == 1
    c = contacts[0]
    assert c.edge in ("", "corrected")  # strong, wide footprints reach the border taxels
    assert error_mm(c, u, s) < 0.15, (c.u, c.s, c.edge)
    assert angle_deg(c.normal_pad, PAD.surface_normal(s)) < 0.8
    assert held == c.taxels and held.bit_count() == c.n_taxels


def test_single_contact_with_sensor_noise_stays_sub_millimetre():
    rng = np.random.default_rng(7)
    errs = []
    for _ in range(200):
        u, s = rng.uniform(-0.004, 0.004, 2)
        p = render_pad(PAD, [SyntheticContact(u, s, rng.uniform(0.5, 4.0), 0.0015)], noise_kpa=0.5, rng=rng)
        contacts, _ = finder().find(p, 0)
        assert len(contacts) == 1
        errs.append(error_mm(contacts[0], u, s))
    assert np.median(errs) < 0.1 and max(errs) < 0.5


@settings(derandomize=True, max_examples=60, deadline=None)
@given(
    u=st.floats(-0.0045, 0.0045),
    s=st.floats(-0.0045, 0.0045),
    force=st.floats(0.3, 10.0),
    size=st.floats(0.001, 0.0025),
)
def test_property_interior_location_error_below_quarter_mm(u, s, force, size):
    contacts, _ = finder().find(render_pad(PAD, [SyntheticContact(u, s, force, size)]), 0)
    assert len(contacts) == 1
    assert error_mm(contacts[0], u, s) < 0.25


def test_point_is_on_the_curved_surface_not_inside_it():
    u, s = 0.0, 0.0045  # far across the arc: the chord average sags inside the pad
    p = render_pad(PAD, [SyntheticContact(u, s, 3.0, 0.002)])
    c = finder().find(p, 0)[0][0]
    axis = np.array([c.position_pad[0], 0.0, -PAD.radius])
    assert np.linalg.norm(c.position_pad - axis) == pytest.approx(PAD.radius, abs=1e-12)
    np.testing.assert_allclose(c.normal_pad, PAD.surface_normal(c.s), atol=1e-12)
    # A Cartesian average of the taxel centres (what the estimator must not do) falls inside.
    tu, ts = PAD.taxel_uv()
    pts = PAD.surface_point(tu, ts).reshape(-1, 3)
    w = np.where(p.ravel() >= CFG.off_threshold_kpa, p.ravel(), 0.0)
    cart = (w[:, None] * pts).sum(axis=0) / w.sum()
    assert np.linalg.norm(cart - np.array([cart[0], 0.0, -PAD.radius])) < PAD.radius - 1e-4
    assert error_mm(c, u, s) < 0.5 * np.linalg.norm(cart - PAD.surface_point(u, s)) * 1e3


def test_area_pressure_and_force_estimate():
    p = render_pad(PAD, [SyntheticContact(0.0005, -0.0005, 2.5, 0.0015)])
    c = finder().find(p, 0)[0][0]
    active = p >= CFG.off_threshold_kpa
    assert c.n_taxels == int(active.sum())
    assert c.area == pytest.approx(active.sum() * PAD.pitch**2)
    assert c.pressure_sum == pytest.approx(p[active].sum())
    assert c.force_estimate == pytest.approx(c.pressure_sum * PAD.pitch**2 * 1e3)
    # Only the tails below the off threshold are missing from the estimate.
    assert 0.9 * 2.5 < c.force_estimate <= 2.5
    assert c.peak_kpa == pytest.approx(p.max())
    assert c.confidence == pytest.approx(blob_confidence(c.peak_kpa, c.n_taxels, "", CFG)) and c.confidence > 0.9


# -- two blobs, edges ------------------------------------------------------------------------


def test_two_separated_blobs_are_two_contacts():
    truth = [(-0.004, -0.004), (0.003, 0.0035)]
    p = render_pad(PAD, [SyntheticContact(u, s, 1.5, 0.0011) for u, s in truth])
    contacts, held = finder().find(p, 0)
    assert len(contacts) == 2
    assert contacts[0].taxels & contacts[1].taxels == 0
    assert held == contacts[0].taxels | contacts[1].taxels
    for c in contacts:
        err = min(error_mm(c, u, s) for u, s in truth)
        assert err < 0.3
    assert {round(c.u * 1e3) for c in contacts} == {-4, 3}


def test_weak_second_blob_below_on_threshold_is_not_a_contact():
    p = render_pad(PAD, [SyntheticContact(-0.004, -0.004, 2.0, 0.0012), SyntheticContact(0.004, 0.004, 0.08, 0.0012)])
    assert 3.0 < p[4:, 4:].max() < 6.0
    contacts, _ = finder().find(p, 0)
    assert len(contacts) == 1 and contacts[0].u < 0


@pytest.mark.parametrize(
    ("u", "s"),
    [(0.0068, 0.0), (-0.0072, 0.001), (0.0, 0.0075), (0.002, -0.0068), (0.0066, -0.0066)],
)
def test_contact_near_the_edge_is_corrected_for_truncation(u, s):
    p = render_pad(PAD, [SyntheticContact(u, s, 2.0, 0.0015)])
    corrected = finder().find(p, 0)[0]
    plain = finder(edge_correction=False).find(p, 0)[0]
    assert len(corrected) == 1 and len(plain) == 1
    assert corrected[0].edge == "corrected" and plain[0].edge == "uncorrected"
    e_corr, e_plain = error_mm(corrected[0], u, s), error_mm(plain[0], u, s)
    assert e_corr < 0.3, e_corr
    assert e_corr < e_plain  # the centroid of a cut footprint is pulled toward the centre
    assert corrected[0].confidence < 1.0


def test_blob_reaching_the_border_with_a_negligible_tail_keeps_its_centroid():
    # Hertzian disc of 3 mm radius centred 3.8 mm from the pad centre: its rim just reaches
    # the border taxel, nothing of it is cut.
    p = render_pad(PAD, [SyntheticContact(0.0038, 0.0, 3.0, 0.003, "hertz")])
    assert p[-1].max() >= CFG.off_threshold_kpa and p[-1].sum() < 0.2 * p.sum(axis=1).max()
    c = finder().find(p, 0)[0][0]
    assert c.edge == ""
    assert error_mm(c, 0.0038, 0.0) < 0.1
    with pytest.raises(ValueError, match="edge_ratio"):
        ContactEstimatorConfig(edge_ratio=1.5)


def test_edge_fit_impossible_keeps_centroid_flagged_uncorrected():
    p = np.zeros((PAD.rows, PAD.cols))
    p[0, 3] = 20.0  # a single border taxel: no three-sample profile along the rows
    c = finder().find(p, 0)[0][0]
    assert c.edge == "uncorrected"
    assert c.u == pytest.approx(-3.5 * PAD.pitch) and c.s == pytest.approx(-0.5 * PAD.pitch)
    assert c.confidence == pytest.approx(blob_confidence(20.0, 1, "uncorrected", CFG))


def test_log_parabola_recovers_gaussian_peak_beyond_last_sample():
    x = np.arange(8.0)
    m = np.exp(-0.5 * ((x - 7.3) / 1.1) ** 2)[None, :]
    assert log_parabola_peaks(m)[0] == pytest.approx(7.3)
    flat = np.ones((1, 8))
    assert np.isnan(log_parabola_peaks(flat)[0])


# -- hysteresis -------------------------------------------------------------------------------


def test_hysteresis_makes_on_the_frame_above_on_and_breaks_on_the_frame_below_off():
    est = ContactEstimator(config=NO_TARE)  # loaded from the first frame
    q = q_mid()
    # Peak pressure of a centred 1.5 mm Gaussian is proportional to the force.
    k = render_pad(PAD, [SyntheticContact(0.0, 0.0, 1.0, 0.0015)]).max()
    peaks = [1.0, 4.0, 5.9, 6.1, 20.0, 5.0, 3.5, 3.1, 2.9, 2.0, 5.5, 6.5]
    expect = [False, False, False, True, True, True, True, True, False, False, False, True]
    seen = []
    for i, pk in enumerate(peaks):
        frame = {n: np.zeros((8, 8)) for n in PAD_NAMES}
        frame["f2_intermediate"] = render_pad(PAD, [SyntheticContact(0.0, 0.0, pk / k, 0.0015)])
        out = est.update(frame, q, 0.01 * i)
        assert est.dropped == {}
        seen.append(len(out) == 1)
    assert seen == expect


def test_held_contact_that_moves_stays_held_and_new_weak_blob_does_not_make():
    f = finder()
    strong = render_pad(PAD, [SyntheticContact(-0.002, 0.0, 1.0, 0.0015)])
    contacts, held = f.find(strong, 0)
    assert len(contacts) == 1
    # Weak (peak between off and on), one taxel further: overlaps the held blob -> held.
    weak = render_pad(PAD, [SyntheticContact(0.0, 0.0, 1.0, 0.0015)])
    weak *= 5.0 / weak.max()
    assert len(f.find(weak, held)[0]) == 1
    # The same weak footprint with no history is not a contact.
    assert f.find(weak, 0)[0] == []
    # Far away from the held blob: not held.
    far = render_pad(PAD, [SyntheticContact(0.006, 0.006, 1.0, 0.0012)])
    far *= 5.0 / far.max()
    assert f.find(far, held)[0] == []


def test_a_time_gap_forgets_the_hysteresis_state():
    est = ContactEstimator(config=ContactEstimatorConfig(reset_after=0.2, tare_max_kpa=0.0))
    q = q_mid()
    base = render_pad(PAD, [SyntheticContact(0.0, 0.0, 1.0, 0.0015)])
    frame = {n: np.zeros((8, 8)) for n in PAD_NAMES}
    frame["f3_distal"] = base * (20.0 / base.max())
    assert len(est.update(frame, q, 1.0)) == 1
    frame["f3_distal"] = base * (5.0 / base.max())
    assert len(est.update(frame, q, 1.01)) == 1  # held
    assert est.update(frame, q, 1.5) == []  # gap > reset_after: must make again
    frame["f3_distal"] = base * (20.0 / base.max())
    assert len(est.update(frame, q, 1.51)) == 1
    frame["f3_distal"] = base * (5.0 / base.max())
    assert est.update(frame, q, 1.2) == []  # time went backwards (a replayed bag)


# -- bad inputs ------------------------------------------------------------------------------


def good_frame() -> dict[str, np.ndarray]:
    frame = {n: np.zeros((8, 8)) for n in PAD_NAMES}
    for n, (u, s) in zip(PAD_NAMES, [(0.001, 0.0), (0.0, 0.002), (-0.001, -0.001)] * 4, strict=True):
        frame[n] = render_pad(PAD, [SyntheticContact(u, s, 2.0, 0.0015)])
    return frame


def test_bad_pads_are_dropped_with_reasons_and_the_rest_still_estimated():
    est = ContactEstimator()
    frame: dict[str, object] = dict(good_frame())
    del frame["f1_proximal"]
    frame["f2_distal"] = np.ones(63)
    frame["f3_proximal"] = np.ones((8, 9))
    nan = np.array(frame["f4_distal"], dtype=float)
    nan[2, 5] = np.nan
    frame["f4_distal"] = nan
    inf = np.array(frame["f4_proximal"], dtype=float)
    inf[0, 0] = np.inf
    frame["f4_proximal"] = inf
    frame["f9_distal"] = np.zeros((8, 8))
    frame["f3_distal"] = ["x"] * 64
    frame["f1_distal"] = np.asarray(frame["f1_distal"]).ravel()  # flat layout, mixed with (8, 8)
    out = est.update(frame, q_mid(), 0.0)
    assert set(est.dropped) == {
        "f1_proximal", "f2_distal", "f3_proximal", "f3_distal", "f4_distal", "f4_proximal", "f9_distal"
    }
    assert "not an array of numbers" in est.dropped["f3_distal"]
    assert "missing" in est.dropped["f1_proximal"]
    assert "wrong size" in est.dropped["f2_distal"] and "(63,)" in est.dropped["f2_distal"]
    assert "wrong size" in est.dropped["f3_proximal"]
    assert "non-finite" in est.dropped["f4_distal"] and "index 21" in est.dropped["f4_distal"]
    assert "non-finite" in est.dropped["f4_proximal"]
    assert "unknown pad" in est.dropped["f9_distal"]
    assert {c.pad_name for c in out} == set(PAD_NAMES) - set(est.dropped)
    # The flat layout (rows * cols,) is accepted as well.
    frame2 = {n: np.asarray(v).ravel() for n, v in good_frame().items()}
    assert len(est.update(frame2, q_mid(), 0.01)) == 12 and est.dropped == {}
    # One NaN among pads of a uniform layout (the one-call conversion path).
    frame3 = good_frame()
    frame3["f2_distal"][0, 0] = np.nan
    assert len(est.update(frame3, q_mid(), 0.02)) == 11
    assert list(est.dropped) == ["f2_distal"] and "non-finite" in est.dropped["f2_distal"]


@pytest.mark.parametrize(
    ("q", "reason"),
    [(None, "stale joint state: test"), (np.zeros(13), "bad joint positions"), (np.full(14, np.nan), "non-finite")],
)
def test_unusable_joint_positions_drop_every_pad_but_detection_state_advances(q, reason):
    est = ContactEstimator(config=NO_TARE)  # loaded from the first frame
    frame = good_frame()
    assert est.update(frame, q, 0.0, q_problem="stale joint state: test") == []
    assert set(est.dropped) == set(PAD_NAMES)
    assert all(reason in r for r in est.dropped.values())
    assert len(est.pad_contacts) == 12  # detected, only not placed in the palm frame
    # Next frame with good joints and only held-level pressure: contacts are held.
    weak = {n: v * (5.0 / v.max()) for n, v in frame.items()}
    assert len(est.update(weak, q_mid(), 0.01)) == 12


def test_config_refuses_bad_thresholds():
    with pytest.raises(ValueError, match="off_threshold_kpa <= on_threshold_kpa"):
        ContactEstimatorConfig(on_threshold_kpa=2.0, off_threshold_kpa=3.0)
    with pytest.raises(ValueError, match="0 < off"):
        ContactEstimatorConfig(off_threshold_kpa=0.0)
    with pytest.raises(ValueError, match="finite"):
        ContactEstimatorConfig(on_threshold_kpa=math.inf)
    with pytest.raises(ValueError, match="frame time"):
        ContactEstimator().update({}, None, math.nan)


# -- kinematics ------------------------------------------------------------------------------


def test_palm_frame_position_and_normal_match_pinocchio_directly():
    model = pin.buildModelFromUrdf(str(urdf_path()))
    data = model.createData()
    rng = np.random.default_rng(3)
    lim = HAND.joint_limits()
    lo = np.array([lim[n][0] for n in JOINT_NAMES])
    hi = np.array([lim[n][1] for n in JOINT_NAMES])
    est = ContactEstimator()
    frame = good_frame()
    for k in range(5):
        q = rng.uniform(lo, hi)
        out = est.update(frame, q, 0.01 * k)
        assert len(out) == 12
        pin.framesForwardKinematics(model, data, q)
        for c in out:
            oMp = data.oMf[model.getFrameId(f"{c.pad_name}_pad")]
            np.testing.assert_allclose(c.position, oMp.act(c.pad.position_pad), atol=1e-12)
            np.testing.assert_allclose(c.normal, oMp.rotation @ c.pad.normal_pad, atol=1e-12)
            assert np.linalg.norm(c.normal) == pytest.approx(1.0)
            oMl = data.oMf[model.getFrameId(c.link)]
            np.testing.assert_allclose(oMl.act(c.pad_position), c.position, atol=1e-12)


def test_straight_fingers_normals_point_at_the_palm_axis():
    est = ContactEstimator()
    frame = {n: np.zeros((8, 8)) for n in PAD_NAMES}
    for n in PAD_NAMES:
        frame[n] = render_pad(PAD, [SyntheticContact(0.0, 0.0, 2.0, 0.0015)])
    for c in est.update(frame, np.zeros(14), 0.0):
        radial = -c.position[:2] / np.linalg.norm(c.position[:2])
        np.testing.assert_allclose(c.normal[:2], radial, atol=1e-6)
        assert abs(c.normal[2]) < 1e-6


# -- first-order taxel response ----------------------------------------------------------------


def lagged(frames: list[np.ndarray], dt: float, tau: float) -> list[np.ndarray]:
    """What a first-order sensor (time constant tau) sampled every dt reads for ``frames``."""
    a = 1.0 - math.exp(-dt / tau)
    state = np.zeros_like(frames[0])
    out = []
    for f in frames:
        state = state + a * (f - state)
        out.append(state.copy())
    return out


def test_response_time_compensation_sees_the_break_in_the_first_frame():
    dt, tau = 0.01, 0.005
    contact = render_pad(PAD, [SyntheticContact(0.001, -0.001, 8.0, 0.0025)])
    ideal = [contact] * 5 + [np.zeros_like(contact)] * 4 + [contact] * 3
    readings = lagged(ideal, dt, tau)
    q = q_mid()

    def detections(response_time: float) -> list[bool]:
        est = ContactEstimator(config=ContactEstimatorConfig(response_time=response_time, tare_max_kpa=0.0))
        seen = []
        for i, r in enumerate(readings):
            frame = {n: np.zeros((8, 8)) for n in PAD_NAMES}
            frame["f4_intermediate"] = r
            seen.append(len(est.update(frame, q, i * dt)) == 1)
        return seen

    truth = [bool(f.any()) for f in ideal]
    assert detections(tau) == truth
    plain = detections(0.0)
    assert plain[5] and not plain[7]  # the decaying reading still looks like a contact
    # Compensated location equals the ideal frame's (the inverse is exact).
    est = ContactEstimator(config=ContactEstimatorConfig(response_time=tau, tare_max_kpa=0.0))
    frames = [{n: np.zeros((8, 8)) for n in PAD_NAMES} for _ in range(3)]
    for f, r in zip(frames, readings[:3], strict=True):
        f["f4_intermediate"] = r
    out = [est.update(f, q, i * dt) for i, f in enumerate(frames)]
    ref = finder().find(contact, 0)[0][0]
    assert out[2][0].pad.u == pytest.approx(ref.u, abs=1e-9) and out[2][0].pad.s == pytest.approx(ref.s, abs=1e-9)
    assert out[2][0].pressure_sum == pytest.approx(ref.pressure_sum, rel=1e-9)
    with pytest.raises(ValueError, match="response_time"):
        ContactEstimatorConfig(response_time=-1.0)
