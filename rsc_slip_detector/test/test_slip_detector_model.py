"""The shipped model file, and refusal of missing, corrupt or mismatched models (core and node)."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
import torch

from rsc_common.processes import start_node, stop_process
from rsc_description.hand import JOINT_NAMES, PAD_NAMES
from rsc_sensing.pze_features import FeatureConfig
from rsc_slip_detector.baseline import default_baseline_path, load_baseline
from rsc_slip_detector.detector import DecisionConfig
from rsc_slip_detector.gru import (
    LOAD_NORM_FLOOR_N,
    MAX_MODEL_BYTES,
    GruSlipDetector,
    ModelError,
    SlipGRUNet,
    default_model_path,
    input_size,
    per_pad_input_size,
    save_model,
)


def test_shipped_model_is_small_complete_and_loads():
    path = default_model_path()
    assert path.is_file(), path
    assert path.name == "slip_gru.pt"
    assert path.stat().st_size < MAX_MODEL_BYTES
    det = GruSlipDetector.load(path, expect_config=FeatureConfig(), expect_channels=PAD_NAMES, expect_joints=JOINT_NAMES)
    meta = det.metadata
    assert set(meta) >= {"feature_config", "channel_names", "joint_names", "architecture", "decision", "training"}
    assert {"source", "seed", "git_commit", "train_config", "trials"} <= set(meta["training"])
    assert det.feature_config == FeatureConfig()
    params, dec = load_baseline(default_baseline_path())
    assert 0 <= dec.off_threshold <= dec.on_threshold <= 1 and params.z_threshold > 0


def test_former_default_model_still_loads_without_pad_loads():
    """slip_gru_v1.pt (format v1, the default until 24 Dec): PzE and efforts only, opt-in."""
    det = GruSlipDetector.load(default_model_path().parent / "slip_gru_v1.pt", expect_config=FeatureConfig(),
                               expect_channels=PAD_NAMES, expect_joints=JOINT_NAMES)
    assert not det.uses_load and det.net.noise_floor_rise is None


@pytest.mark.parametrize("name", ["slip_gru.pt", "slip_gru_general.pt", "slip_gru_per_pad.pt", "slip_gru_load_norm.pt",
                                  "slip_gru_floor.pt", "slip_gru_all_pads.pt"])
def test_shipped_pad_load_models_read_pad_loads_and_are_gated(tmp_path, name):
    """slip_gru_general.pt (format v2: pad loads, whole hand), slip_gru_per_pad.pt (v3: one
    GRU per pad), slip_gru_load_norm.pt (v4: v2 + load-normalized energies),
    slip_gru_floor.pt (v5: v4 + the energies over their noise floor), slip_gru_all_pads.pt
    (v5 trained on every pad of the hand, the default until 25 Dec) and the default
    slip_gru.pt (the same recipe on 300 no-slip draws more): without a PzR frame they say
    so, with one they gate the pads that touch nothing."""
    import numpy as np

    from rsc_sensing.pad_load import PadLoad
    from rsc_sensing.pze_features import FeatureFrame
    from rsc_slip_detector.detector import STATUS_DEGRADED

    path = default_model_path().parent / name
    det = GruSlipDetector.load(path, expect_config=FeatureConfig(), expect_channels=PAD_NAMES, expect_joints=JOINT_NAMES)
    assert det.uses_load and det.metadata["pad_load"]["features"] == ["log_force", "rate", "recent_contact"]
    assert (det.per_pad is not None) == (name == "slip_gru_per_pad.pt")
    v5 = ("slip_gru_floor.pt", "slip_gru.pt", "slip_gru_all_pads.pt")
    assert (det.net.load_norm_floor is not None) == (name in ("slip_gru_load_norm.pt", *v5))
    assert (det.net.noise_floor_rise is not None) == (name in v5)
    # The default and the former default, trained on every pad, say so in their provenance;
    # the others were not. Only the default was trained on the no-slip pool.
    all_pads = name in ("slip_gru.pt", "slip_gru_all_pads.pt")
    assert det.metadata["training"].get("held_out_families_trained", False) == all_pads
    assert (det.metadata["training"]["trials"].get("train_quiet", 0) > 0) == (name == "slip_gru.pt")
    assert {"trials", "train_config", "git_commit"} <= set(det.metadata["training"])
    rng = np.random.default_rng(0)
    touching = np.zeros(12, bool)
    touching[[2, 8]] = True
    load = PadLoad(0.0, np.where(touching, 3.0, 0.0).astype(np.float32), np.zeros(12, np.float32), touching, touching)
    for k in range(40):
        f = FeatureFrame(k, k * 0.0016, rng.uniform(-6, -2, (12, 4)).astype(np.float32), np.ones(12, bool), 0, "")
        with_load = det.step(f, np.zeros(len(JOINT_NAMES)), None, load)
        assert np.all(with_load.probability[~touching] == 0.0)
    d = det.step(FeatureFrame(40, 0.064, rng.uniform(-6, -2, (12, 4)).astype(np.float32), np.ones(12, bool), 0, ""),
                 np.zeros(len(JOINT_NAMES)))
    assert d.status == STATUS_DEGRADED and "no PzR pad loads" in d.status_message


def _tiny(tmp_path, name="m.pt", channels=PAD_NAMES, cfg=None):
    cfg = cfg or FeatureConfig()
    net = SlipGRUNet(input_size(len(channels), cfg.num_bands, len(JOINT_NAMES), pad_load=True), 8, 1, len(channels))
    path = tmp_path / name
    save_model(path, net, cfg, channels, JOINT_NAMES, DecisionConfig(), {"source": "test"})
    return path


def test_missing_corrupt_and_mismatched_models_raise_model_errors(tmp_path):
    with pytest.raises(ModelError, match="does not exist"):
        GruSlipDetector.load(tmp_path / "none.pt")
    bad = tmp_path / "bad.pt"
    bad.write_bytes(b"\x00not a model at all")
    with pytest.raises(ModelError, match="corrupt"):
        GruSlipDetector.load(bad)
    good = _tiny(tmp_path)
    trunc = tmp_path / "trunc.pt"
    trunc.write_bytes(good.read_bytes()[:-200])
    with pytest.raises(ModelError, match="corrupt"):
        GruSlipDetector.load(trunc)
    with pytest.raises(ModelError, match="trained on features"):
        GruSlipDetector.load(good, expect_config=FeatureConfig(window_samples=128))
    other = _tiny(tmp_path, "rev.pt", channels=tuple(reversed(PAD_NAMES)))
    with pytest.raises(ModelError, match="channels"):
        GruSlipDetector.load(other, expect_channels=PAD_NAMES)
    blob = torch.load(good, weights_only=True)
    blob["metadata"]["architecture"]["hidden_size"] = 16  # weights are 8 wide
    wrong = tmp_path / "wrong.pt"
    buf = io.BytesIO()
    torch.save(blob, buf)
    wrong.write_bytes(buf.getvalue())
    with pytest.raises(ModelError, match="weights do not fit"):
        GruSlipDetector.load(wrong)
    blob["metadata"]["architecture"]["input_size"] = 3
    torch.save(blob, wrong)
    with pytest.raises(ModelError, match="does not match the feature layout"):
        GruSlipDetector.load(wrong)


def _rewritten(path: Path, out: Path, edit) -> Path:
    """A copy of the model file at ``path`` with ``edit(blob)`` applied to its loaded dict."""
    blob = torch.load(path, weights_only=True)
    edit(blob)
    buf = io.BytesIO()
    torch.save(blob, buf)
    out.write_bytes(buf.getvalue())
    return out


def test_per_pad_model_round_trips_and_its_metadata_is_checked(tmp_path):
    cfg = FeatureConfig()
    net = SlipGRUNet(per_pad_input_size(cfg.num_bands), 8, 1, 1)
    path = tmp_path / "pad.pt"
    save_model(path, net, cfg, PAD_NAMES, JOINT_NAMES, DecisionConfig(), {"source": "test"})
    det = GruSlipDetector.load(path, expect_config=cfg, expect_channels=PAD_NAMES, expect_joints=JOINT_NAMES)
    pp = det.metadata["per_pad"]
    assert pp["own_joint"][PAD_NAMES.index("f3_proximal")] == "f3_j1"
    assert pp["own_joint"][PAD_NAMES.index("f2_distal")] == "f2_j3"
    assert pp["finger_joints"][PAD_NAMES.index("f1_intermediate")] == ["f1_j1", "f1_j2", "f1_j3"]
    assert torch.load(path, weights_only=True)["version"] == 3 and det.uses_load

    def rewrite(edit) -> Path:
        return _rewritten(path, tmp_path / "edited.pt", edit)

    with pytest.raises(ModelError, match="per_pad metadata disagree"):
        GruSlipDetector.load(rewrite(lambda b: b.__setitem__("version", 2)))
    with pytest.raises(ModelError, match="invalid per_pad metadata"):
        GruSlipDetector.load(rewrite(lambda b: b["metadata"]["per_pad"]["own_joint"].__setitem__(0, "f9_j1")))
    with pytest.raises(ModelError, match="invalid per_pad metadata"):
        GruSlipDetector.load(rewrite(lambda b: b["metadata"]["per_pad"]["features"].pop()))
    with pytest.raises(ModelError, match="per-pad layout"):
        GruSlipDetector.load(rewrite(lambda b: b["metadata"]["architecture"].__setitem__("input_size", 5)))


@pytest.mark.parametrize("case", ["missing", "corrupt", "mismatched"])
def test_node_refuses_to_start_with_a_clear_message(case, tmp_path):
    if case == "missing":
        path, fragment = tmp_path / "absent.pt", "does not exist"
    elif case == "corrupt":
        path, fragment = tmp_path / "corrupt.pt", "corrupt"
        path.write_bytes(b"PK\x03\x04 garbage")
    else:
        path, fragment = _tiny(tmp_path, channels=tuple(reversed(PAD_NAMES))), "differ"
    log = tmp_path / "node.log"
    proc = start_node("rsc_slip_detector", "slip_detector", ["-p", f"model_path:={path}"], log_path=log)
    try:
        code = proc.wait(timeout=30.0)
    finally:
        stop_process(proc)
    text = log.read_text()
    assert code == 2, text
    assert "refused to start" in text and "model_path" in text and fragment in text, text
    assert "Traceback" not in text


def test_load_normalized_model_round_trips_and_its_metadata_is_checked(tmp_path):
    """Version 4 (whole hand + load-normalized energies): saved with its floor, and refused
    when version, floor or width disagree."""
    cfg = FeatureConfig()
    n = input_size(len(PAD_NAMES), cfg.num_bands, len(JOINT_NAMES), pad_load=True, load_norm=True)
    assert n == input_size(len(PAD_NAMES), cfg.num_bands, len(JOINT_NAMES), pad_load=True) + 12 * cfg.num_bands
    net = SlipGRUNet(n, 8, 1, len(PAD_NAMES), load_norm_floor=LOAD_NORM_FLOOR_N)
    path = tmp_path / "norm.pt"
    save_model(path, net, cfg, PAD_NAMES, JOINT_NAMES, DecisionConfig(), {"source": "test"})
    det = GruSlipDetector.load(path, expect_config=cfg, expect_channels=PAD_NAMES, expect_joints=JOINT_NAMES)
    assert det.uses_load and det.per_pad is None and det.net.load_norm_floor == LOAD_NORM_FLOOR_N
    assert torch.load(path, weights_only=True)["version"] == 4

    def rewrite(edit) -> Path:
        return _rewritten(path, tmp_path / "edited.pt", edit)

    with pytest.raises(ModelError, match="load_norm metadata disagree"):
        GruSlipDetector.load(rewrite(lambda b: b.__setitem__("version", 2)))
    with pytest.raises(ModelError, match="invalid load_norm metadata"):
        GruSlipDetector.load(rewrite(lambda b: b["metadata"]["load_norm"].__setitem__("floor_n", -1.0)))
    with pytest.raises(ModelError, match="load-normalized"):
        GruSlipDetector.load(rewrite(lambda b: b["metadata"]["architecture"].__setitem__(
            "input_size", n - 12 * cfg.num_bands)))
    # A version 2 file read as version 4 does not fit either.
    plain = _tiny(tmp_path)
    blob = torch.load(plain, weights_only=True)
    blob["version"] = 4
    blob["metadata"]["load_norm"] = {"floor_n": 1.0}
    torch.save(blob, tmp_path / "v2as4.pt")
    with pytest.raises(ModelError, match="does not match the feature layout"):
        GruSlipDetector.load(tmp_path / "v2as4.pt")
    with pytest.raises(ModelError, match="whole-hand model with pad loads"):
        save_model(tmp_path / "x.pt", net, cfg, PAD_NAMES, JOINT_NAMES, DecisionConfig(), {}, pad_load=False)


def test_noise_floor_model_round_trips_and_its_metadata_is_checked(tmp_path):
    """Version 5 (whole hand + energies over their noise floor, with or without the
    load-normalized ones): saved with its rise per frame and per second, refused when
    version, rise or width disagree, and reset with the detector."""
    cfg = FeatureConfig()
    base = input_size(len(PAD_NAMES), cfg.num_bands, len(JOINT_NAMES), pad_load=True, load_norm=True)
    n = input_size(len(PAD_NAMES), cfg.num_bands, len(JOINT_NAMES), pad_load=True, load_norm=True, noise_floor=True)
    assert n == base + 12 * cfg.num_bands
    rise = 1.0 * cfg.hop_samples / cfg.sample_rate
    net = SlipGRUNet(n, 8, 1, len(PAD_NAMES), load_norm_floor=LOAD_NORM_FLOOR_N, noise_floor_rise=rise)
    path = tmp_path / "floor.pt"
    save_model(path, net, cfg, PAD_NAMES, JOINT_NAMES, DecisionConfig(), {"source": "test"})
    det = GruSlipDetector.load(path, expect_config=cfg, expect_channels=PAD_NAMES, expect_joints=JOINT_NAMES)
    assert det.net.noise_floor_rise == rise and det.net.load_norm_floor == LOAD_NORM_FLOOR_N
    blob = torch.load(path, weights_only=True)
    assert blob["version"] == 5 and blob["metadata"]["noise_floor"]["rise_per_s"] == pytest.approx(1.0)

    def rewrite(edit) -> Path:
        return _rewritten(path, tmp_path / "edited.pt", edit)

    with pytest.raises(ModelError, match="noise_floor metadata disagree"):
        GruSlipDetector.load(rewrite(lambda b: b.__setitem__("version", 4)))
    with pytest.raises(ModelError, match="noise_floor metadata disagree"):
        GruSlipDetector.load(rewrite(lambda b: b["metadata"].pop("noise_floor")))
    with pytest.raises(ModelError, match="invalid noise_floor metadata"):
        GruSlipDetector.load(rewrite(lambda b: b["metadata"]["noise_floor"].__setitem__("rise_per_frame", float("nan"))))
    with pytest.raises(ModelError, match="over the noise floor"):
        GruSlipDetector.load(rewrite(lambda b: b["metadata"]["architecture"].__setitem__("input_size", base)))
    # The floor is part of the model's state: a reset forgets it.
    frame = np.full((len(PAD_NAMES), cfg.num_bands), -6.0, np.float32)
    det._noise.commit(det._noise.peek(frame)[1])
    assert det._noise.frames == 1
    det.reset()
    assert det._noise.frames == 0


def test_input_ranges_are_stored_and_checked(tmp_path):
    """A model's training ranges (input_ranges.noise_level) round-trip, and ranges that do
    not fit the layout, or are not ranges, are refused at load with the reason."""
    cfg = FeatureConfig()
    c, b = len(PAD_NAMES), cfg.num_bands
    ranges = {"noise_level": {"low": [[-9.0] * b] * c, "high": [[-8.0] * b] * c, "settle_frames": 187}}
    net = SlipGRUNet(input_size(c, b, len(JOINT_NAMES), pad_load=True), 8, 1, c)
    path = tmp_path / "ranged.pt"
    save_model(path, net, cfg, PAD_NAMES, JOINT_NAMES, DecisionConfig(), {"source": "test"}, input_ranges=ranges)
    assert GruSlipDetector.load(path).metadata["input_ranges"] == ranges
    for name, edit, match in (
        ("shape", lambda m: m["metadata"]["input_ranges"]["noise_level"].update(low=[[-9.0] * b] * 3,
                                                                                 high=[[-8.0] * b] * 3),
         "input_ranges of shape"),
        ("order", lambda m: m["metadata"]["input_ranges"]["noise_level"].update(low=[[-7.0] * b] * c),
         "low <= high"),
        ("missing", lambda m: m["metadata"]["input_ranges"]["noise_level"].pop("settle_frames"), "invalid input_ranges"),
    ):
        with pytest.raises(ModelError, match=match):
            GruSlipDetector.load(_rewritten(path, tmp_path / f"{name}.pt", edit))
