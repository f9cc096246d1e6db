"""The training loss's onset emphasis (ROS-free)."""

from __future__ import annotations

import numpy as np
import pytest

from rsc_slip_detector.train import onset_emphasis


def _labels(stamp: np.ndarray, spans: list[tuple[float, float]]) -> np.ndarray:
    out = np.zeros(stamp.shape, bool)
    for a, b in spans:
        out |= (stamp >= a) & (stamp < b)
    return out


def test_each_event_onset_is_weighted_and_chatter_is_one_event():
    stamp = np.arange(0.0, 1.0, 0.0016)
    # Pad 0: an event at 0.2 s with a re-slip 20 ms after its end (the same event, as the
    # scoring merges it), and a new event at 0.6 s. Pad 1: slips at 0.41 s only. Pad 2: never.
    pad0 = _labels(stamp, [(0.2, 0.3), (0.32, 0.4), (0.6, 0.62)])
    pad1 = _labels(stamp, [(0.41, 0.9)])
    labels = np.stack([pad0, pad1, np.zeros_like(pad0)], axis=1)
    w = onset_emphasis(stamp, labels, 4.0, 0.03)

    heavy = w == 4.0
    assert np.all(w[~heavy] == 1.0)
    assert not heavy[:, 2].any()
    # Only slip frames are weighted, and only within 30 ms of an event's onset.
    assert np.all(labels[heavy])
    for c, onsets in ((0, (0.2, 0.6)), (1, (0.41,))):
        first = [int(np.argmax(labels[:, c] & (stamp >= on - 1e-9))) for on in onsets]  # onset frames
        assert all(heavy[k, c] for k in first)
        t = stamp[heavy[:, c]]
        near = np.zeros(t.shape, bool)
        for k in first:
            near |= (t >= stamp[k]) & (t < stamp[k] + 0.03)
        assert near.all()
        assert len(t) == sum(int(np.sum((stamp >= stamp[k]) & (stamp < stamp[k] + 0.03) & labels[:, c])) for k in first)
    # The chatter re-slip at 0.32 s is not a new onset; the late frames of the long slip are plain.
    assert not heavy[(stamp >= 0.32) & (stamp < 0.35), 0].any()
    assert not heavy[(stamp >= 0.45), 1].any()


def test_weight_one_changes_nothing():
    stamp = np.arange(0.0, 0.5, 0.0016)
    labels = _labels(stamp, [(0.1, 0.2)])[:, None]
    assert np.all(onset_emphasis(stamp, labels, 1.0, 0.03) == 1.0)


class _FakeFrames:
    """What ``train._weight`` reads of a FrameSet: stamps, labels, the trial's scoring
    start and the PzR load features."""

    def __init__(self, stamp, labels, force, touching):
        self.stamp, self.labels = stamp, labels
        self.trial = type("T", (), {"score_start": 0.2})()
        self._load = np.stack([np.log1p(force), np.zeros_like(force), touching.astype(np.float32)], axis=2)

    def load_features(self):
        return self._load.astype(np.float32), np.ones(len(self.stamp), bool)


def test_loss_weights_start_at_scoring_and_emphasize_light_pads_and_onsets():
    from rsc_slip_detector.train import TrainConfig, _weight

    stamp = np.arange(0.0, 0.6, 0.0016)
    labels = np.zeros((len(stamp), 3), bool)
    labels[(stamp >= 0.3) & (stamp < 0.5), 1] = True
    force = np.zeros((len(stamp), 3), np.float32)
    force[:, 0], force[:, 1] = 3.0, 8.0  # pad 0 light, pad 1 firm, pad 2 touches nothing
    touching = force > 0
    fs = _FakeFrames(stamp, labels, force, touching)

    plain = _weight(fs)
    assert plain.shape == (len(stamp), 3)
    assert np.all(plain[stamp < 0.2] == 0) and np.all(plain[stamp >= 0.2] == 1)

    w = _weight(fs, TrainConfig(onset_weight=4.0, light_load_n=5.0, light_load_weight=3.0))
    late = stamp >= 0.2
    assert np.all(w[~late] == 0)
    assert np.all(w[late, 0] == 3.0)  # light and touching: every frame
    assert np.all(w[late, 2] == 1.0)  # touches nothing: not light, plain
    onset = late & (stamp >= 0.3) & (stamp < 0.33)
    assert np.all(w[onset, 1] == 4.0) and np.all(w[late & ~onset, 1] == 1.0)


