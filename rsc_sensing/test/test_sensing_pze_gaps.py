"""A short gap in the PzE stream is bridged (window kept, missing samples left out), a long
one restarts the window; the frames stay on the hop grid either way."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rsc_sensing.pze_features import (
    CONTINUITY_BRIDGED,
    CONTINUITY_GAP,
    CONTINUITY_OK,
    CONTINUITY_RESET,
    DEFAULT_MAX_BRIDGE_SAMPLES,
    FeatureConfig,
    PzeFeatureExtractor,
    extract_all,
)

RATE = 10_000.0
CFG = FeatureConfig()
W, HOP = CFG.window_samples, CFG.hop_samples


def _signal(n: int = 4000, c: int = 12, seed: int = 0) -> np.ndarray:
    """Noise + a 900 Hz tone on per-channel DC offsets; channel 0 is a pure 2 V DC level."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / RATE
    x = rng.normal(0, 1e-3, (n, c))
    x += 0.01 * np.sin(2 * np.pi * 900 * t)[:, None] * (t > 0.05)[:, None]
    x += 0.3 + 0.05 * np.arange(c)
    x[:, 0] = 2.0
    return x


def _with_gap(x: np.ndarray, g: int, m: int, ex: PzeFeatureExtractor | None = None):
    """Frames of ``x`` with samples [g, g + m) lost, pushed as two chunks."""
    ex = ex or PzeFeatureExtractor(CFG)
    frames = ex.push(0, x[:g], 0.0, RATE) + ex.push(g + m, x[g + m :], (g + m) / RATE, RATE)
    return ex, frames


