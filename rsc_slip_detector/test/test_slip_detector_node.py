"""The slip_detector executable: one SlipState per frame, equal to the core; bad input
is logged, counted and survived; a gap resets the state and the detector recovers."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import JointState

from rsc_common.conversions import sec_to_stamp, stamp_to_sec
from rsc_common.processes import start_node, stop_process, wait_for
from rsc_common.testing import probe_node
from rsc_description.hand import JOINT_NAMES, PAD_NAMES
from rsc_msgs.msg import PzeFeatures, SlipState
from rsc_sensing.pze_features import CONTINUITY_GAP, FeatureConfig
from rsc_slip_detector.evaluation import make_detector
from rsc_slip_detector.gru import default_model_path
from rsc_slip_detector.replay import read_bag
from rsc_slip_detector.trials import Trial, frame_dataset

QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE)
RELIABLE_ARGS = []
for topic, kind in (("/tactile/pze/features", "subscription"), ("/joint_states", "subscription")):
    RELIABLE_ARGS += ["-p", f"qos_overrides.{topic}.{kind}.reliability:=reliable",
                      "-p", f"qos_overrides.{topic}.{kind}.depth:=1000"]


#: A shipped open-loop bag (rsc sim, tri_asym_10N seed 1): slips from 1.04 s.
BAG = Path(__file__).resolve().parents[2] / "bags" / "tri_asym_10N_seed1"


def bag_trial(path: Path) -> Trial:
    """The PzE samples and joint efforts of a recorded bag as a :class:`Trial` (no truth:
    this test compares the node with the core, not with the ground truth)."""
    data = read_bag(path)
    chunks = [m for kind, _t, _raw, m in data.stream if kind == "pze"]
    joints = [(t, m) for kind, t, _raw, m in data.stream if kind == "joints"]
    c = int(chunks[0].num_channels)
    pze = np.concatenate([np.asarray(m.data, np.float32).reshape(-1, c) for m in chunks])
    assert pze.shape[0] == int(chunks[-1].first_sample_index) + int(chunks[-1].num_samples) - int(chunks[0].first_sample_index)
    order = [list(joints[0][1].name).index(n) for n in JOINT_NAMES]
    effort = np.array([[m.effort[i] for i in order] for _t, m in joints])
    effort_t = np.array([t for t, _m in joints])
    t0 = stamp_to_sec(chunks[0].header.stamp)
    return Trial(pze=pze, pze_t0=t0, sample_rate=float(chunks[0].sample_rate), effort_t=effort_t, effort=effort,
                 truth_t=effort_t[:1], slip_speed=np.zeros((1, c)), first_sample_index=int(chunks[0].first_sample_index))


@pytest.fixture
def probe():
    with probe_node("slip_probe") as pair:
        yield pair


def features_msg(f, cfg: FeatureConfig) -> PzeFeatures:
    m = PzeFeatures()
    m.header.stamp = sec_to_stamp(f.stamp)
    m.header.frame_id = "palm"
    m.last_sample_index = f.last_sample_index
    m.window_samples, m.hop_samples, m.sample_rate = cfg.window_samples, cfg.hop_samples, cfg.sample_rate
    m.num_channels, m.num_bands = cfg.num_channels, cfg.num_bands
    m.channel_names = list(PAD_NAMES)
    m.band_low_hz = cfg.band_low_hz.tolist()
    m.band_high_hz = cfg.band_high_hz.tolist()
    m.log_energy = f.log_energy.ravel().astype(float).tolist()
    m.channel_valid = f.channel_valid.tolist()
    m.continuity = f.continuity
    m.status_message = f.status_message
    return m


@pytest.mark.parametrize(("kind", "order"), [("gru", "effort_first"), ("baseline", "effort_first"),
                                             ("gru", "features_first")])
def test_slip_detector_node_matches_the_core_and_survives_bad_input(kind, order, probe, tmp_path):
    """``order``: which of a frame and its joint state is published first; the decisions
    must not depend on it (efforts are paired by stamp, rsc_slip_detector.pairing)."""
    node, ex = probe
    cfg = FeatureConfig()
    fs = frame_dataset(bag_trial(BAG), cfg)
    frames = [dataclasses.replace(f, stamp=round((f.stamp + 100.0) * 1e9) / 1e9) for f in fs.frames]
    gap_at = 300
    frames[gap_at] = dataclasses.replace(frames[gap_at], continuity=CONTINUITY_GAP, status_message="gap of 5 samples")
    efforts = fs.effort
    # This test publishes no PzR frames: the GRU is the shipped model that reads no pad
    # loads (the default reads them, and would be degraded throughout; it is tested through
    # the nodes with the bags' PzR in test_slip_detector_replay).
    model = default_model_path().parent / "slip_gru_v1.pt"
    det = make_detector(kind, model_path=model)
    expected = [det.step(f, efforts[k], f.stamp) for k, f in enumerate(frames)]

    got: list[SlipState] = []
    fpub = node.create_publisher(PzeFeatures, "tactile/pze/features", QOS)
    jpub = node.create_publisher(JointState, "joint_states", QOS)
    sub = node.create_subscription(SlipState, "slip/state", got.append, QOS)
    log = tmp_path / "slip_detector.log"
    # effort_wait 1 s: this test publishes from Python and may be descheduled between a
    # frame and the joint state after it; the budget path is tested on the core
    # (test_slip_detector_pairing), here every pairing must be final.
    proc = start_node("rsc_slip_detector", "slip_detector",
                      [*RELIABLE_ARGS, "-p", f"detector:={kind}", "-p", "effort_wait:=1.0", "-p", f"model_path:={model}"],
                      log_path=log)
    spin = lambda: ex.spin_once(timeout_sec=0.02)  # noqa: E731
    try:
        assert wait_for(lambda: fpub.get_subscription_count() > 0 and jpub.get_subscription_count() > 0
                        and sub.get_publisher_count() > 0, 30.0, spin), log.read_text()  # matched, not only discovered
        bad_js = JointState(name=["f1_rot"], effort=[1.0])
        bad_js.header.stamp = sec_to_stamp(99.0)
        jpub.publish(bad_js)  # missing joints: skipped
        js = JointState(name=list(JOINT_NAMES), effort=efforts[0].astype(float).tolist())
        # Prime until a decision shows the joint state arrived (a message published while
        # the reader is still matching the writer can be lost); the RESET-flagged first
        # frame of the real stream then resets the detector completely.
        for attempt in range(50):
            # The frame's effort and one after it (pairing final), less than effort_max_age
            # before the stream: the joint stream is live when the first real frame comes.
            # Each attempt 1 ms later: the node drops a frame stamped like the previous one.
            t_prime = round((frames[0].stamp - 0.06 + 1e-3 * attempt) * 1e9) / 1e9
            for t in (t_prime, t_prime + 5e-4):
                js.header.stamp = sec_to_stamp(t)
                jpub.publish(js)
            n = len(got)
            fpub.publish(features_msg(dataclasses.replace(frames[0], stamp=t_prime), cfg))
            assert wait_for(lambda n=n: len(got) > n, 20.0, spin), log.read_text()
            if "no valid joint effort" not in got[-1].status_message:
                break
        else:
            raise AssertionError("joint states never reached the detector")
        got.clear()
        broken = features_msg(frames[1], cfg)
        broken.log_energy = broken.log_energy[:-1]  # malformed: skipped, not a crash
        for k, f in enumerate(frames):
            # At most 50 frames in flight: the node keeps the last 4096 joint states, so a
            # frame backlog longer than that would leave its efforts behind.
            assert wait_for(lambda k=k: len(got) >= k - 50, 20.0, spin), log.read_text()
            js.header.stamp = sec_to_stamp(f.stamp)
            js.effort = efforts[k].astype(float).tolist()
            # The effort of frame k, published before it; it also makes frame k-1's
            # pairing final (a joint state stamped after a frame), as a driver's next one does.
            if order == "effort_first":
                jpub.publish(js)
                fpub.publish(features_msg(f, cfg))
            else:
                fpub.publish(features_msg(f, cfg))
                jpub.publish(js)
            if k == 0:
                fpub.publish(broken)
                # Reported crash and poisoning, now refused: negative stamps, NaN energies.
                nan = features_msg(frames[1], cfg)
                nan.log_energy[5] = float("nan")
                fpub.publish(nan)
                for sec in (-100, -1):
                    neg = features_msg(frames[1], cfg)
                    neg.header.stamp.sec = sec
                    fpub.publish(neg)
            ex.spin_once(timeout_sec=0.0)
        js.header.stamp = sec_to_stamp(frames[-1].stamp + 1e-3)
        jpub.publish(js)  # makes the last frame's pairing final
        assert wait_for(lambda: len(got) >= len(frames), 60.0, spin), (len(got), log.read_text())
        assert proc.poll() is None
        # SIGINT at once, mid-traffic: the node stops between two callbacks and exits 0.
    finally:
        code = stop_process(proc)
    text = log.read_text()
    assert code == 0, text
    assert len(got) == len(frames)
    for g, e, f in zip(got, expected, frames, strict=True):
        assert g.header.stamp == sec_to_stamp(f.stamp)
        assert g.slip == e.slip and g.status == e.status, (f.last_sample_index, g.status_message, e.status_message)
        np.testing.assert_array_equal(np.asarray(g.probability, np.float32), e.probability)
        assert g.detector == kind and list(g.channel_names) == list(PAD_NAMES)
    assert got[gap_at].status == SlipState.STATUS_INPUT_RESET
    assert got[gap_at + 10].status == SlipState.STATUS_OK  # recovered on the next clean frames
    if kind == "gru":
        assert any(g.slip for g in got[gap_at:])  # the slip after the gap is detected
    for rise in (g for g in got if g.slip):
        assert rise.onset_stamp.sec * 10**9 + rise.onset_stamp.nanosec <= rise.header.stamp.sec * 10**9 + rise.header.stamp.nanosec
        assert (rise.slip_duration == 0.0) == (rise.onset_stamp == rise.header.stamp)
    assert "effort late" not in text  # every pairing was final, none decided by the budget
    # (The NaN frame's warning shares the throttle of its field with the short frame's.)
    for fragment in ("feature frame skipped", "joint state skipped", "state reset", "header.stamp.sec = -100"):
        assert fragment in text, f"{fragment!r} not logged:\n{text}"