def test_hand_symmetries_relabel_pads_and_their_joints_together():
    from rsc_description.hand import JOINT_NAMES, PAD_NAMES
    from rsc_slip_detector.train import hand_symmetries

    syms = hand_symmetries()
    assert len(syms) == 24 and len({(tuple(p), tuple(j)) for p, j in syms}) == 24
    p0, j0 = syms[0]
    assert np.array_equal(p0, np.arange(12)) and np.array_equal(j0, np.arange(14))
    for p, j in syms:
        assert sorted(p) == list(range(12)) and sorted(j) == list(range(14))
        for i, name in enumerate(PAD_NAMES):
            src = PAD_NAMES[p[i]]
            # a pad's source is on the (possibly swapped) same finger pair, and the joint that
            # carries it moves with it
            assert {name[:2], src[:2]} <= {"f1", "f3"} or {name[:2], src[:2]} <= {"f2", "f4"}
            phal = ("proximal", "intermediate", "distal")
            carrier = f"{name[:2]}_j{phal.index(name[3:]) + 1}"
            src_carrier = f"{src[:2]}_j{phal.index(src[3:]) + 1}"
            assert JOINT_NAMES[j[JOINT_NAMES.index(carrier)]] == src_carrier
        for i, name in enumerate(JOINT_NAMES):
            if name.endswith("rot"):
                assert JOINT_NAMES[j[i]].endswith("rot")
    # Somewhere the proximal pads take the intermediate pads' slips (what tri_proximal needs).
    assert any(PAD_NAMES[p[PAD_NAMES.index("f1_proximal")]] == "f1_intermediate" for p, _ in syms)


def test_symmetry_input_index_equals_assembling_the_relabelled_trial():
    from rsc_slip_detector.gru import LOAD_NORM_FLOOR_N, assemble_inputs
    from rsc_slip_detector.train import hand_symmetries, symmetry_input_index

    rng = np.random.default_rng(2)
    t, c, b, j = 30, 12, 4, 14
    le = rng.normal(-5, 1, (t, c, b)).astype(np.float32)
    eff, d = rng.normal(0, 1, (t, j)).astype(np.float32), rng.normal(0, 1, (t, j)).astype(np.float32)
    load = np.abs(rng.normal(1, 1, (t, c, 3))).astype(np.float32)
    valid = rng.random(t) > 0.2
    for norm, noise in ((False, False), (True, False), (True, True), (False, True)):
        floor = LOAD_NORM_FLOOR_N if norm else None
        rise = 0.002 if noise else None
        x = assemble_inputs(le, eff, d, load, valid, floor, rise)
        for p, jj in hand_symmetries()[1:]:
            want = assemble_inputs(le[:, p], eff[:, jj], d[:, jj], load[:, p], valid, floor, rise)
            np.testing.assert_array_equal(x[:, symmetry_input_index(p, jj, b, norm, noise)], want)


