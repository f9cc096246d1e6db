"""The pze_stream executable: real process, real DDS; continuity faults are logged, flagged,
survived (short gaps bridged, long ones restart), and the frames equal the offline core's."""

from __future__ import annotations

import numpy as np
import pytest
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from rsc_common.conversions import sec_to_stamp, stamp_to_sec
from rsc_common.processes import start_node, stop_process, wait_for
from rsc_common.testing import probe_node
from rsc_description.hand import PAD_NAMES
from rsc_msgs.msg import PzeChunk, PzeFeatures
from rsc_sensing.pze_features import (
    CONTINUITY_BRIDGED,
    CONTINUITY_GAP,
    CONTINUITY_INVALID,
    CONTINUITY_REORDERED,
    CONTINUITY_RESET,
    FeatureConfig,
    PzeFeatureExtractor,
)

RATE = 10_000.0
# Transient local at both ends of both links: a sample published before the other side's
# match completed (discovery is asynchronous on each side, slow on a loaded machine) is
# still delivered.
QOS = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE,
                 durability=DurabilityPolicy.TRANSIENT_LOCAL)
RELIABLE_ARGS = [
    "-p", "qos_overrides./tactile/pze/raw.subscription.reliability:=reliable",
    "-p", "qos_overrides./tactile/pze/raw.subscription.depth:=1000",
    "-p", "qos_overrides./tactile/pze/features.publisher.reliability:=reliable",
    "-p", "qos_overrides./tactile/pze/features.publisher.depth:=1000",
    "-p", "qos_overrides./tactile/pze/raw.subscription.durability:=transient_local",
    "-p", "qos_overrides./tactile/pze/features.publisher.durability:=transient_local",
]


@pytest.fixture
def probe():
    with probe_node("pze_probe") as pair:
        yield pair


def chunk(first: int, x: np.ndarray, names=PAD_NAMES, rate: float = RATE, n_override: int | None = None) -> PzeChunk:
    m = PzeChunk()
    m.header.stamp = sec_to_stamp(first / rate)
    m.header.frame_id = "palm"
    m.sample_rate = rate
    m.first_sample_index = first
    m.num_channels = x.shape[1] if n_override is None else n_override
    m.num_samples = x.shape[0]
    m.channel_names = list(names)[: m.num_channels] if n_override is None else list(names)
    m.data = x.astype(np.float32).ravel().tolist()
    return m