@pytest.mark.parametrize("m", [10, 50, 200])
@pytest.mark.parametrize("g", [1000, 1503])
def test_a_gap_of_at_most_max_bridge_samples_is_bridged(g, m):
    x = _signal()
    ref = {f.last_sample_index: f for f in extract_all(x, CFG)}
    ex, frames = _with_gap(x, g, m)

    assert ex.max_bridge_samples == DEFAULT_MAX_BRIDGE_SAMPLES == 200
    ev = ex.pop_events()
    assert [e.code for e in ev] == [CONTINUITY_BRIDGED]
    assert f"bridged gap of {m} samples before index {g + m}" in ev[0].message
    c = ex.counters
    assert (c.bridged_gaps, c.bridged_samples, c.gaps, c.missing_samples) == (1, m, 0, m)

    # Same hop grid as the uninterrupted stream, minus the frames that would end on a missing sample.
    assert [f.last_sample_index for f in frames] == [e for e in ref if not g <= e < g + m]
    before = [f for f in frames if f.last_sample_index < g]
    inside = [f for f in frames if g <= f.last_sample_index < g + m + W - 1]
    after = [f for f in frames if f.last_sample_index >= g + m + W - 1]
    assert inside and after
    for f in before:
        r = ref[f.last_sample_index]
        assert np.array_equal(f.log_energy, r.log_energy) and f.continuity == r.continuity
    assert all(f.continuity == CONTINUITY_BRIDGED for f in inside)
    assert all(f.status_message == f"bridged gap of {m} samples before index {g + m}" for f in inside)
    assert all(f.continuity == CONTINUITY_OK and f.status_message == "" for f in after)
    for f in frames:
        assert np.all(np.isfinite(f.log_energy)) and f.channel_valid.all()
        # The DC channel never rings, not even from a window that holds the gap (a
        # zero-filled gap would step the filter by 2 V).
        assert f.log_energy[0].max() < -10

    # Once the window has left the gap, the frames are exactly those of a stream whose gap
    # held the filter's fill (the mean of the window of raw samples before it) ...
    filled = x.copy()
    filled[g : g + m] = x[g - W : g].mean(axis=0)
    fref = {f.last_sample_index: f for f in extract_all(filled, CFG)}
    for f in after:
        assert np.array_equal(f.log_energy, fref[f.last_sample_index].log_energy)
    # ... so they differ from the uninterrupted stream only by the band-pass's response to
    # the lost samples, which no fill can know: it decays with the filter's slowest pole
    # (30 Hz edge, 7.5 ms) and lives in the lowest band; above 300 Hz it is small at once.
    def err(f, bands=slice(None)):
        return float(np.abs(f.log_energy[:, bands] - ref[f.last_sample_index].log_energy[:, bands]).max())

    def hops_after(f):
        return (f.last_sample_index - W + 1 - (g + m)) // HOP

    assert max(err(f, slice(1, None)) for f in after) < 0.3
    assert max(err(f, slice(1, None)) for f in after if hops_after(f) >= 10) < 0.05
    assert max(err(f) for f in after if hops_after(f) >= 30) < 0.05  # 48 ms = 6.4 time constants
    assert max(err(f) for f in after if hops_after(f) >= 60) < 1e-4  # float32 rounding of log10
    # Inside, the tone keeps its band energy in frames holding at least half of their
    # window: the samples present are rescaled by their share of the window power (without
    # it, half a window would read log10(0.5) = -0.3 decade); what remains is leakage out
    # of the band through the shorter effective window (measured <= 0.15 decade, low).
    half = [f for f in inside if f.last_sample_index - (g + m) + 1 >= W // 2]
    d = np.array([f.log_energy[1:, 2] - ref[f.last_sample_index].log_energy[1:, 2] for f in half])
    assert half and np.abs(d).max() < 0.2 and abs(d.mean()) < 0.1


def test_a_gap_longer_than_max_bridge_samples_restarts_the_window_with_the_reason():
    x = _signal()
    g, m = 1000, DEFAULT_MAX_BRIDGE_SAMPLES + 1
    ex, frames = _with_gap(x, g, m)
    ev = ex.pop_events()
    assert [e.code for e in ev] == [CONTINUITY_GAP]
    assert f"gap of {m} samples before index {g + m}" in ev[0].message and "longer than" in ev[0].message
    c = ex.counters
    assert (c.gaps, c.missing_samples, c.bridged_gaps, c.bridged_samples) == (1, m, 0, 0)
    after = [f for f in frames if f.last_sample_index >= g]
    assert after[0].continuity == CONTINUITY_GAP and "window restarted" in after[0].status_message
    assert all(f.continuity == CONTINUITY_OK for f in after[1:])
    # No window spans the gap: the stream is exactly a fresh one started after it.
    fresh = PzeFeatureExtractor(CFG).push(g + m, x[g + m :], (g + m) / RATE, RATE)
    assert [f.last_sample_index for f in after] == [f.last_sample_index for f in fresh]
    assert all(np.array_equal(p.log_energy, q.log_energy) for p, q in zip(after, fresh, strict=True))


def test_max_bridge_samples_is_a_setting_of_the_extractor_not_of_the_feature_layout():
    x = _signal()
    ex, frames = _with_gap(x, 1000, 10, PzeFeatureExtractor(CFG, max_bridge_samples=0))
    assert [e.code for e in ex.pop_events()] == [CONTINUITY_GAP] and ex.counters.gaps == 1
    ex.max_bridge_samples = 50
    frames = ex.push(4050, x[:1000], 0.405, RATE)
    assert [e.code for e in ex.pop_events()] == [CONTINUITY_BRIDGED] and frames[0].continuity == CONTINUITY_BRIDGED
    assert "max_bridge_samples" not in CFG.to_dict()
    for bad in (-1, 2.5):
        with pytest.raises(ValueError, match="max_bridge_samples"):
            PzeFeatureExtractor(CFG, max_bridge_samples=bad)


def test_a_bridged_gap_inside_a_nan_window_keeps_both_flags():
    x = _signal()
    x[990, 4] = np.nan
    _, frames = _with_gap(x, 1000, 20)
    f = next(f for f in frames if f.last_sample_index >= 1020)
    assert f.continuity == CONTINUITY_BRIDGED and not f.channel_valid[4] and f.channel_valid.sum() == 11
    assert "bridged gap of 20 samples" in f.status_message and "non-finite" in f.status_message
    assert np.all(np.isfinite(f.log_energy))


def _runs(present: np.ndarray) -> list[tuple[int, int]]:
    """(start, end) of each run of present samples."""
    d = np.diff(np.concatenate([[0], present.astype(np.int8), [0]]))
    return list(zip(np.nonzero(d == 1)[0].tolist(), np.nonzero(d == -1)[0].tolist(), strict=True))


def _expected(n: int, gaps: list[tuple[int, int]], max_bridge: int) -> dict[int, int]:
    """Oracle: frame end -> continuity code, from the gaps (start, length) alone."""
    missing = np.zeros(n, bool)
    short = np.zeros(n, bool)
    restarts = set()
    for g0, m in gaps:
        missing[g0 : g0 + m] = True
        if m <= max_bridge:
            short[g0 : g0 + m] = True
        else:
            restarts.add(g0 + m)
    out: dict[int, int] = {}
    run, pending = 0, CONTINUITY_RESET  # the first frame of the stream says RESET
    for e in range(n):
        if e in restarts:
            run = e
            if pending != CONTINUITY_RESET:
                pending = CONTINUITY_GAP
        if missing[e] or (e + 1) % HOP or e - W + 1 < run:
            continue
        if pending != CONTINUITY_OK:
            out[e], pending = pending, CONTINUITY_OK
        else:
            out[e] = CONTINUITY_BRIDGED if short[e - W + 1 : e + 1].any() else CONTINUITY_OK
    return out


@settings(derandomize=True, max_examples=40, deadline=None)
@given(
    gaps=st.lists(st.tuples(st.integers(30, 700), st.integers(1, 400)), min_size=1, max_size=3),
    sizes=st.lists(st.integers(min_value=1, max_value=97), min_size=1, max_size=6),
    seed=st.integers(0, 3),
)
def test_gapped_streams_stay_finite_on_the_hop_grid_and_flagged_as_the_gaps_imply(gaps, sizes, seed):
    layout, pos = [], 0  # (first missing index, count), each gap after `lead` present samples
    for lead, m in gaps:
        layout.append((pos + lead, m))
        pos += lead + m
    n = pos + 300
    x = _signal(n, seed=seed)
    present = np.ones(n, bool)
    for g0, m in layout:
        present[g0 : g0 + m] = False

    ex, frames, k = PzeFeatureExtractor(CFG), [], 0
    for a, b in _runs(present):  # every run of present samples cut into chunks of the drawn sizes
        i = a
        while i < b:
            j = min(b, i + sizes[k % len(sizes)])
            frames += ex.push(i, x[i:j], i / RATE, RATE)
            i, k = j, k + 1
    idx = [f.last_sample_index for f in frames]
    assert len(frames) <= n // HOP  # never more frames than hops
    assert all(np.isfinite(f.log_energy).all() for f in frames)
    assert idx == sorted(set(idx)) and all((e + 1) % HOP == 0 and present[e] for e in idx)
    assert {f.last_sample_index: f.continuity for f in frames} == _expected(n, layout, ex.max_bridge_samples)
    c = ex.counters
    assert c.bridged_gaps + c.gaps == len(layout) and c.missing_samples == sum(m for _, m in layout)
    # Chunking does not matter, gaps or not: one chunk per run gives the same frames.
    one, whole = PzeFeatureExtractor(CFG), []
    for a, b in _runs(present):
        whole += one.push(a, x[a:b], a / RATE, RATE)
    assert [f.last_sample_index for f in whole] == idx
    assert all(np.array_equal(p.log_energy, q.log_energy) for p, q in zip(whole, frames, strict=True))
