"""Pad loads from PzR frames (rsc_sensing.pad_load): force, contact hysteresis, hold, rate."""

from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rsc_sensing.pad_load import PadLoadConfig, PadLoadTracker, pad_force, read_pads, track
from rsc_sensing.pzr_tare import TareConfig

PITCH = 0.002
#: For frames loaded from the first one: the tare would take that load for the zero
#: (tested in test_sensing_pzr_tare.py and below).
NO_TARE = TareConfig(max_offset_kpa=0.0)
N = 64


def frame(peaks: dict[int, float], pads: int = 3) -> np.ndarray:
    """Pressures (pads, 64) [kPa]: one taxel of each listed pad at its peak, others 0.5 kPa of offset."""
    p = np.full((pads, N), 0.5)
    for i, v in peaks.items():
        p[i, 27] = v
    return p


def test_force_integrates_only_the_taxels_above_the_off_threshold():
    p = frame({0: 10.0})
    p[1, :4] = 2.9  # below 3 kPa: offset and noise, not load
    f = pad_force(p, PITCH)
    assert f[0] == pytest.approx(10.0 * 1e3 * PITCH**2)  # 0.04 N
    assert f[1] == 0.0 and f[2] == 0.0


def test_contact_has_hysteresis_and_recent_holds_after_release():
    cfg = PadLoadConfig(on_kpa=6.0, off_kpa=3.0, hold=0.03, tare=NO_TARE)  # loaded from the first frame
    tr = PadLoadTracker(3, cfg)
    assert not tr.update(0.00, frame({0: 5.0}), PITCH).contact[0]  # below on: not yet
    assert tr.update(0.01, frame({0: 7.0}), PITCH).contact[0]  # makes
    ld = tr.update(0.02, frame({0: 4.0}), PITCH)  # between off and on: still touching
    assert ld.contact[0] and ld.recent[0]
    ld = tr.update(0.03, frame({0: 1.0}), PITCH)  # breaks
    assert not ld.contact[0] and ld.recent[0]
    assert tr.update(0.05, frame({}), PITCH).recent[0]  # 20 ms after: still recent
    assert not tr.update(0.07, frame({}), PITCH).recent[0]  # 40 ms after: gated
    assert not tr.update(0.08, frame({}), PITCH).recent[1]  # a pad that never touched


def test_rate_is_the_force_change_over_the_stamp_step_and_zero_after_a_gap():
    tr = PadLoadTracker(3, PadLoadConfig(tare=NO_TARE))
    tr.update(0.00, frame({0: 10.0}), PITCH)
    ld = tr.update(0.01, frame({0: 20.0}), PITCH)
    assert ld.rate[0] == pytest.approx(10.0 * 1e3 * PITCH**2 / 0.01, rel=1e-5)
    assert tr.update(0.20, frame({0: 40.0}), PITCH).rate[0] == 0.0  # 190 ms gap > max_gap


def test_a_pad_not_read_keeps_its_load_and_is_never_gated_out():
    tr = PadLoadTracker(3, PadLoadConfig(tare=NO_TARE))  # loaded from the first frame
    tr.update(0.00, frame({0: 10.0}), PITCH)
    p = frame({})
    p[0] = np.nan  # a broken reading on pad 0
    known = np.array([False, True, True])
    ld = tr.update(0.01, p, PITCH, known)
    assert ld.force[0] == pytest.approx(10.0 * 1e3 * PITCH**2) and ld.rate[0] == 0.0
    assert ld.recent[0] and ld.contact[0]
    assert not ld.recent[1]
    with pytest.raises(ValueError, match="not finite"):
        tr.update(0.02, p, PITCH)  # the same NaN on a pad said to be read


@settings(max_examples=50, deadline=None)
@given(st.lists(st.floats(0.0, 300.0), min_size=5, max_size=40), st.integers(1, 5))
def test_streaming_equals_the_whole_recording(peaks, pads):
    """One frame at a time gives exactly what track() gives (training and the node agree)."""
    stamps = np.arange(len(peaks)) * 0.01
    p = np.stack([frame({i: v for i in range(pads)}, pads) for v in peaks])
    whole = track(stamps, p, PITCH)
    tr = PadLoadTracker(pads)
    for k, t in enumerate(stamps):
        one = tr.update(t, p[k], PITCH)
        for a, b in zip((one.force, one.rate, one.recent), (whole[k].force, whole[k].rate, whole[k].recent), strict=True):
            assert np.array_equal(a, b)
        assert np.isfinite(one.features()).all() and one.features().shape == (pads, 3)


def test_read_pads_names_every_refusal():
    def pad(name, rows=8, cols=8, pitch=PITCH, values=None):
        return SimpleNamespace(pad_name=name, rows=rows, cols=cols, pitch=pitch,
                               pressures=values if values is not None else [1.0] * rows * cols)

    ok, bad = read_pads(
        [pad("a"), pad("b"), pad("b"), pad("zz"), pad("c", rows=4), pad("d", pitch=0.003),
         pad("e", values=[float("nan")] * 64)],
        ["a", "b", "c", "d", "e"], 8, 8, PITCH,
    )
    assert list(ok) == ["a"]
    assert bad["b"] == "duplicate pad in the frame"
    assert "unknown pad name" in bad["zz"]
    assert "wrong size" in bad["c"] and "pitch" in bad["d"] and "non-finite" in bad["e"]


def test_config_refuses_contradicting_thresholds():
    with pytest.raises(ValueError, match="off_kpa <= on_kpa"):
        PadLoadConfig(on_kpa=2.0, off_kpa=3.0)