def test_operating_points_compare_at_matched_false_alarms():
    """The best recall a probability sequence gives at or under each false-alarm cap: a slip
    read at p 0.6 against a no-slip bump of 0.65 can be had only by paying that false alarm."""
    from types import SimpleNamespace

    from rsc_sensing.pze_features import FeatureConfig
    from rsc_slip_detector.evaluation import operating_points
    from rsc_slip_detector.trials import frame_dataset, synthetic_trial

    cfg = FeatureConfig()
    slip, calm = frame_dataset(synthetic_trial(1, slip=True), cfg), frame_dataset(synthetic_trial(2, slip=False), cfg)
    assert slip.labels.any() and not calm.labels.any()

    def decisions(p):
        return [SimpleNamespace(probability=np.array([v, 0.0])) for v in p]

    def run(p_slip_level, caps):
        p_slip = np.where(slip.labels.any(axis=1), p_slip_level, 0.05)
        p_calm = np.where((calm.stamp > 0.6) & (calm.stamp < 0.61), 0.65, 0.05)
        return operating_points([decisions(p_slip), decisions(p_calm)], [slip, calm], "test", caps=caps)

    strong = run(0.95, (1.0, 1000.0))
    assert strong["1"]["recall"] == 1.0 and strong["1"]["false_alarms_per_min_no_slip"] == 0.0
    assert strong["1"]["decision"]["on_threshold"] > 0.65
    # The rate carries the no-slip time behind it: one calm trial bounds it at tens a minute.
    from rsc_slip_detector.metrics import rate_upper_bound

    minutes = strong["1"]["no_slip_minutes"]
    assert 0.0 < minutes < 0.1
    bound = strong["1"]["false_alarms_per_min_no_slip_upper95"]
    assert bound == pytest.approx(rate_upper_bound(0, minutes)) and bound > 20.0
    weak = run(0.6, (1.0, 1000.0))
    assert weak["1"]["recall"] == 0.0  # nothing under 1 FA/min detects a slip read below the bump
    assert weak["1000"]["recall"] == 1.0 and weak["1000"]["false_alarms_per_min_no_slip"] > 1.0
    assert weak["1000"]["decision"]["on_threshold"] <= 0.6


@pytest.mark.parametrize("noise_floor,version", [(False, 4), (True, 5)])
def test_whole_hand_training_with_load_norm_symmetries_and_noise_floor_gives_a_loadable_model(tmp_path, noise_floor, version):
    import torch

    from rsc_description.hand import JOINT_NAMES, PAD_NAMES
    from rsc_sensing.pze_features import FeatureConfig
    from rsc_slip_detector.gru import GruSlipDetector, save_model
    from rsc_slip_detector.train import TrainConfig, sequence_probabilities, train_gru, tune_decision
    from rsc_slip_detector.trials import frame_dataset, synthetic_trial

    cfg = FeatureConfig()
    sets = [frame_dataset(synthetic_trial(s, slip=s % 2 == 0), cfg) for s in range(3)]
    tcfg = TrainConfig(epochs=1, hidden_size=8, num_layers=1, batch_size=2, per_pad=False, load_norm=True,
                       pad_permute=1.0, noise_floor=noise_floor)
    net, history = train_gru(sets[:2], sets[2:], cfg, len(JOINT_NAMES), tcfg, progress=False)
    assert net.load_norm_floor is not None and np.isfinite(history["best_val_loss"])
    assert (net.noise_floor_rise is not None) == noise_floor

    dec, _ = tune_decision([sequence_probabilities(net, fs).max(axis=1) for fs in sets[2:]], sets[2:], "gru")
    save_model(tmp_path / "m.pt", net, cfg, PAD_NAMES, JOINT_NAMES, dec, {"source": "test"})
    assert torch.load(tmp_path / "m.pt", weights_only=True)["version"] == version
    det = GruSlipDetector.load(tmp_path / "m.pt")
    assert len(det.run(sets[0].frames[:20], sets[0].effort[:20])) == 20
    with pytest.raises(ValueError, match="noise_floor"):
        TrainConfig(per_pad=True, noise_floor=True)
    with pytest.raises(ValueError, match="pad_permute"):
        TrainConfig(per_pad=True, pad_permute=0.5)
    with pytest.raises(ValueError, match="load_norm"):
        TrainConfig(per_pad=True, load_norm=True)
