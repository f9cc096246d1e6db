"""The noise-floor monitor: a floor far outside the training's is reported, with pad and
band; the trained noise, a slip-long burst and a restart are not."""

from __future__ import annotations

import numpy as np
import pytest

from rsc_sensing.pze_features import FeatureConfig, extract_all, frames_to_arrays
from rsc_slip_detector.input_range import FloorMonitor, FloorRanges, training_level_ranges

CFG = FeatureConfig(num_channels=3)
BANDS = ["30-300 Hz", "300-600 Hz", "600-1200 Hz", "1200-2500 Hz"]
PADS = ["a", "b", "c"]


def _energies(rms: np.ndarray, seconds: float = 1.5, seed: int = 0, burst: tuple[float, float] | None = None):
    n = round(seconds * CFG.sample_rate)
    x = np.random.default_rng(seed).normal(0.0, 1.0, (n, 3)) * rms
    if burst is not None:  # a slip-like broadband burst, 30x the noise
        a, b = (round(t * CFG.sample_rate) for t in burst)
        x[a:b] *= 30.0
    return frames_to_arrays(extract_all(x, CFG))["log_energy"]


@pytest.fixture(scope="module")
def ranges() -> FloorRanges:
    # Training: amplifier noise 0.75-6 mV rms (x0.5-x4 of 1.5 mV), every pad.
    trials = [_energies(np.full(3, rms), seed=k) for k, rms in enumerate(np.geomspace(0.75e-3, 6e-3, 8))]
    return training_level_ranges(trials, CFG.hop_s)


def _run(ranges, le, **kw):
    mon = FloorMonitor(ranges, CFG.hop_s, **kw)
    seen = []
    for frame in le:
        mon.update(frame)
        seen.append(mon.state.copy())
    return mon, np.array(seen)


def test_trained_noise_and_a_slip_burst_are_inside(ranges):
    for rms in (0.8e-3, 1.5e-3, 5.5e-3):
        mon, seen = _run(ranges, _energies(np.full(3, rms), seed=99, burst=(0.8, 0.9)))
        assert not seen.any() and not mon.outside and mon.findings(PADS, BANDS) == []


def test_a_floor_far_above_or_below_is_reported_with_its_pad_and_band(ranges):
    # Pad a at 10x the highest trained noise (+2 decades), pad b dead (ADC noise only), c normal.
    mon, seen = _run(ranges, _energies(np.array([60e-3, 1e-5, 1.5e-3]), seed=7))
    assert mon.outside
    assert np.all(mon.state[0] == 1) and np.all(mon.state[1] == -1) and np.all(mon.state[2] == 0)
    first = np.argmax(seen[:, 0, 0] != 0)
    # Judged from the frame after settling, reported once held for hold_s (0-based frame index).
    assert first == ranges.settle_frames + mon.hold_frames - 1
    lines = mon.findings(PADS, BANDS)
    assert len(lines) == 2 and lines[0].startswith("PzE noise level of a outside the training's: 30-300 Hz ")
    assert "decades above" in lines[0] and "decades below" in lines[1]
    assert float(lines[0].split("30-300 Hz ")[1].split(" ")[0]) == pytest.approx(2.0, abs=0.3)


def test_reported_until_back_inside_for_the_hold_and_reset_forgets(ranges):
    loud = _energies(np.full(3, 60e-3), seed=3)
    mon, _ = _run(ranges, loud)
    assert mon.outside
    mon.reset()
    assert not mon.outside and np.isnan(mon.level).all()
    for frame in _energies(np.full(3, 1.5e-3), seed=4):  # after a restart on normal noise
        mon.update(frame)
    assert not mon.outside
    # Without a restart the floor falls at once to the quieter noise: cleared after the hold.
    mon, _ = _run(ranges, np.concatenate([loud, _energies(np.full(3, 1.5e-3), seed=5)]))
    assert not mon.outside


def test_ranges_round_trip_and_bad_input_is_refused(ranges):
    assert FloorRanges.from_dict(ranges.to_dict()).settle_frames == ranges.settle_frames
    np.testing.assert_allclose(FloorRanges.from_dict(ranges.to_dict()).high, ranges.high, atol=1e-4)
    with pytest.raises(ValueError, match="low <= high"):
        FloorRanges.from_dict({**ranges.to_dict(), "low": ranges.to_dict()["high"], "high": ranges.to_dict()["low"]})
    mon = FloorMonitor(ranges, CFG.hop_s)
    with pytest.raises(ValueError, match="shape"):
        mon.update(np.zeros((2, 4)))
    mon.update(np.full((3, 4), np.nan))  # a refused frame: not judged, no state
    assert np.isnan(mon.level).all()
    with pytest.raises(ValueError, match="settling"):
        training_level_ranges([np.zeros((3, 3, 4))], CFG.hop_s)


def test_the_filters_start_transient_is_not_taken_for_the_noise_level(ranges):
    """The first ~0.1 s after a (re)start (a notch ringing under strong hum) read 4 decades
    high: the tracker starts after them, so the normal noise that follows is inside."""
    le = _energies(np.full(3, 1.5e-3), seed=11)
    le[:60] += 4.0
    _, seen = _run(ranges, le)
    assert not seen.any()


def test_a_settling_time_shorter_than_the_trackers_start_is_safe(ranges):
    """A model file may give fewer settle frames than the tracker needs to start (80): the
    monitor waits for the tracker, never compares with a level it does not have."""
    short = FloorRanges(ranges.low, ranges.high, settle_frames=5)
    le = _energies(np.array([60e-3, 1.5e-3, 1.5e-3]), seed=12)
    mon, seen = _run(short, le)
    first = int(np.argmax(seen[:, 0, 0] != 0))
    # The tracker has a level from frame index 79 (64 warm-up + 16 start frames), judged from
    # there and reported once held for hold_s.
    assert mon.outside and first == 79 + mon.hold_frames - 1
