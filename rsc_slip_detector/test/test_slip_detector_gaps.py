"""A gap does not blind the detector: PzE chunks lost at the slip onset of a shipped bag
delay the detection by at most the gap, and the model state is never reset."""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import numpy as np
import pytest

from rsc_description.hand import JOINT_NAMES, PAD_NAMES
from rsc_sensing.pad_load import PadLoad
from rsc_sensing.pze_features import CONTINUITY_BRIDGED, FeatureConfig, extract_all
from rsc_slip_detector.baseline import BaselineSlipDetector
from rsc_slip_detector.detector import STATUS_DEGRADED, STATUS_INPUT_RESET, STATUS_OK, SlipDecision
from rsc_slip_detector.gru import GruSlipDetector, default_model_path
from rsc_slip_detector.metrics import truth_events
from rsc_slip_detector.replay import SCORE_START, BagData, offline_decisions, read_bag, score
from rsc_slip_detector.trials import synthetic_trial

ROOT = Path(os.environ.get("RSC_ROOT", Path(__file__).resolve().parents[2]))
BAG = ROOT / "bags" / "tri_asym_10N_seed1"
HOP_S = 16 / 10_000.0  # [s] one feature hop: a decision can only come at a frame


class Recorder:
    """The detector as ``offline_decisions`` drives it, keeping every (frame, decision)."""

    def __init__(self, det: GruSlipDetector) -> None:
        self.det = det
        self.log: list[tuple[object, SlipDecision]] = []

    def __getattr__(self, name: str):
        return getattr(self.det, name)

    def reset(self) -> None:
        self.det.reset()
        self.log.clear()

    def step(self, frame, effort=None, t=None, load=None) -> SlipDecision:
        d = self.det.step(frame, effort, t, load)
        self.log.append((frame, d))
        return d


def _chunk_span(msg) -> tuple[float, float]:
    t0 = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
    return t0, t0 + msg.num_samples / msg.sample_rate


def _drop_chunks(data: BagData, t: float, k: int) -> tuple[BagData, float, int]:
    """``data`` without the ``k`` consecutive PzE chunks from the one holding ``t``.

    Returns the new bag, the gap [s] and the acquisition index of the first sample after it.
    """
    pze = [i for i, (kind, *_rest) in enumerate(data.stream) if kind == "pze"]
    j = next(n for n, i in enumerate(pze) if _chunk_span(data.stream[i][3])[0] <= t < _chunk_span(data.stream[i][3])[1])
    drop = set(pze[j : j + k])
    gap = _chunk_span(data.stream[pze[j + k - 1]][3])[1] - _chunk_span(data.stream[pze[j]][3])[0]
    stream = [m for i, m in enumerate(data.stream) if i not in drop]
    after = int(data.stream[pze[j + k]][3].first_sample_index)
    return BagData(data.path, stream, data.truth_t, data.truth_slip, data.scenario, data.seed), gap, after


def _run(data: BagData) -> tuple[float, Recorder]:
    """Onset delay [s] of the bag's one scored slip (as ``rsc replay`` scores it), and the log."""
    rec = Recorder(GruSlipDetector.load(default_model_path()))
    rep = score(data, offline_decisions(data, rec), "gru")
    assert rep["events"] == 1 and rep["detected"] == 1 and rep["false_alarms"] == 0, rep
    return rep["onset_delay_ms"]["median"] * 1e-3, rec


@pytest.fixture(scope="module")
def bag() -> tuple[BagData, float, float]:
    """The bag, its truth slip onset [s] and the undropped onset delay [s]."""
    data = read_bag(BAG)
    t_start = data.truth_t[0] + SCORE_START
    onset = next(on for on, _off in truth_events(data.truth_t, data.truth_slip) if on >= t_start)
    return data, onset, _run(data)[0]


@pytest.mark.parametrize("chunks", [1, 5, 20])
def test_chunks_lost_at_the_onset_delay_the_detection_by_at_most_the_gap(bag, chunks):
    data, onset, base_delay = bag
    dropped, gap, after = _drop_chunks(data, onset, chunks)
    assert gap == pytest.approx(chunks * 1e-3)  # 10-sample chunks at 10 kHz
    delay, rec = _run(dropped)
    assert delay <= base_delay + gap + HOP_S + 1e-9, (base_delay, delay)
    # State kept: the only reset is the stream start; the frames over the gap are marked.
    resets = [k for k, (_f, d) in enumerate(rec.log) if d.status == STATUS_INPUT_RESET]
    assert resets == [0]
    bridged = [(f, d) for f, d in rec.log if f.continuity == CONTINUITY_BRIDGED]
    w, hop = rec.feature_config.window_samples, rec.feature_config.hop_samples
    overlapping = [e for e in range(after, after + w - 1) if (e + 1) % hop == 0]  # windows holding the gap
    assert [f.last_sample_index for f, _d in bridged] == overlapping
    for _f, d in bridged:
        assert d.status == STATUS_DEGRADED and f"bridged gap of {chunks * 10} samples" in d.status_message


@pytest.mark.parametrize("kind", ["gru", "baseline"])
def test_a_bridged_frame_keeps_the_model_state_and_is_reported_degraded(kind):
    def make():
        return GruSlipDetector.load(default_model_path()) if kind == "gru" else BaselineSlipDetector(FeatureConfig())

    frames = extract_all(synthetic_trial(4).pze, FeatureConfig())[:120]
    eff = np.zeros(len(JOINT_NAMES))
    msg = "bridged gap of 10 samples before index 1000"
    marked = [dataclasses.replace(f, continuity=CONTINUITY_BRIDGED, status_message=msg) if 60 <= k < 64 else f
              for k, f in enumerate(frames)]
    plain, bridged = make(), make()
    # Every pad touching at 3 N (a model that reads pad loads is degraded without them).
    touching = np.ones(len(PAD_NAMES), bool)
    def load(f):
        return PadLoad(f.stamp, np.full(len(PAD_NAMES), 3.0, np.float32), np.zeros(len(PAD_NAMES), np.float32),
                       touching, touching)
    a = [plain.step(f, eff, None, load(f)) for f in frames]
    b = [bridged.step(f, eff, None, load(f)) for f in marked]
    # No reset, no warm-up: the same probabilities and flags as the unmarked stream.
    for x, y in zip(a, b, strict=True):
        assert np.array_equal(x.probability, y.probability) and x.slip == y.slip
    assert all(y.status == STATUS_DEGRADED and msg in y.status_message for y in b[60:64])
    assert all(y.status == STATUS_OK for y in b[64:])
