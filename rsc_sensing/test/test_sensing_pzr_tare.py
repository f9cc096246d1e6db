"""The PzR taxel tare: offsets learned causally and taken off, bounded loss on a held contact."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rsc_description import JOINT_NAMES, PAD_NAMES, default_hand
from rsc_sensing.contact_config import ContactEstimatorConfig
from rsc_sensing.contact_estimation import ContactEstimator
from rsc_sensing.contact_synthetic import SyntheticContact, render_pad
from rsc_sensing.pad_load import PadLoadConfig, PadLoadTracker
from rsc_sensing.pzr_tare import TareConfig, TaxelTare

DT = 0.01  # 100 Hz, the PzR rate
PADS, TAXELS = 3, 64
ON_KPA = ContactEstimatorConfig.on_threshold_kpa  # the contact threshold the tared frames meet
PITCH = 0.002


def offsets(rng: np.random.Generator, rms: float, limit: float) -> np.ndarray:
    return np.clip(rms * rng.standard_normal((PADS, TAXELS)), -limit, limit)


@settings(max_examples=30, deadline=None)
@given(st.floats(0.0, 6.0), st.floats(0.0, 0.6), st.integers(0, 2**31))
def test_an_unloaded_taxel_is_tared_to_its_noise_whatever_its_offset(rms, noise, seed):
    """Offsets up to the bound, read noise up to twice the RSC pads' (the training's range):
    within a second the baseline is the offset to within the noise, and no tared frame of an
    unloaded pad ever reaches the contact threshold."""
    rng = np.random.default_rng(seed)
    cfg = TareConfig()
    off = offsets(rng, rms, cfg.max_offset_kpa)
    tare = TaxelTare(PADS, TAXELS, cfg)
    worst = 0.0
    for k in range(150):
        out = tare.update(k * DT, off + noise * rng.standard_normal(off.shape))
        worst = max(worst, float(out.max()))
        if k >= 100:
            assert np.abs(tare.baseline - off).max() <= 2.0 * noise + 1e-9
    assert worst < ON_KPA


@settings(max_examples=30, deadline=None)
@given(st.floats(0.0, 3.0), st.floats(0.0, 0.5), st.floats(20.0, 300.0), st.integers(0, 2**31))
def test_a_held_contact_is_never_learned_as_offset(rms, noise, pressure, seed):
    rng = np.random.default_rng(seed)
    cfg = TareConfig()
    off = offsets(rng, rms, cfg.max_offset_kpa)
    tare = TaxelTare(PADS, TAXELS, cfg)
    for k in range(50):  # the hand open: the offsets are learned
        tare.update(k * DT, off + noise * rng.standard_normal(off.shape))
    load = np.zeros((PADS, TAXELS))
    load[0, 20:30] = pressure
    hold = 100  # 1 s
    for k in range(50, 50 + hold):
        n = noise * rng.standard_normal(off.shape)
        out = tare.update(k * DT, off + load + n)
        beyond = tare.baseline[0, 20:30] - off[0, 20:30]  # what the tare takes beyond the offset
        assert (beyond <= cfg.rise_rate * DT + 2.0 * noise + 1e-9).all()  # not growing with the hold
        assert (out[0, 20:30] > pressure - cfg.deadband_kpa - cfg.rise_rate * DT - 7.0 * noise - 1e-9).all()


def test_a_pad_loaded_from_its_first_frames_passes_untared_until_it_lets_go():
    cfg = TareConfig()
    tare = TaxelTare(2, 4, cfg)
    loaded = np.array([[50.0, 50.0, 2.0, 0.0], [2.0, 0.0, 0.0, 0.0]])  # pad 0 in contact; 2 kPa offsets
    for k in range(20):
        out = tare.update(k * DT, loaded)
        np.testing.assert_array_equal(out[0], loaded[0])  # never taken for offsets
    assert out[1, 0] == pytest.approx(cfg.deadband_kpa)  # the other pad is tared from its first frame
    released = np.array([[0.0, 0.0, 2.0, 0.0], [2.0, 0.0, 0.0, 0.0]])
    for k in range(20, 60):  # it lets go: it starts, and learns its offsets within the settle time
        tare.update(k * DT, released)
    np.testing.assert_allclose(tare.baseline[0], [0.0, 0.0, 2.0, 0.0], atol=1e-3)
    out = tare.update(0.60, loaded)
    np.testing.assert_allclose(out[0], [50.0, 50.0, cfg.deadband_kpa, 0.0], atol=0.01)  # the whole load, tared


def test_an_offset_that_falls_is_followed_at_once_and_one_that_rises_at_the_rise_rate():
    cfg = TareConfig(smoothing=0.0, settle=0.0, deadband_kpa=0.0)
    tare = TaxelTare(1, 1, cfg)
    tare.update(0.0, np.array([[4.0]]))
    assert tare.update(0.01, np.array([[1.0]]))[0, 0] == pytest.approx(0.0)
    out = [tare.update(0.01 * k, np.array([[3.0]]))[0, 0] for k in range(2, 102)]
    assert out[0] == pytest.approx(2.0 - cfg.rise_rate * 0.01)
    assert out[-1] == pytest.approx(2.0 - cfg.rise_rate * 1.0)  # 1 s later: 0.5 kPa of the 2 kPa rise


@pytest.mark.parametrize("settle", [0.2, 0.0])
def test_a_first_frame_read_in_a_noise_dip_is_caught_up_within_the_settle_time(settle):
    cfg = TareConfig(smoothing=0.0, settle=settle, deadband_kpa=0.0)
    tare = TaxelTare(1, 1, cfg)
    tare.update(0.0, np.array([[1.0 - 1.5]]))  # the offset is 1 kPa; the first reading 1.5 below it
    for k in range(1, 21):  # 0.2 s
        out = tare.update(k * DT, np.array([[1.0]]))
    if settle:
        assert tare.baseline[0, 0] == pytest.approx(1.0) and out[0, 0] == pytest.approx(0.0)
    else:  # at the rise rate alone, still 1.4 kPa low after 0.2 s
        assert tare.baseline[0, 0] == pytest.approx(-0.5 + cfg.rise_rate * 0.2)


def test_a_pad_not_read_keeps_its_baseline_and_passes_unchanged():
    tare = TaxelTare(2, 2, TareConfig(deadband_kpa=0.0))
    tare.update(0.0, np.array([[1.0, 1.0], [2.0, 2.0]]))
    frame = np.array([[np.nan, np.nan], [2.0, 2.0]])
    out = tare.update(0.01, frame, known=np.array([False, True]))
    assert np.isnan(out[0]).all() and out[1] == pytest.approx([0.0, 0.0])
    np.testing.assert_allclose(tare.baseline[0], [1.0, 1.0])
    # A pad first read late starts its baseline then.
    late = TaxelTare(2, 1, TareConfig(deadband_kpa=0.0))
    late.update(0.0, np.array([[0.0], [0.0]]), known=np.array([True, False]))
    assert late.baseline[1, 0] == 0.0
    assert late.update(0.01, np.array([[0.0], [3.0]]))[1, 0] == 0.0


def test_reset_forgets_and_the_tare_can_be_turned_off():
    tare = TaxelTare(1, 1, TareConfig(deadband_kpa=0.0))
    tare.update(0.0, np.array([[3.0]]))
    tare.reset()
    assert tare.baseline[0, 0] == 0.0
    assert tare.update(0.0, np.array([[1.0]]))[0, 0] == 0.0  # started again from this frame
    off = TaxelTare(1, 1, TareConfig(max_offset_kpa=0.0))
    for k in range(5):
        assert off.update(k * DT, np.array([[3.0]]))[0, 0] == 3.0
    with pytest.raises(ValueError, match="shape"):
        off.update(1.0, np.zeros((2, 1)))
    for bad in ({"max_offset_kpa": -1.0}, {"rise_rate": float("nan")}, {"smoothing": -0.1}, {"max_gap": float("inf")},
                {"settle": -1.0}, {"settle_rise_rate": float("nan")}, {"loaded_kpa": -1.0}, {"deadband_kpa": -1.0}):
        with pytest.raises(ValueError, match="tare"):
            TareConfig(**bad)


def test_a_calibrated_pad_passes_unchanged_and_a_drifted_one_keeps_at_most_the_deadband():
    rng = np.random.default_rng(3)
    cfg = TareConfig()
    off = np.clip(0.3 * rng.standard_normal((PADS, TAXELS)), -0.6, 0.6)  # the RSC pads' calibration
    off[1] = 4.0  # a drifted pad
    tare = TaxelTare(PADS, TAXELS, cfg)
    for k in range(100):
        frame = off + 0.05 * rng.standard_normal(off.shape)
        out = tare.update(k * DT, frame)
        np.testing.assert_array_equal(out[[0, 2]], frame[[0, 2]])  # bit for bit: what the model was trained on
    assert np.all(np.abs(out[1]) <= cfg.deadband_kpa + 0.2)


def drifted_pad(level: float) -> np.ndarray:
    """An untouched 8 x 8 pad whose taxels read ``level`` kPa of offset in a checkerboard."""
    p = np.zeros((8, 8))
    p[::2, ::2] = level
    return p


@pytest.mark.parametrize("tared", [True, False])
def test_a_drifted_pad_is_neither_a_contact_nor_load_for_the_detector(tared):
    cfg = PadLoadConfig() if tared else PadLoadConfig(tare=TareConfig(max_offset_kpa=0.0))
    tr = PadLoadTracker(2, cfg)
    for k in range(10):
        p = np.stack([drifted_pad(8.0).ravel(), np.zeros(64)])  # pad 0: 8 kPa offsets (> on threshold)
        ld = tr.update(k * DT, p, PITCH)
    if tared:
        assert not ld.contact[0] and not ld.recent[0] and ld.force[0] == 0.0
    else:  # what the tare is for: without it, a phantom contact with load
        assert ld.contact[0] and ld.force[0] > 0.1


@pytest.mark.parametrize("tared", [True, False])
def test_a_drifted_pad_is_no_contact_for_the_estimator_and_a_real_one_still_is(tared):
    est = ContactEstimator(config=ContactEstimatorConfig(tare_max_kpa=7.0 if tared else 0.0))
    lim = default_hand().joint_limits()
    q = np.array([0.5 * (lim[n][0] + lim[n][1]) for n in JOINT_NAMES])
    contact = render_pad(est.hand.pad, [SyntheticContact(0.0, 0.0, 2.0, 0.0015)])
    for k in range(10):
        frame = {n: np.zeros((8, 8)) for n in PAD_NAMES}
        frame["f1_distal"] = drifted_pad(8.0)
        frame["f2_distal"] = drifted_pad(8.0) + (contact if k >= 5 else 0.0)
        est.update(frame, q, k * DT)
    found = [c.pad_name for c in est.pad_contacts]
    if tared:
        assert found == ["f2_distal"]  # the one real contact, once
    else:  # every drifted taxel is a contact of its own
        assert set(found) == {"f1_distal", "f2_distal"} and found.count("f1_distal") > 1
