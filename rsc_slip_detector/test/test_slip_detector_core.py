"""Detector cores without ROS: causality, hysteresis, resets, degraded input, metrics."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from rsc_description.hand import JOINT_NAMES, PAD_NAMES
from rsc_sensing.pad_load import PadLoad
from rsc_sensing.pze_features import (
    CONTINUITY_GAP,
    CONTINUITY_REORDERED,
    FeatureConfig,
    PzeFeatureExtractor,
    extract_all,
)
from rsc_slip_detector.baseline import BaselineParams, BaselineSlipDetector
from rsc_slip_detector.detector import (
    STATUS_DEGRADED,
    STATUS_INPUT_RESET,
    STATUS_OK,
    STATUS_WARMING_UP,
    DecisionConfig,
    Hysteresis,
)
from rsc_slip_detector.gru import (
    LOAD_NORM_FLOOR_N,
    GruSlipDetector,
    HandSlots,
    NoiseFloor,
    SlipGRUNet,
    assemble_inputs,
    input_size,
    load_normalized,
    noise_floor_excess,
    per_pad_input_size,
    save_model,
)
from rsc_slip_detector.metrics import intervals, score_trial, truth_events
from rsc_slip_detector.train import sequence_probabilities
from rsc_slip_detector.trials import frame_dataset, synthetic_trial

CFG = FeatureConfig()
J = len(JOINT_NAMES)
#: Every pad touching (2 N): the contact gate passes everything.
TOUCHING = PadLoad(0.0, np.full(12, 2.0, np.float32), np.zeros(12, np.float32), np.ones(12, bool), np.ones(12, bool))


def random_gru(tmp_path, seed: int = 0, per_pad: bool = False, load_norm: bool = False,
               noise_floor: bool = False) -> GruSlipDetector:
    torch.manual_seed(seed)
    if per_pad:  # version 3: one GRU per pad, shared weights
        net = SlipGRUNet(per_pad_input_size(CFG.num_bands), 32, 2, 1)
        net.in_mean.zero_()
        net.in_mean[: CFG.num_bands] = -6.0
        net.in_mean[2 * CFG.num_bands : 3 * CFG.num_bands] = -6.0
    elif noise_floor:  # version 5: the energies over their noise floor last (and load-normalized ones)
        sl = HandSlots(12, CFG.num_bands, J, pad_load=True, load_norm=load_norm, noise_floor=True)
        net = SlipGRUNet(sl.width, 32, 2, 12, load_norm_floor=LOAD_NORM_FLOOR_N if load_norm else None,
                         noise_floor_rise=0.01)
        net.in_mean.zero_()
        net.in_mean[sl.energy] = -6.0
        net.in_mean[sl.norm] = -7.0
        net.in_mean[sl.excess] = 0.3
    elif load_norm:  # version 4: the load-normalized energies after the loads
        net = SlipGRUNet(input_size(12, CFG.num_bands, J, pad_load=True, load_norm=True), 32, 2, 12,
                         load_norm_floor=LOAD_NORM_FLOOR_N)
        net.in_mean.zero_()
        net.in_mean[: 12 * CFG.num_bands] = -6.0
        net.in_mean[-12 * CFG.num_bands :] = -7.0
    else:
        net = SlipGRUNet(input_size(12, CFG.num_bands, J, pad_load=True), 32, 2, 12)
        net.in_mean.fill_(-6.0)
        net.in_mean[12 * CFG.num_bands :] = 0.0
    path = tmp_path / f"gru{seed}{'_pad' if per_pad else ''}{'_norm' if load_norm else ''}{'_floor' if noise_floor else ''}.pt"
    save_model(path, net, CFG, PAD_NAMES, JOINT_NAMES, DecisionConfig(), {"source": "test"})
    return GruSlipDetector.load(path)


def decisions_equal(a, b) -> bool:
    return len(a) == len(b) and all(
        x.last_sample_index == y.last_sample_index
        and np.array_equal(x.probability, y.probability)
        and x.slip == y.slip
        and x.status == y.status
        for x, y in zip(a, b, strict=True)
    )


@pytest.mark.parametrize("kind", ["gru", "gru_per_pad", "baseline"])
def test_chunked_stream_gives_exactly_the_whole_stream_decisions_and_future_never_changes_the_past(kind, tmp_path):
    tr = synthetic_trial(7)
    x = tr.pze
    eff = tr.effort[0]

    def detector():
        if kind == "baseline":
            return BaselineSlipDetector(CFG)
        return random_gru(tmp_path, per_pad=kind == "gru_per_pad")

    whole_frames = extract_all(x, CFG)
    whole = detector().run(whole_frames, np.tile(eff, (len(whole_frames), 1)))
    # Frame by frame from irregular chunks, one decision per frame as it appears.
    ex, det, streamed = PzeFeatureExtractor(CFG), detector(), []
    rng = np.random.default_rng(3)
    i = 0
    while i < len(x):
        n = int(rng.integers(1, 120))
        for f in ex.push(i, x[i : i + n], i / CFG.sample_rate, CFG.sample_rate):
            streamed.append(det.step(f, eff))
        i += n
    assert decisions_equal(whole, streamed)
    # A different future leaves every earlier decision bit-identical.
    k = 6000
    y = x.copy()
    y[k:] = rng.normal(0, 0.05, y[k:].shape)
    other_frames = extract_all(y, CFG)
    other = detector().run(other_frames, np.tile(eff, (len(other_frames), 1)))
    past = [d for d in whole if d.last_sample_index < k]
    assert past and decisions_equal(past, [d for d in other if d.last_sample_index < k])
    assert not decisions_equal(whole, other)


@pytest.mark.parametrize("per_pad", [False, True])
def test_streaming_gru_equals_the_sequence_forward_pass(tmp_path, per_pad):
    det = random_gru(tmp_path, seed=1, per_pad=per_pad)
    assert (det.metadata.get("per_pad") is not None) == per_pad
    fs = frame_dataset(synthetic_trial(2), CFG)
    rng = np.random.default_rng(5)
    effort = fs.effort + rng.normal(0, 0.05, fs.effort.shape).astype(np.float32)  # efforts that move
    fs = dataclasses.replace(fs, effort=effort, d_effort=np.diff(effort, axis=0, prepend=effort[:1]))
    streamed = np.stack([det.step(f, fs.effort[k]).probability for k, f in enumerate(fs.frames)])
    whole = sequence_probabilities(det.net, fs)
    assert np.ptp(whole) > 1e-3, "a constant output would make the comparison empty"
    np.testing.assert_allclose(streamed, whole, atol=2e-5)


@pytest.mark.parametrize("pad_load,load_norm", [(False, False), (True, False), (True, True)])
def test_the_hand_slots_name_the_columns_assemble_inputs_builds(pad_load, load_norm):
    """Each part of a whole-hand input, assembled with distinct values, is found where
    HandSlots says, and the slots cover the input exactly once."""
    t, c, b, j = 3, 4, 5, 6
    le = np.arange(t * c * b, dtype=np.float32).reshape(t, c, b)
    eff, d_eff = 1000 + np.arange(t * j, dtype=np.float32).reshape(t, j), -1000 - np.arange(t * j, dtype=np.float32).reshape(t, j)
    load = np.log1p(np.full((t, c, 3), 3.0, np.float32)) if pad_load else None
    valid = np.array([True, False, True]) if pad_load else None
    x = assemble_inputs(le, eff, d_eff, load, valid, 1.0 if load_norm else None)
    sl = HandSlots(c, b, j, pad_load, load_norm)
    assert x.shape == (t, sl.width)
    np.testing.assert_array_equal(x[:, sl.energy], le.reshape(t, -1))
    np.testing.assert_array_equal(x[:, sl.effort], eff)
    np.testing.assert_array_equal(x[:, sl.d_effort], d_eff)
    covered = np.zeros(sl.width, int)
    for part in (sl.energy, sl.effort, sl.d_effort, sl.load_and_paired, sl.norm):
        covered[part] += 1
    assert (covered == 1).all()
    if pad_load:
        np.testing.assert_array_equal(x[:, sl.load], load.reshape(t, -1))
        np.testing.assert_array_equal(x[:, sl.paired], valid.astype(np.float32))
    if load_norm:
        np.testing.assert_allclose(x[0, sl.norm], load_normalized(le[0], load[0]).reshape(-1))
        np.testing.assert_array_equal(x[1, sl.norm], le[1].reshape(-1))  # unpaired: unchanged
    else:
        assert sl.norm.stop == sl.norm.start
    with pytest.raises(ValueError, match="pad loads"):
        HandSlots(c, b, j, pad_load=False, load_norm=True)


def test_load_normalized_energies_take_the_load_out_above_the_floor():
    le = np.full((3, CFG.num_bands), -5.0, np.float32)
    force = np.array([10.0, 4.0, 0.5], np.float32)  # the last below the 1 N floor
    load = PadLoad(0.0, force, np.zeros(3, np.float32), np.ones(3, bool), np.ones(3, bool)).features()
    norm = load_normalized(le, load)
    np.testing.assert_allclose(norm[:, 0], [-7.0, -5.0 - 2 * np.log10(4.0), -5.0], atol=1e-5)
    # A slip signature twice as strong in amplitude on a pad loaded twice as hard reads the same.
    le2 = le.copy()
    le2[1] += 2 * np.log10(2.0)
    load2 = PadLoad(0.0, np.array([10.0, 8.0, 0.5], np.float32), np.zeros(3, np.float32), np.ones(3, bool),
                    np.ones(3, bool)).features()
    np.testing.assert_allclose(load_normalized(le2, load2)[1], norm[1], atol=1e-5)
    np.testing.assert_array_equal(load_normalized(le, None), le)


def test_the_noise_floor_is_the_quietest_frame_so_far_rising_at_most_its_rate():
    """noise_floor_excess against its definition, the recursion floor_t = min(le_t, floor_t-1 + r):
    >= 0, 0 on a new quietest frame; a stationary noise reads the same excess at any level
    (shifted by 2 decades: to rounding), and NoiseFloor gives it frame by frame bit for bit."""
    rng = np.random.default_rng(4)
    le = (rng.normal(-6.0, 0.3, (400, 3, 2)) + np.linspace(0, 1.0, 400)[:, None, None]).astype(np.float32)
    le[200:230, 1, 0] += 2.0  # a burst (a slip) on one band
    r = 0.004
    ex = noise_floor_excess(le, r)
    floor = le[0].astype(np.float64)
    for t in range(1, len(le)):
        floor = np.minimum(le[t], floor + r)
        np.testing.assert_allclose(ex[t], le[t] - floor, atol=1e-4)
    assert ex.min() >= -1e-5 and np.all(ex[0] == 0.0)
    assert ex[200:230, 1, 0].mean() > ex[100:200, 1, 0].mean() + 1.5  # the burst (+2 decades) stands out
    np.testing.assert_allclose(noise_floor_excess(le + np.float32(2.0), r), ex, atol=2e-5)
    nf = NoiseFloor(r)
    for t in range(len(le)):
        e, low = nf.peek(le[t])
        if t == 3:  # a refused step keeps nothing
            nf.peek(le[t] - 5.0)
        nf.commit(low)
        assert np.array_equal(e, ex[t])
    nf.reset()
    assert np.array_equal(nf.peek(le[5])[0], np.zeros_like(le[5]))  # a restart starts a new floor


@pytest.mark.parametrize("version,noise_floor,load_norm", [(4, False, True), (5, True, True), (5, True, False)])
def test_streaming_load_normalized_gru_equals_the_sequence_forward_pass_with_pad_loads(tmp_path, version,
                                                                                       noise_floor, load_norm):
    """Versions 4 and 5 in the node's per-frame path and in training's whole-sequence path see the
    same inputs: pad loads that change, pads below the floor and not touching (gated), frames
    without a paired PzR frame (the first ones), and (version 5) the noise floor carried frame to
    frame."""
    det = random_gru(tmp_path, seed=3, load_norm=load_norm, noise_floor=noise_floor)
    assert torch.load(det.path, weights_only=True)["version"] == version
    if load_norm:
        assert det.metadata["load_norm"]["floor_n"] == LOAD_NORM_FLOOR_N
    if noise_floor:
        assert det.metadata["noise_floor"]["rise_per_frame"] == 0.01
    fs = frame_dataset(synthetic_trial(4), CFG)
    rng = np.random.default_rng(9)
    n_loads = len(fs.frames) // 10 + 1
    loads = []
    for k in range(n_loads):
        force = rng.uniform(0.0, 12.0, 12).astype(np.float32)
        force[:2] = [0.3, 0.0]  # below the floor; not touching
        touching = force > 0.1
        loads.append(PadLoad(k * 0.016, force, rng.normal(0, 20, 12).astype(np.float32), touching, touching))
    index = np.arange(len(fs.frames)) // 10
    index[:15] = -1  # no PzR frame paired yet
    fs = dataclasses.replace(fs, loads=loads, load_index=index)
    streamed = np.stack([
        det.step(f, fs.effort[k], None, loads[index[k]] if index[k] >= 0 else None).probability
        for k, f in enumerate(fs.frames)
    ])
    whole = sequence_probabilities(det.net, fs)
    assert np.ptp(whole) > 1e-3, "a constant output would make the comparison empty"
    assert np.all(whole[15:, 1] == 0.0)  # the pad that touches nothing is gated
    np.testing.assert_allclose(streamed, whole, atol=2e-5)


def test_hysteresis_thresholds_and_minimum_frames():
    h = Hysteresis(DecisionConfig(on_threshold=0.6, off_threshold=0.4, min_on_frames=2, min_off_frames=3, warmup_frames=0))
    seq = [0.7, 0.3, 0.7, 0.7, 0.5, 0.3, 0.3, 0.5, 0.3, 0.3, 0.3, 0.9]
    flags = [h.update(p, 0.1 * k) for k, p in enumerate(seq)]
    assert flags == [False, False, False, True, True, True, True, True, True, True, False, False]
    with pytest.raises(ValueError, match="off_threshold <= on_threshold"):
        DecisionConfig(on_threshold=0.3, off_threshold=0.5)


def test_baseline_detects_synthetic_slip_and_stays_quiet_without_slip():
    det = BaselineSlipDetector(CFG, BaselineParams(z_threshold=8.0, floor_time_constant=1.0))
    for seed in range(4):
        fs = frame_dataset(synthetic_trial(seed, slip=True), CFG)
        dec = det.run(fs.frames, fs.effort)
        det.reset()
        sc = score_trial(fs.stamp, np.array([d.slip for d in dec]), fs.trial.truth_t, fs.trial.truth_slip)
        assert sc.events == 1 and sc.detected == 1 and sc.false_alarms == 0
        assert 0.0 <= sc.onset_delays[0] < 0.015
        first = next(d for d in dec if d.slip)
        assert first.onset_stamp == first.stamp and first.slip_duration == 0.0 and first.confidence >= 0.6
        fs = frame_dataset(synthetic_trial(100 + seed, slip=False), CFG)
        assert not any(d.slip for d in det.run(fs.frames, fs.effort))
        det.reset()


@pytest.mark.parametrize("kind", ["gru", "baseline"])
def test_gap_resets_state_invalid_channels_degrade_and_the_detector_recovers(kind, tmp_path):
    det = random_gru(tmp_path) if kind == "gru" else BaselineSlipDetector(CFG)
    frames = extract_all(synthetic_trial(4).pze, CFG)
    eff = np.zeros(J)
    out = [det.step(f, eff, None, TOUCHING) for f in frames[:50]]
    assert out[0].status == STATUS_INPUT_RESET  # first frame of the stream (RESET)
    assert [d.status for d in out[1:3]] == [STATUS_WARMING_UP] * 2 and out[3].status == STATUS_OK
    # A gap: state reset, warm-up, then exactly what a fresh detector gives.
    g = dataclasses.replace(frames[50], continuity=CONTINUITY_GAP, status_message="gap of 7 samples")
    after = [det.step(g, eff, None, TOUCHING)] + [det.step(f, eff, None, TOUCHING) for f in frames[51:80]]
    assert after[0].status == STATUS_INPUT_RESET and "gap of 7 samples" in after[0].status_message
    fresh_det = random_gru(tmp_path) if kind == "gru" else BaselineSlipDetector(CFG)
    fresh = [fresh_det.step(g, eff, None, TOUCHING)] + [fresh_det.step(f, eff, None, TOUCHING) for f in frames[51:80]]
    assert decisions_equal(after, fresh)
    # Reordered chunk: reported, no reset.
    r = det.step(dataclasses.replace(frames[80], continuity=CONTINUITY_REORDERED, status_message="dropped"), eff,
                 None, TOUCHING)
    assert r.status == STATUS_OK and "dropped" in r.status_message
    # Invalid channel: probability 0 there, degraded, named.
    valid = np.ones(12, bool)
    valid[5] = False
    d = det.step(dataclasses.replace(frames[81], channel_valid=valid), eff, None, TOUCHING)
    assert d.status == STATUS_DEGRADED and d.probability[5] == 0.0 and PAD_NAMES[5] in d.status_message
    # No effort: degraded, still a decision; clean data again: OK.
    assert det.step(frames[82], None, None, TOUCHING).status == STATUS_DEGRADED
    assert det.step(frames[83], eff, None, TOUCHING).status == STATUS_OK
    # No PzR pad loads: a model that reads them is degraded and says why; the baseline is not.
    d = det.step(frames[84], eff)
    if kind == "gru":
        assert d.status == STATUS_DEGRADED and "no PzR pad loads" in d.status_message
    else:
        assert d.status == STATUS_OK
    # Contact gating: only the touching pads can slip.
    touching = np.zeros(12, bool)
    touching[[1, 4]] = True
    one = PadLoad(0.0, np.where(touching, 3.0, 0.0).astype(np.float32), np.zeros(12, np.float32), touching, touching)
    d = det.step(frames[85], eff, None, one)
    assert d.status == STATUS_OK and np.all(d.probability[~touching] == 0.0)
    assert np.any(d.probability[touching] > 0.0)


def test_bad_shapes_raise_value_errors_naming_them(tmp_path):
    det = random_gru(tmp_path)
    f = extract_all(synthetic_trial(1).pze, CFG)[0]
    with pytest.raises(ValueError, match=r"log_energy has shape \(12, 3\)"):
        det.step(dataclasses.replace(f, log_energy=f.log_energy[:, :3]), np.zeros(J))
    with pytest.raises(ValueError, match=r"effort has shape \(13,\)"):
        det.step(f, np.zeros(13))


def test_metrics_follow_the_design_definitions():
    t = np.arange(0, 2.0, 0.001)
    truth = (t >= 0.5) & (t < 0.8)
    truth |= (t >= 0.82) & (t < 0.9)  # chatter 20 ms after: same event
    assert truth_events(t, truth) == [(0.5, pytest.approx(0.899))]
    dt = np.arange(0, 2.0, 0.0016)
    det = ((dt >= 0.506) & (dt < 0.92)) | ((dt >= 1.5) & (dt < 1.52))
    s = score_trial(dt, det, t, truth)
    assert s.events == 1 and s.detected == 1 and s.false_alarms == 1
    assert s.onset_delays[0] == pytest.approx(0.5072 - 0.5, abs=1e-9)
    assert s.offset_delays[0] == pytest.approx(0.92 - 0.899, abs=2e-3)
    miss = score_trial(dt, dt < 0, t, truth)
    assert miss.detected == 0 and miss.false_alarms == 0
    assert intervals(np.arange(5.0), np.array([0, 1, 1, 0, 1], bool)) == [(1.0, 3.0), (4.0, 4.0)]
