"""Streaming PzE features: chunking invariance, causality, spectra, continuity faults."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rsc_sensing.pze_features import (
    CONTINUITY_BRIDGED,
    CONTINUITY_GAP,
    CONTINUITY_INVALID,
    CONTINUITY_OK,
    CONTINUITY_REORDERED,
    CONTINUITY_RESET,
    FeatureConfig,
    PzeFeatureExtractor,
    extract_all,
)

RATE = 10_000.0


def _signal(n: int = 4000, c: int = 12, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / RATE
    x = rng.normal(0, 1e-3, (n, c))
    x += 0.01 * np.sin(2 * np.pi * 900 * t)[:, None] * (t > 0.2)[:, None]
    return x


def _push_chunks(ex: PzeFeatureExtractor, x: np.ndarray, sizes: list[int], first: int = 0, t0: float = 0.0):
    frames, i, k = [], 0, 0
    while i < len(x):
        n = sizes[k % len(sizes)]
        frames += ex.push(first + i, x[i : i + n], t0 + i / RATE, RATE)
        i += n
        k += 1
    return frames


def _same(a, b) -> bool:
    return len(a) == len(b) and all(
        p.last_sample_index == q.last_sample_index
        and np.array_equal(p.log_energy, q.log_energy)
        and np.array_equal(p.channel_valid, q.channel_valid)
        and p.continuity == q.continuity
        for p, q in zip(a, b, strict=True)
    )


@settings(derandomize=True, max_examples=25, deadline=None)
@given(st.lists(st.integers(min_value=1, max_value=97), min_size=1, max_size=12))
def test_chunked_stream_gives_exactly_the_whole_stream_result(sizes):
    x = _signal(2000)
    whole = extract_all(x, FeatureConfig())
    chunked = _push_chunks(PzeFeatureExtractor(FeatureConfig()), x, sizes)
    assert _same(whole, chunked)
    for p, q in zip(whole, chunked, strict=True):
        assert p.stamp == pytest.approx(q.stamp, abs=1e-12)


def test_future_samples_never_change_past_frames():
    cfg = FeatureConfig()
    x = _signal(3000)
    base = extract_all(x, cfg)
    k = 1700
    y = x.copy()
    y[k:] = np.random.default_rng(5).normal(0, 1.0, y[k:].shape)  # a violent future
    other = extract_all(y, cfg)
    past = [f for f in base if f.last_sample_index < k]
    assert past and _same(past, [f for f in other if f.last_sample_index < k])
    assert not np.array_equal(base[-1].log_energy, other[-1].log_energy)


def test_frames_are_aligned_to_the_acquisition_index_and_stamped_with_the_newest_sample():
    cfg = FeatureConfig(window_samples=64, hop_samples=16)
    frames = extract_all(_signal(1000), cfg, t0=12.5, first_sample_index=1003)
    idx = [f.last_sample_index for f in frames]
    assert idx[0] == 1071  # first index >= 1003 + 63 with (i + 1) % 16 == 0
    assert np.all(np.diff(idx) == 16)
    assert all((i + 1) % 16 == 0 for i in idx)
    for f in frames:
        assert f.stamp == pytest.approx(12.5 + (f.last_sample_index - 1003) / RATE, abs=1e-12)
    assert frames[0].continuity == CONTINUITY_RESET
    assert all(f.continuity == CONTINUITY_OK for f in frames[1:])
    assert frames[0].log_energy.shape == (12, 4) and frames[0].log_energy.dtype == np.float32


def test_band_energies_put_a_tone_in_its_band_and_scale_as_power():
    cfg = FeatureConfig(num_channels=2, window_samples=256, band_edges_hz=(30, 300, 600, 1200, 2500))
    t = np.arange(8000) / RATE
    a = 0.1
    x = np.stack([a * np.sin(2 * np.pi * 900 * t), 2 * a * np.sin(2 * np.pi * 900 * t)], axis=1)
    f = extract_all(x, cfg)[-1]
    assert int(np.argmax(f.log_energy[0])) == 2  # 600-1200 Hz
    # Band power of a sine = a^2 / 2 (pass band gain ~1); twice the amplitude = +log10(4).
    assert f.log_energy[0, 2] == pytest.approx(np.log10(a**2 / 2), abs=0.05)
    assert f.log_energy[1, 2] - f.log_energy[0, 2] == pytest.approx(np.log10(4), abs=1e-4)


def test_band_pass_removes_drift_and_low_frequencies():
    cfg = FeatureConfig(num_channels=3)
    t = np.arange(10000) / RATE
    x = np.stack([np.full_like(t, 2.0), 0.5 * np.sin(2 * np.pi * 5 * t), 0.5 * np.sin(2 * np.pi * 800 * t)], axis=1)
    f = extract_all(x, cfg)[-1]
    assert f.log_energy[0].max() < -10  # DC offset (filter starts in steady state)
    assert f.log_energy[1].max() < f.log_energy[2].max() - 3  # 5 Hz >= 30 dB below 800 Hz


def _mean_energy(x: np.ndarray, cfg: FeatureConfig) -> np.ndarray:
    """Mean log band energies (C, B) of the frames after the first 0.2 s (filters settled)."""
    frames = extract_all(x, cfg)
    return np.mean([f.log_energy for f in frames if f.stamp >= 0.2], axis=0)


@pytest.mark.parametrize("hz", [50.0, 60.0])
def test_the_mains_notch_removes_hum_and_leaves_the_rest_of_the_spectrum(hz):
    t = np.arange(20_000) / RATE
    noise = np.random.default_rng(1).normal(0, 1.5e-3, (len(t), 2))
    hum = noise + 0.04 * np.sin(2 * np.pi * hz * t)[:, None]  # 40 mV: 100x the simulator's default
    off, on = FeatureConfig(num_channels=2), FeatureConfig(num_channels=2, mains_notch=True)
    assert not FeatureConfig().mains_notch  # models trained before the notch read un-notched features
    # Without the notch the hum fills the lowest bands; with it, the bands read the noise alone.
    assert (_mean_energy(hum, off) - _mean_energy(noise, off))[:, 0].min() > 2.0
    assert np.abs(_mean_energy(hum, on) - _mean_energy(noise, on)).max() < 0.02
    # Broadband content loses only the notches' width: ~0.03 decade in 30-300 Hz, nothing above.
    d = _mean_energy(noise, on) - _mean_energy(noise, off)
    assert d[:, 0].min() > -0.08 and d[:, 0].max() < 0.0
    assert np.abs(d[:, 1:]).max() < 0.01


def test_the_mains_notch_is_part_of_the_layout_a_model_stores():
    cfg = FeatureConfig(mains_notch=True)
    assert FeatureConfig.from_dict(cfg.to_dict()) == cfg
    legacy = {k: v for k, v in FeatureConfig().to_dict().items() if k != "mains_notch"}  # a model file before it
    assert FeatureConfig.from_dict(legacy) == FeatureConfig()


def test_a_short_gap_is_bridged_and_a_long_gap_restarts_the_window_and_is_flagged():
    cfg = FeatureConfig()
    x = _signal(2000)
    ex = PzeFeatureExtractor(cfg)
    ex.push(0, x[:500], 0.0, RATE)
    frames = ex.push(600, x[600:1000], 0.06, RATE)  # 100 samples missing: bridged (test_sensing_pze_gaps)
    assert [e.code for e in ex.pop_events()] == [CONTINUITY_BRIDGED] and frames[0].continuity == CONTINUITY_BRIDGED
    assert ex.counters.bridged_gaps == 1 and ex.counters.gaps == 0

    ex = PzeFeatureExtractor(cfg)
    ex.push(0, x[:300], 0.0, RATE)
    frames = ex.push(600, x[600:1000], 0.06, RATE)  # 300 samples missing, more than max_bridge_samples
    ev = ex.pop_events()
    assert [e.code for e in ev] == [CONTINUITY_GAP] and "gap of 300 samples" in ev[0].message
    assert frames[0].continuity == CONTINUITY_GAP
    assert frames[0].last_sample_index >= 600 + cfg.window_samples - 1  # no window spans the gap
    assert ex.counters.gaps == 1 and ex.counters.missing_samples == 300
    # After the gap the stream is exactly a fresh stream started at 600.
    fresh = PzeFeatureExtractor(cfg).push(600, x[600:1000], 0.06, RATE)
    assert [f.last_sample_index for f in frames] == [f.last_sample_index for f in fresh]
    assert all(np.array_equal(p.log_energy, q.log_energy) for p, q in zip(frames, fresh, strict=True))


def test_duplicated_and_reordered_chunks_are_dropped_and_flagged():
    cfg = FeatureConfig()
    x = _signal(2000)
    clean = _push_chunks(PzeFeatureExtractor(cfg), x, [100])
    ex = PzeFeatureExtractor(cfg)
    out = []
    for i in range(0, 2000, 100):
        out += ex.push(i, x[i : i + 100], i / RATE, RATE)
        if i == 700:
            out += ex.push(700, x[700:800], 0.07, RATE)  # duplicate
            out += ex.push(300, x[300:400], 0.03, RATE)  # stale, out of order
    assert ex.counters.dropped_chunks == 2
    assert [e.code for e in ex.pop_events()] == [CONTINUITY_REORDERED, CONTINUITY_REORDERED]
    assert [f.last_sample_index for f in out] == [f.last_sample_index for f in clean]
    assert all(np.array_equal(p.log_energy, q.log_energy) for p, q in zip(out, clean, strict=True))
    flagged = [f for f in out if f.continuity == CONTINUITY_REORDERED]
    assert len(flagged) == 1 and flagged[0].last_sample_index > 800 and "dropped" in flagged[0].status_message


def test_nan_and_inf_invalidate_their_channel_only_while_in_the_window():
    cfg = FeatureConfig()
    x = _signal(2000)
    y = x.copy()
    y[1000, 3] = np.nan
    y[1001, 3] = np.inf
    frames = extract_all(y, cfg)
    ref = extract_all(x, cfg)
    w = cfg.window_samples
    for f, r in zip(frames, ref, strict=True):
        in_win = f.last_sample_index - w + 1 <= 1001 and f.last_sample_index >= 1000
        assert f.channel_valid[3] == (not in_win)
        assert f.channel_valid[np.arange(12) != 3].all()
        assert np.all(np.isfinite(f.log_energy))
        if in_win:
            assert f.continuity == CONTINUITY_INVALID
        if f.last_sample_index < 1000:
            assert np.array_equal(f.log_energy, r.log_energy)
    other = np.arange(12) != 3
    assert np.array_equal(frames[-1].log_energy[other], ref[-1].log_energy[other])


def test_wrong_channel_count_and_rate_are_rejected_with_a_reset_and_the_stream_recovers():
    cfg = FeatureConfig()
    ex = PzeFeatureExtractor(cfg)
    x = _signal(2000)
    assert ex.push(0, x[:500], 0.0, RATE)
    assert ex.push(500, np.zeros((100, 11)), 0.05, RATE) == []
    assert ex.push(600, x[600:700], 0.06, 8000.0) == []
    assert ex.push_interleaved(700, np.zeros(101), 12, 0.07, RATE) == []
    assert ex.counters.rejected_chunks == 3
    ev = ex.pop_events()
    assert [e.code for e in ev] == [CONTINUITY_RESET] * 3
    assert "11 channels, expected 12" in ev[0].message and "8000.0 Hz" in ev[1].message
    frames = ex.push(800, x[800:1200], 0.08, RATE)
    assert frames and frames[0].continuity == CONTINUITY_RESET
    fresh = PzeFeatureExtractor(cfg).push(800, x[800:1200], 0.08, RATE)
    assert all(np.array_equal(p.log_energy, q.log_energy) for p, q in zip(frames, fresh, strict=True))


def test_invalid_configurations_and_calls_raise_value_errors_that_name_the_problem():
    with pytest.raises(ValueError, match="hold no FFT bin"):
        FeatureConfig(window_samples=16, band_edges_hz=(30, 100, 2500))
    with pytest.raises(ValueError, match="increasing"):
        FeatureConfig(band_edges_hz=(300, 100))
    with pytest.raises(ValueError, match="Nyquist"):
        FeatureConfig(sample_rate=8000.0, filter_high_hz=4500.0, band_edges_hz=(30, 300, 600, 1200, 2500))
    with pytest.raises(ValueError, match=r"parameter 'filter_high_hz' = 6000 is above its maximum 5000.0"):
        FeatureConfig(filter_high_hz=6000)  # the pze_stream node's bound, checked by the core too
    with pytest.raises(ValueError, match=r"parameter 'window_samples' must be of type int, got float 64.0"):
        FeatureConfig(window_samples=64.0)
    with pytest.raises(ValueError, match=r"shape \(n, C\)"):
        PzeFeatureExtractor().push(0, np.zeros(10), 0.0, RATE)
    cfg = FeatureConfig(window_samples=128, hop_samples=20)
    assert FeatureConfig.from_dict(cfg.to_dict()) == cfg


@settings(max_examples=60, deadline=None)
@given(
    n=st.integers(min_value=1, max_value=40),
    channels=st.integers(min_value=1, max_value=16),
    order=st.integers(min_value=1, max_value=4),
    seed=st.integers(min_value=0, max_value=2**31 - 1),
)
def test_the_fast_sosfilt_path_gives_scipys_numbers(n, channels, order, seed):
    """The streaming filter goes through scipy's C core of sosfilt: the same outputs and
    final state as ``scipy.signal.sosfilt(..., axis=0, zi=...)``, any chunk size."""
    from scipy import signal

    from rsc_sensing.pze_features import sosfilt_columns

    rng = np.random.default_rng(seed)
    sos = signal.butter(order, [30.0, 2500.0], btype="bandpass", fs=10000.0, output="sos")
    x = rng.normal(size=(n, channels))
    zi = rng.normal(size=(sos.shape[0], 2, channels))
    y_ref, z_ref = signal.sosfilt(sos, x, axis=0, zi=zi)
    y, z = sosfilt_columns(sos, x, zi)
    assert y.shape == y_ref.shape and z.shape == z_ref.shape
    np.testing.assert_array_equal(y, y_ref)
    np.testing.assert_array_equal(z, z_ref)
