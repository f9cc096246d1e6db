"""What the slip detector checks about its inputs beyond each message: the front end a
frame does not carry (band-pass, mains notches), asked of its feature publishers, and the
PzE noise levels against its model's training ranges. Real processes, real DDS."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from rsc_common.conversions import sec_to_stamp
from rsc_common.processes import start_node, stop_process, wait_for
from rsc_common.testing import probe_node
from rsc_description.hand import PAD_NAMES
from rsc_msgs.msg import PzeFeatures, SlipState
from rsc_sensing.pze_intake import front_end_differences
from rsc_slip_detector.evaluation import make_detector
from rsc_slip_detector.gru import default_model_path


def test_front_end_differences_name_what_differs():
    cfg = make_detector("gru", None, None).feature_config
    same = {"filter_low_hz": cfg.filter_low_hz, "filter_high_hz": cfg.filter_high_hz, "mains_notch": cfg.mains_notch}
    assert front_end_differences(cfg, same) == [] and front_end_differences(cfg, {}) == []
    diffs = front_end_differences(cfg, {**same, "mains_notch": not cfg.mains_notch, "filter_low_hz": 50.0})
    assert diffs == [f"filter_low_hz = 50.0 (the model's: {cfg.filter_low_hz!r})",
                     f"mains_notch = {not cfg.mains_notch!r} (the model's: {cfg.mains_notch!r})"]
    assert front_end_differences(cfg, {"mains_notch": 1}) != []  # a number is not the flag


def test_a_feature_publisher_with_another_front_end_is_an_error_on_diagnostics(tmp_path):
    cfg = make_detector("gru", None, None).feature_config
    log = tmp_path / "slip_detector.log"
    with probe_node("front_end_probe") as (node, ex):
        good = Node("matching_features", context=node.context)  # the model's front end
        ex.add_node(good)
        node.declare_parameter("mains_notch", not cfg.mains_notch)
        node.declare_parameter("filter_low_hz", cfg.filter_low_hz)
        good.declare_parameter("mains_notch", cfg.mains_notch)
        good.declare_parameter("filter_high_hz", cfg.filter_high_hz)
        bad_pub = node.create_publisher(PzeFeatures, "tactile/pze/features", 10)
        good.create_publisher(PzeFeatures, "tactile/pze/features", 10)
        diags: list = []
        node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
        proc = start_node("rsc_slip_detector", "slip_detector", [], log_path=log)

        def errors():
            return [st for d in diags for st in d.status
                    if st.name == "/slip_detector" and st.level == DiagnosticStatus.ERROR]

        try:
            assert wait_for(lambda: bool(errors()), 60.0, spin=lambda: ex.spin_once(timeout_sec=0.05)), \
                f"no ERROR on /diagnostics; log:\n{log.read_text()}"
            msg = errors()[-1].message
            assert f"/front_end_probe is not the model's: mains_notch = {not cfg.mains_notch!r}" in msg, msg
            assert "matching_features" not in msg and "filter_low_hz" not in msg
            # Once the mismatching publisher is gone, so is the error.
            node.destroy_publisher(bad_pub)
            n = len(diags)
            assert wait_for(lambda: any(st.name == "/slip_detector" and st.level != DiagnosticStatus.ERROR
                                        for d in diags[n:] for st in d.status), 60.0,
                            spin=lambda: ex.spin_once(timeout_sec=0.05)), f"ERROR stays; log:\n{log.read_text()}"
        finally:
            stop_process(proc)
            ex.remove_node(good)
            good.destroy_node()
    text = log.read_text()
    assert "feature publisher /front_end_probe runs mains_notch" in text and "matching_features" not in text


@pytest.mark.parametrize("detector", ["baseline"])
def test_only_a_model_is_checked(detector, tmp_path):
    """The baseline has no trained front end to hold a publisher to: it asks nothing."""
    log = tmp_path / "slip_detector.log"
    with probe_node("front_end_probe_b") as (node, ex):
        node.declare_parameter("mains_notch", True)
        node.create_publisher(PzeFeatures, "tactile/pze/features", 10)
        diags: list = []
        node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
        proc = start_node("rsc_slip_detector", "slip_detector", ["-p", f"detector:={detector}"], log_path=log)

        def mine():
            return [st for d in diags for st in d.status if st.name == "/slip_detector"]

        try:
            # Three diagnostics (1 Hz) after the first: the check would have run (1 s polls).
            assert wait_for(lambda: len(mine()) >= 4, 60.0, spin=lambda: ex.spin_once(timeout_sec=0.05)), \
                f"no /diagnostics; log:\n{log.read_text()}"
            assert all("front end" not in st.message for st in mine())
        finally:
            stop_process(proc)


def _frame(cfg, k: int, log_energy: np.ndarray) -> PzeFeatures:
    m = PzeFeatures()
    m.header.stamp = sec_to_stamp(100.0 + k * cfg.hop_s)
    m.header.frame_id = "palm"
    m.last_sample_index = 1_000_000 + k * cfg.hop_samples
    m.window_samples, m.hop_samples, m.sample_rate = cfg.window_samples, cfg.hop_samples, cfg.sample_rate
    m.num_channels, m.num_bands = cfg.num_channels, cfg.num_bands
    m.channel_names = list(PAD_NAMES)
    m.band_low_hz, m.band_high_hz = cfg.band_low_hz.tolist(), cfg.band_high_hz.tolist()
    m.log_energy = log_energy.ravel().astype(float).tolist()
    m.channel_valid = [True] * cfg.num_channels
    return m


def test_a_noise_level_outside_the_models_training_is_a_warning_naming_the_pad(tmp_path):
    """A model whose training ranges put every band near -9 (log10 V^2), fed frames at that
    level except one pad 3 decades above: a WARN on /diagnostics names that pad alone."""
    blob = torch.load(default_model_path(), weights_only=True)
    cfg = make_detector("gru", None, None).feature_config
    c, b = cfg.num_channels, cfg.num_bands
    blob["metadata"]["input_ranges"] = {"noise_level": {"low": [[-9.5] * b] * c, "high": [[-8.5] * b] * c,
                                                        "settle_frames": 20}}
    model = tmp_path / "ranged.pt"
    torch.save(blob, model)
    log = tmp_path / "slip_detector.log"
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    args = ["-p", f"model_path:={model}", "-p", "effort_wait:=0.001",
            "-p", "qos_overrides./tactile/pze/features.subscription.reliability:=reliable",
            "-p", "qos_overrides./tactile/pze/features.subscription.depth:=1000"]
    with probe_node("level_probe") as (node, ex):
        fpub = node.create_publisher(PzeFeatures, "tactile/pze/features", qos)
        got: list = []
        sub = node.create_subscription(SlipState, "slip/state", got.append, qos)
        diags: list = []
        node.create_subscription(DiagnosticArray, "/diagnostics", diags.append, 10)
        proc = start_node("rsc_slip_detector", "slip_detector", args, log_path=log)
        spin = lambda: ex.spin_once(timeout_sec=0.02)  # noqa: E731
        rng = np.random.default_rng(0)

        def warnings():
            return [st.message for d in diags for st in d.status
                    if st.name == "/slip_detector" and st.level == DiagnosticStatus.WARN and "noise level" in st.message]

        try:
            assert wait_for(lambda: fpub.get_subscription_count() > 0 and sub.get_publisher_count() > 0, 30.0, spin), \
                log.read_text()
            for k in range(400):  # 0.64 s of frames: settled after 20, out for 125 (0.2 s) before the report
                le = -9.0 + 0.1 * rng.standard_normal((c, b))
                le[3] += 3.0
                fpub.publish(_frame(cfg, k, le))
                assert wait_for(lambda k=k: len(got) >= k - 50, 20.0, spin), log.read_text()
            assert wait_for(lambda: len(got) >= 400, 20.0, spin), log.read_text()
            assert wait_for(lambda: bool(warnings()), 20.0, spin), f"no WARN; log:\n{log.read_text()}"
            msg = warnings()[-1]
            assert f"PzE noise level of {PAD_NAMES[3]} outside the training's" in msg, msg
            assert all(p not in msg for i, p in enumerate(PAD_NAMES) if i != 3)
            assert "3.0 decades above" not in msg and "2.5 decades above" in msg  # 3 above -9, 2.5 above -8.5
        finally:
            stop_process(proc)
