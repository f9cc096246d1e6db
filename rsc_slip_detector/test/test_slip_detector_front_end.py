"""The slip detector asks its feature publishers for the front end a frame does not carry
(band-pass, mains notches) and reports one that differs from its model's: real processes,
real DDS, the publishers' standard parameter services."""

from __future__ import annotations

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.node import Node

from rsc_common.processes import start_node, stop_process, wait_for
from rsc_common.testing import probe_node
from rsc_msgs.msg import PzeFeatures
from rsc_sensing.pze_intake import front_end_differences
from rsc_slip_detector.evaluation import make_detector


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
        for n in (node, good):
            n.create_publisher(PzeFeatures, "tactile/pze/features", 10)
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
