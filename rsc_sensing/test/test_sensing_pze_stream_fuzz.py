"""pze_stream in-process: every reported bad chunk is dropped or resynced, never a crash,
and hypothesis-generated chunks (every field over its range) leave a node that turns the
next valid chunk into finite frames."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rsc_common.conversions import NSEC_PER_SEC, sec_to_stamp, stamp_to_ns
from rsc_common.fuzz import InProcess, field_values, messages, mutations, non_finite_fields, reliable_overrides
from rsc_common.validation import MAX_STAMP_SEC
from rsc_description.hand import PAD_NAMES
from rsc_msgs.msg import PzeChunk, PzeFeatures
from rsc_sensing.pze_features import (
    CONTINUITY_CODES,
    CONTINUITY_GAP,
    CONTINUITY_REORDERED,
    CONTINUITY_RESET,
    MAX_SAMPLE_INDEX,
    FeatureConfig,
    PzeFeatureExtractor,
)
from rsc_sensing.pze_stream_node import PzeStreamNode

RATE = 10_000.0
C = len(PAD_NAMES)
PARAMS = reliable_overrides(("/tactile/pze/raw", "subscription"), ("/tactile/pze/features", "publisher"))
RNG = np.random.default_rng(7)


def chunk(first: int, n: int, stamp_ns: int, names=PAD_NAMES, rate: float = RATE) -> PzeChunk:
    m = PzeChunk()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, NSEC_PER_SEC)
    m.header.frame_id = "palm"
    m.sample_rate = rate
    m.first_sample_index = first
    m.num_channels, m.num_samples = len(names), n
    m.channel_names = list(names)
    m.data = RNG.normal(0.0, 1e-3, n * len(names)).astype(np.float32).tolist()
    return m


class Rig:
    """The node, a chunk publisher, the frames received."""

    def __init__(self, h: InProcess) -> None:
        self.h = h
        self.node: PzeStreamNode = h.node
        self.pub = h.publisher(PzeChunk, "tactile/pze/raw")
        self.got: list[PzeFeatures] = h.collect(PzeFeatures, "tactile/pze/features")
        self.handled = h.count_calls("tactile/pze/raw")
        self.sent = 0
        assert h.wait(lambda: self.pub.get_subscription_count() > 0 and self.node.pub.get_subscription_count() > 0)

    def send(self, msg: PzeChunk) -> None:
        """Publish and wait until the node has handled it (dropped or used)."""
        self.sent += 1
        self.pub.publish(msg)
        assert self.h.wait(lambda: self.handled[0] >= self.sent), "chunk never reached the node"

    def valid_after(self) -> PzeChunk:
        """A valid 80-sample chunk that continues the node's stream (or restarts it)."""
        expected = self.node.extractor.expected_index
        first = expected if expected is not None and expected + 10_000 < MAX_SAMPLE_INDEX else 1000
        last = self.node._stamps.last_ns or 0
        t = last + 1_000_000
        if t > (MAX_STAMP_SEC - 10) * NSEC_PER_SEC:
            t = NSEC_PER_SEC  # far before the newest: a stamp restart
        return chunk(first, 80, t)

    def roundtrip(self, msg: PzeChunk, timeout: float = 10.0) -> list[PzeFeatures]:
        """Publish ``msg``; return the frames up to the last one ending in it."""
        n0 = len(self.got)
        last_end = ((msg.first_sample_index + msg.num_samples) // 16) * 16 - 1
        self.send(msg)
        ok = self.h.wait(lambda: any(f.last_sample_index == last_end for f in self.got[n0:]), timeout)
        assert ok, (msg.first_sample_index, self.node.counts, [f.last_sample_index for f in self.got[n0:]])
        return self.got[n0:]


def check_frame(f: PzeFeatures) -> None:
    assert non_finite_fields(f) == []
    assert 0 <= f.header.stamp.sec <= MAX_STAMP_SEC + 1 and f.header.stamp.nanosec < NSEC_PER_SEC
    assert len(f.log_energy) == f.num_channels * f.num_bands and len(f.channel_valid) == f.num_channels
    assert f.continuity in CONTINUITY_CODES


@pytest.fixture
def rig():
    with InProcess(PzeStreamNode, PARAMS) as h:
        yield Rig(h)


def test_negative_stamp_and_index_past_int64_are_dropped_not_fatal(rig):
    rig.roundtrip(chunk(0, 80, 0))  # sim time starts at 0: a zero stamp is fine as the first
    bad = chunk(80, 80, 0)
    bad.header.stamp.sec = -100
    rig.send(bad)
    huge = chunk(2**63, 80, 20_000_000)
    rig.send(huge)
    top = chunk(2**64 - 80, 80, 20_000_000)
    rig.send(top)
    out = rig.roundtrip(chunk(80, 80, 8_000_000))  # the stream goes on
    assert [f.continuity for f in out] == [0] * len(out)
    counts = rig.node.counts
    assert counts["invalid_header.stamp.sec"] == 1 and counts["invalid_first_sample_index"] == 2


def test_an_index_jump_then_the_old_count_resyncs_with_a_reset(rig):
    rig.roundtrip(chunk(0, 160, 1))
    rig.send(chunk(10**7, 10, 16_100_000))  # one chunk 10^7 ahead: a long gap (window restarted)
    out = rig.roundtrip(chunk(160, 160, 16_200_000))  # the old count again: far behind, resync
    assert out[0].continuity == CONTINUITY_RESET and "index restart" in out[0].status_message
    out = rig.roundtrip(chunk(320, 80, 32_200_000))
    assert [f.continuity for f in out] == [0] * len(out)
    assert rig.node.extractor.counters.index_restarts == 1


def test_a_driver_that_restarts_its_index_at_zero_resyncs(rig):
    for k in range(0, 12_000, 1000):  # 1.2 s of stream: more than restart_after behind
        rig.roundtrip(chunk(k, 1000, k * 100_000 + 1))
    out = rig.roundtrip(chunk(0, 160, 1_300_000_000))
    assert out[0].continuity == CONTINUITY_RESET and "index restart" in out[0].status_message
    # A recent duplicate is still a duplicate (dropped, flagged), not a restart.
    rig.send(chunk(80, 80, 1_308_000_000))
    out = rig.roundtrip(chunk(160, 80, 1_316_000_000))
    assert out[0].continuity == CONTINUITY_REORDERED


def test_zero_backwards_and_duplicate_stamps_are_refused_while_the_index_goes_on(rig):
    rig.roundtrip(chunk(0, 80, 5 * NSEC_PER_SEC))
    for t in (0, 5 * NSEC_PER_SEC, 4_900_000_000):  # zero, duplicate, 0.1 s back
        rig.send(chunk(80, 80, t))
    rig.send(chunk(80, 80, (MAX_STAMP_SEC + 1) * NSEC_PER_SEC))  # beyond the far-future bound
    bad_ns = chunk(80, 80, 0)
    bad_ns.header.stamp.sec, bad_ns.header.stamp.nanosec = 6, 2**32 - 1
    rig.send(bad_ns)
    out = rig.roundtrip(chunk(80, 80, 5_008_000_000))
    assert [f.continuity for f in out] == [0] * len(out)  # none of the bad ones got through
    c = rig.node.counts
    assert c["invalid_header.stamp"] == 3 and c["invalid_header.stamp.sec"] == 1 and c["invalid_header.stamp.nanosec"] == 1
    # A stamp far back while the index goes on: a new stream (reset), not a refusal.
    out = rig.roundtrip(chunk(160, 80, 1_000_000))
    assert out[0].continuity == CONTINUITY_RESET and "went back" in out[0].status_message


def test_the_largest_stamp_is_not_wrapped(rig):
    t = MAX_STAMP_SEC * NSEC_PER_SEC  # the far-future bound itself is accepted
    out = rig.roundtrip(chunk(0, 80, t))
    assert all(f.header.stamp.sec >= MAX_STAMP_SEC for f in out)  # not 1901
    # Float seconds resolve ~0.5 us at 2^31 s (the frame stamp is t0 + k / rate in float).
    assert abs(stamp_to_ns(out[-1].header.stamp) - (t + 79 * 100_000)) < 1000
    with pytest.raises(ValueError, match="2\\^31"):
        sec_to_stamp(2.0**31)


def test_duplicated_channel_names_are_refused(rig):
    rig.roundtrip(chunk(0, 80, 1))
    rig.send(chunk(80, 80, 8_000_001, names=[*PAD_NAMES[:-1], PAD_NAMES[0]]))
    rig.roundtrip(chunk(80, 80, 8_000_002))
    assert rig.node.counts["invalid_channel_names"] == 1


def test_index_restart_in_the_core_gives_the_frames_of_a_fresh_stream():
    cfg = FeatureConfig()
    x = RNG.normal(0, 1e-3, (400, C))
    ex = PzeFeatureExtractor(cfg)
    ex.push(10**6, x[:200], 100.0, RATE)
    out = ex.push(0, x[200:], 0.0, RATE)
    fresh = PzeFeatureExtractor(cfg).push(0, x[200:], 0.0, RATE)
    assert [f.last_sample_index for f in out] == [f.last_sample_index for f in fresh]
    assert all(np.array_equal(a.log_energy, b.log_energy) for a, b in zip(out, fresh, strict=True))
    assert out[0].continuity == CONTINUITY_RESET
    with pytest.raises(ValueError, match="2\\^63"):
        ex.push(2**63 - 10, x[:20], 0.0, RATE)
    assert CONTINUITY_GAP in CONTINUITY_CODES


def _fuzzed_chunks(node: PzeStreamNode) -> st.SearchStrategy[PzeChunk]:
    def base() -> PzeChunk:
        e = node.extractor.expected_index
        return chunk(e if e is not None and e < 2**62 else 0, 10, (node._stamps.last_ns or 0) + 1_000_000)

    full_data = st.lists(field_values("float32"), min_size=10 * C, max_size=10 * C)
    return st.one_of(
        messages(PzeChunk, names=PAD_NAMES, max_size=48),
        mutations(base, ["header.stamp.sec", "header.stamp.nanosec", "first_sample_index", "sample_rate",
                         "num_channels", "num_samples", "channel_names", "data"], names=PAD_NAMES, max_size=48),
        mutations(base, ["data"], overrides={"data": full_data}),
        mutations(base, ["first_sample_index"], overrides={
            "first_sample_index": st.one_of(st.integers(0, 2**64 - 1), st.sampled_from([2**63 - 11, 2**63 - 10, 2**63]))
        }),
    )


def test_pze_stream_survives_generated_chunks(rig):
    rig.roundtrip(chunk(0, 80, 0))

    @settings(max_examples=250, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(data=st.data())
    def run(data: st.DataObject) -> None:
        n0 = len(rig.got)
        rig.send(data.draw(_fuzzed_chunks(rig.node)))
        rig.roundtrip(rig.valid_after())
        for f in rig.got[n0:]:
            check_frame(f)

    run()
