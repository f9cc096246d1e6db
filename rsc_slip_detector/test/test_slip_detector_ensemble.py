"""Model version 6, an ensemble of version 5 networks: streamed, it gives the mean of its
members' probabilities, equal to the training's whole-sequence pass; its file is checked
like the others, and members that cannot be combined are refused naming why."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from rsc_description.hand import JOINT_NAMES, PAD_NAMES
from rsc_sensing.pad_load import PadLoad
from rsc_sensing.pze_features import FeatureConfig
from rsc_slip_detector.detector import DecisionConfig
from rsc_slip_detector.gru import (
    LOAD_NORM_FLOOR_N,
    GruSlipDetector,
    HandSlots,
    ModelError,
    NumpyEnsembleStep,
    SlipGRUEnsemble,
    SlipGRUNet,
    per_pad_input_size,
    save_model,
)
from rsc_slip_detector.train import sequence_probabilities
from rsc_slip_detector.trials import frame_dataset, synthetic_trial

CFG = FeatureConfig()
SLOTS = HandSlots(len(PAD_NAMES), CFG.num_bands, len(JOINT_NAMES), pad_load=True, load_norm=True, noise_floor=True)


def member(seed: int, mean_shift: float = 0.0) -> SlipGRUNet:
    """A version 5 network with random weights (its seed) and the shared normalization."""
    torch.manual_seed(seed)
    net = SlipGRUNet(SLOTS.width, 16, 2, len(PAD_NAMES), load_norm_floor=LOAD_NORM_FLOOR_N, noise_floor_rise=0.01)
    net.in_mean.zero_()
    net.in_mean[SLOTS.energy] = -6.0 + mean_shift
    net.in_mean[SLOTS.norm] = -7.0
    net.in_mean[SLOTS.excess] = 0.3
    return net


def saved(path, net) -> GruSlipDetector:
    save_model(path, net, CFG, PAD_NAMES, JOINT_NAMES, DecisionConfig(), {"source": "test"})
    return GruSlipDetector.load(path)


def trial_with_loads(seed: int):
    """A synthetic trial's frames with pad loads that change, pads below the floor and not
    touching (gated), and frames without a PzR pairing (the first ones)."""
    fs = frame_dataset(synthetic_trial(seed), CFG)
    rng = np.random.default_rng(seed)
    loads = []
    for k in range(len(fs.frames) // 10 + 1):
        force = rng.uniform(0.0, 12.0, 12).astype(np.float32)
        force[:2] = [0.3, 0.0]
        touching = force > 0.1
        loads.append(PadLoad(k * 0.016, force, rng.normal(0, 20, 12).astype(np.float32), touching, touching))
    index = np.arange(len(fs.frames)) // 10
    index[:15] = -1
    return dataclasses.replace(fs, loads=loads, load_index=index)


def streamed(det: GruSlipDetector, fs) -> np.ndarray:
    return np.stack([
        det.step(f, fs.effort[k], None, fs.loads[fs.load_index[k]] if fs.load_index[k] >= 0 else None).probability
        for k, f in enumerate(fs.frames)
    ])


def test_an_ensemble_streams_the_mean_of_its_members_and_equals_the_sequence_pass(tmp_path):
    nets = [member(s) for s in (1, 2, 3)]
    alone = [saved(tmp_path / f"m{k}.pt", n) for k, n in enumerate(nets)]
    ens = saved(tmp_path / "ens.pt", SlipGRUEnsemble(nets))
    blob = torch.load(ens.path, weights_only=True)
    assert blob["version"] == 6 and len(blob["state_dicts"]) == 3 and "state_dict" not in blob
    assert blob["metadata"]["ensemble"]["members"] == 3
    assert isinstance(ens._step, NumpyEnsembleStep)
    fs = trial_with_loads(4)
    each = [streamed(d, fs) for d in alone]
    got = streamed(ens, fs)
    np.testing.assert_allclose(got, np.mean(each, axis=0), atol=1e-6)
    # The members differ, so the mean is none of them.
    assert min(np.abs(got - e).max() for e in each) > 1e-3
    assert np.all(got[15:, 1] == 0.0)  # the pad that touches nothing is gated
    whole = sequence_probabilities(ens.net, fs)
    np.testing.assert_allclose(got, whole, atol=2e-5)
    # A reset forgets every member's state: the same frames give the same probabilities again.
    ens.reset()
    np.testing.assert_array_equal(streamed(ens, fs), got)


def test_a_refused_step_keeps_every_members_state():
    step = NumpyEnsembleStep(SlipGRUEnsemble([member(1), member(2)]))
    rng = np.random.default_rng(0)
    xs = [step.in_mean + rng.normal(0, 1, step.in_mean.shape).astype(np.float32) for _ in range(5)]
    h = step.initial_state()
    ref = []
    for x in xs:
        p, h = step(x, h)
        ref.append(p)
    h = step.initial_state()
    for k, x in enumerate(xs):
        if k == 2:
            bad = x.copy()
            bad[3] = np.inf
            with pytest.raises(ValueError, match="not finite"):
                step(bad, h)
        p, h = step(x, h)
        assert np.array_equal(p, ref[k])
    with pytest.raises(ValueError, match="no per-pad batch"):
        step.initial_state(12)


def test_members_that_cannot_be_combined_are_refused_naming_why():
    with pytest.raises(ModelError, match="2 to 8 networks, got 1"):
        SlipGRUEnsemble([member(1)])
    with pytest.raises(ModelError, match="member 1: its input normalization differs"):
        SlipGRUEnsemble([member(1), member(2, mean_shift=0.5)])
    wide = SlipGRUNet(SLOTS.width, 32, 2, len(PAD_NAMES), load_norm_floor=LOAD_NORM_FLOOR_N, noise_floor_rise=0.01)
    with pytest.raises(ModelError, match="member 1: architecture"):
        SlipGRUEnsemble([member(1), wide])
    other_rise = member(2)
    other_rise.noise_floor_rise = 0.02
    with pytest.raises(ModelError, match="member 1: noise_floor rise"):
        SlipGRUEnsemble([member(1), other_rise])
    with pytest.raises(ModelError, match="member 0: only whole-hand version 5"):
        SlipGRUEnsemble([SlipGRUNet(per_pad_input_size(CFG.num_bands), 8, 1, 1), member(1)])


def test_an_ensemble_file_is_checked_like_the_others(tmp_path):
    path = tmp_path / "ens.pt"
    saved(path, SlipGRUEnsemble([member(1), member(2)]))

    def rewrite(edit):
        """A copy of the file with ``edit(blob)`` applied to its loaded dict."""
        blob = torch.load(path, weights_only=True)
        edit(blob)
        out = tmp_path / "edited.pt"
        torch.save(blob, out)
        return out

    with pytest.raises(ModelError, match="ensemble metadata disagree"):
        GruSlipDetector.load(rewrite(lambda b: b.__setitem__("version", 5)))
    with pytest.raises(ModelError, match="ensemble metadata disagree"):
        GruSlipDetector.load(rewrite(lambda b: b["metadata"].pop("ensemble")))
    with pytest.raises(ModelError, match="says 3 members, the file holds 2"):
        GruSlipDetector.load(rewrite(lambda b: b["metadata"]["ensemble"].__setitem__("members", 3)))
    with pytest.raises(ModelError, match="combine 'max'"):
        GruSlipDetector.load(rewrite(lambda b: b["metadata"]["ensemble"].__setitem__("combine", "max")))

    def poison(b):
        b["state_dicts"][1]["head.bias"][0] = float("nan")

    with pytest.raises(ModelError, match=r"ensemble member 1: non-finite values in head\.bias"):
        GruSlipDetector.load(rewrite(poison))

    def normalize_apart(b):
        b["state_dicts"][1]["in_std"][0] = 2.0

    with pytest.raises(ModelError, match="member 1: its input normalization differs"):
        GruSlipDetector.load(rewrite(normalize_apart))
    with pytest.raises(ModelError, match="ensemble member 0: weights do not fit"):
        GruSlipDetector.load(rewrite(lambda b: b["state_dicts"][0].pop("head.bias")))
    with pytest.raises(ModelError, match="member_training is for an ensemble"):
        save_model(tmp_path / "x.pt", member(1), CFG, PAD_NAMES, JOINT_NAMES, DecisionConfig(),
                   {"source": "test", "member_training": []})