def test_pze_stream_node_survives_bad_input_and_matches_the_core(probe, tmp_path):
    node, ex = probe
    got: list[PzeFeatures] = []
    pub = node.create_publisher(PzeChunk, "tactile/pze/raw", QOS)
    sub = node.create_subscription(PzeFeatures, "tactile/pze/features", got.append, QOS)
    log = tmp_path / "pze_stream.log"
    proc = start_node("rsc_sensing", "pze_stream", RELIABLE_ARGS, log_path=log)
    try:
        spin = lambda: ex.spin_once(timeout_sec=0.02)  # noqa: E731
        # Matched both ways (not only discovered): a frame published before the node's
        # publisher matched this subscription would be lost (volatile durability).
        assert wait_for(lambda: pub.get_subscription_count() > 0 and sub.get_publisher_count() > 0,
                        20.0, spin), log.read_text()
        rng = np.random.default_rng(1)
        x = (rng.normal(0, 1e-3, (4000, 12))).astype(np.float32)
        x[2500, 4] = np.nan
        msgs = []
        for i in range(0, 1000, 100):
            msgs.append(chunk(i, x[i : i + 100]))
            if i == 600:
                msgs.append(chunk(500, x[500:600]))  # stale duplicate
        msgs.append(chunk(1200, x[1200:1300]))  # gap of 200 samples: bridged (max_bridge_gap 20 ms)
        bad = chunk(1300, x[1300:1400])
        bad.data = bad.data[:-3]  # malformed: length mismatch (skipped, becomes a bridged gap)
        msgs.append(bad)
        for i in range(1400, 2000, 100):
            msgs.append(chunk(i, x[i : i + 100]))
        msgs.append(chunk(2000, x[2000:2100, :11]))  # wrong channel count
        for i in range(2100, 4000, 100):
            if i == 3500:
                # Reported crashes, now dropped: a negative stamp, an index past int64.
                neg = chunk(i, x[i : i + 100])
                neg.header.stamp.sec = -100
                huge = chunk(0, x[i : i + 100])
                huge.first_sample_index = 2**63
                huge.header.stamp = sec_to_stamp(0.3405)
                # One chunk 10^7 ahead (a long gap), then the count goes on: resync (reset).
                jump = chunk(0, x[i : i + 100])
                jump.first_sample_index = 10**7
                jump.header.stamp = sec_to_stamp(0.345)
                msgs += [neg, huge, jump]
            if not 3000 <= i < 3300:  # gap of 300 samples: too long, the window restarts
                msgs.append(chunk(i, x[i : i + 100]))
        # The same chunk sequence through the core (malformed one skipped, as the node does).
        core = PzeFeatureExtractor(FeatureConfig())
        expected = []
        for m in msgs:
            if len(m.data) != m.num_samples * m.num_channels or m.header.stamp.sec < 0 or m.first_sample_index >= 2**63:
                continue  # dropped by the node's input validation
            t0 = m.first_sample_index / RATE if m.first_sample_index < 10**7 else stamp_to_sec(m.header.stamp)
            expected += core.push_interleaved(m.first_sample_index, np.asarray(m.data), m.num_channels, t0, RATE)
        for m in msgs:
            pub.publish(m)
            spin()
        assert wait_for(lambda: len(got) >= len(expected), 30.0, spin), (len(got), len(expected), log.read_text())
        assert proc.poll() is None, log.read_text()
        assert [f.last_sample_index for f in got] == [f.last_sample_index for f in expected]
        for g, e in zip(got, expected, strict=True):
            assert np.array_equal(np.asarray(g.log_energy, np.float32), e.log_energy.ravel())
            assert list(g.channel_valid) == e.channel_valid.tolist()
            assert g.continuity == e.continuity
            assert g.header.stamp == sec_to_stamp(e.stamp)
        codes = [g.continuity for g in got]
        for code in (CONTINUITY_RESET, CONTINUITY_GAP, CONTINUITY_BRIDGED, CONTINUITY_REORDERED, CONTINUITY_INVALID):
            assert code in codes
        assert got[-1].continuity == 0 and all(got[-1].channel_valid)
        assert any("index restart" in g.status_message for g in got)  # the 10^7 jump resynced
        assert got[0].window_samples == 64 and got[0].num_bands == 4 and list(got[0].channel_names) == list(PAD_NAMES)
    finally:
        code = stop_process(proc)
    text = log.read_text()
    assert code == 0, text
    for fragment in ("bridged gap of 200 samples before index 1200", "bridged gaps so far: 1, 200 samples",
                     "gap of 300 samples before index 3300", "max_bridge_gap 0.02 s",
                     "duplicated or reordered", "malformed PzE chunk", "11 channels", "non-finite",
                     "header.stamp.sec = -100", "first_sample_index = 9223372036854775808"):
        assert fragment in text, f"{fragment!r} not logged:\n{text}"


def test_pze_stream_refuses_inconsistent_feature_parameters(tmp_path):
    log = tmp_path / "pze_stream.log"
    proc = start_node("rsc_sensing", "pze_stream", ["-p", "window_samples:=16", "-p",
                                                    "band_edges_hz:=[30.0, 100.0, 2500.0]"], log_path=log)
    try:
        code = proc.wait(timeout=20.0)
    finally:
        stop_process(proc)
    assert code == 2, log.read_text()
    assert "hold no FFT bin" in log.read_text()
