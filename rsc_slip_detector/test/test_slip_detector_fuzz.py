"""slip_detector in-process: the reported bad inputs are refused with a reason, never a
crash or a NaN in the model state; channels map by name; hypothesis-generated feature
frames and joint states leave a node whose next valid frame gives a finite SlipState."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState

from rsc_common.conversions import NSEC_PER_SEC, stamp_to_ns
from rsc_common.fuzz import InProcess, field_values, messages, mutations, non_finite_fields, reliable_overrides
from rsc_common.params import ParameterRefused
from rsc_common.validation import MAX_STAMP_SEC
from rsc_description.hand import JOINT_NAMES, PAD_NAMES
from rsc_msgs.msg import PzeChunk, PzeFeatures, PzrFrame, SlipState, TaxelPad
from rsc_sensing.pze_features import FeatureConfig, FeatureFrame
from rsc_slip_detector.gru import GruSlipDetector, default_model_path
from rsc_slip_detector.slip_detector_node import SlipDetectorNode

CFG = FeatureConfig()
C, B = CFG.num_channels, CFG.num_bands
PARAMS = reliable_overrides(("/tactile/pze/features", "subscription"), ("/joint_states", "subscription"),
                            ("/tactile/pzr/frames", "subscription"))
RNG = np.random.default_rng(3)


def features(stamp_ns: int, log_energy: np.ndarray | None = None, names=PAD_NAMES, index: int = 0) -> PzeFeatures:
    m = PzeFeatures()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, NSEC_PER_SEC)
    m.header.frame_id = "palm"
    m.last_sample_index = index
    m.window_samples, m.hop_samples, m.sample_rate = CFG.window_samples, CFG.hop_samples, CFG.sample_rate
    m.num_channels, m.num_bands = C, B
    m.channel_names = list(names)
    m.band_low_hz = CFG.band_low_hz.tolist()
    m.band_high_hz = CFG.band_high_hz.tolist()
    le = RNG.uniform(-9.0, -5.0, (C, B)) if log_energy is None else log_energy
    m.log_energy = np.asarray(le, np.float32).ravel().astype(float).tolist()
    m.channel_valid = [True] * C
    return m


def joints(stamp_ns: int, effort: np.ndarray | None = None) -> JointState:
    js = JointState(name=list(JOINT_NAMES))
    js.header.stamp.sec, js.header.stamp.nanosec = divmod(stamp_ns, NSEC_PER_SEC)
    js.effort = (np.zeros(len(JOINT_NAMES)) if effort is None else effort).astype(float).tolist()
    return js


class Rig:
    def __init__(self, h: InProcess) -> None:
        self.h = h
        self.node: SlipDetectorNode = h.node
        self.fpub = h.publisher(PzeFeatures, "tactile/pze/features")
        self.jpub = h.publisher(JointState, "joint_states")
        self.got: list[SlipState] = h.collect(SlipState, "slip/state")
        self.f_handled = h.count_calls("tactile/pze/features")
        self.j_handled = h.count_calls("joint_states")
        self.f_sent = self.j_sent = 0
        assert h.wait(lambda: self.fpub.get_subscription_count() > 0 and self.jpub.get_subscription_count() > 0
                      and self.node.pub.get_subscription_count() > 0)
        self.t = 10 * NSEC_PER_SEC

    def send_frame(self, msg: PzeFeatures) -> None:
        self.f_sent += 1
        self.fpub.publish(msg)
        assert self.h.wait(lambda: self.f_handled[0] >= self.f_sent), "frame never reached the node"

    def send_joints(self, msg: JointState) -> None:
        self.j_sent += 1
        self.jpub.publish(msg)
        # Polled: the node takes its joint states when a frame comes (or while one waits).
        assert self.h.wait(lambda: (self.node.take_joints(), self.j_handled[0] >= self.j_sent)[1]), \
            "joint state never reached the node"

    def next_stamp(self) -> int:
        last = max(self.node._frame_stamps.last_ns or 0, int(self.node.efforts.newest * 1e9) if len(self.node.efforts) else 0)
        self.t = max(self.t, last) + 2_000_000
        if self.t > (MAX_STAMP_SEC - 10) * NSEC_PER_SEC:
            self.t = 10 * NSEC_PER_SEC  # far before: both streams restart
        return self.t

    def decide(self, msg: PzeFeatures | None = None, timeout: float = 10.0) -> SlipState:
        """A valid frame (or ``msg``) and the joint states around it; its SlipState."""
        if msg is None:
            msg = features(self.next_stamp())
        t = stamp_to_ns(msg.header.stamp)
        self.send_joints(joints(t))
        n0 = len(self.got)
        self.send_frame(msg)
        self.send_joints(joints(t + 1_000_000))  # makes the pairing final
        ok = self.h.wait(lambda: any(stamp_to_ns(s.header.stamp) == t for s in self.got[n0:]), timeout)
        assert ok, (t, self.node.counts, self.node.counters)
        return next(s for s in self.got[n0:] if stamp_to_ns(s.header.stamp) == t)


def check_state(s: SlipState) -> None:
    assert non_finite_fields(s) == [], non_finite_fields(s)
    assert all(0.0 <= p <= 1.0 for p in s.probability) and len(s.probability) == len(s.channel_names)
    assert s.header.stamp.sec >= 0 and s.onset_stamp.sec >= 0


def hidden_finite(node: SlipDetectorNode) -> bool:
    h = getattr(node.detector, "_h", None)
    return h is None or all(bool(np.isfinite(x).all()) for x in h)


@pytest.fixture
def rig():
    with InProcess(SlipDetectorNode, PARAMS) as h:
        yield Rig(h)


def test_non_finite_log_energy_is_refused_and_the_next_frame_is_finite(rig):
    for _ in range(5):
        check_state(rig.decide())
    for bad in (np.nan, np.inf, -np.inf, 1e30):
        le = RNG.uniform(-9, -5, (C, B))
        le[4, 2] = bad
        n0 = len(rig.got)
        rig.send_frame(features(rig.next_stamp(), le))
        rig.h.settle()
        assert len(rig.got) == n0  # refused: no SlipState for it
        assert hidden_finite(rig.node)
        s = rig.decide()
        check_state(s)
    assert rig.node.counts["invalid_log_energy"] == 4
    # The health report carries the decision counters.
    values = rig.node.diag.verdict().values
    c = rig.node.counters
    assert values["frames decided"] == str(c["frames"]) and c["frames"] >= 9  # 5 + 4 decided
    assert values["late efforts"] == str(c["late_efforts"]) and values["late PzR"] == str(c["late_pzr"])


def test_negative_zero_backwards_and_duplicate_stamps_are_refused(rig):
    loud = np.full((C, B), -2.0)  # a slip-like frame: the flag would rise on it
    first = rig.decide()
    t_ok = stamp_to_ns(first.header.stamp)
    for sec, nsec in ((-100, 0), (-1, 999_999_999), (0, 0), (t_ok // NSEC_PER_SEC, t_ok % NSEC_PER_SEC),
                      ((t_ok - 10**8) // NSEC_PER_SEC, (t_ok - 10**8) % NSEC_PER_SEC), (MAX_STAMP_SEC + 1, 0),
                      (5, 2**32 - 1)):
        m = features(0, loud)
        m.header.stamp.sec, m.header.stamp.nanosec = sec, nsec
        rig.send_frame(m)
    c = rig.node.counts
    assert c["invalid_header.stamp.sec"] == 3 and c["invalid_header.stamp"] == 3 and c["invalid_header.stamp.nanosec"] == 1
    for _ in range(10):  # the flag can rise on valid frames, onset stamps stay valid
        check_state(rig.decide(features(rig.next_stamp(), loud)))


def test_channels_are_mapped_by_name_and_unknown_or_duplicated_names_refused(rig):
    det = GruSlipDetector.load(default_model_path())
    perm = RNG.permutation(C)
    for k in range(8):
        le = RNG.uniform(-9, -3, (C, B)).astype(np.float32)
        t = rig.next_stamp()
        s = rig.decide(features(t, le[perm], names=[PAD_NAMES[i] for i in perm]))
        ref = det.step(FeatureFrame(k, t * 1e-9, le, np.ones(C, bool), 0, ""), np.zeros(len(JOINT_NAMES)), t * 1e-9)
        assert list(s.channel_names) == list(PAD_NAMES)
        np.testing.assert_array_equal(np.asarray(s.probability, np.float32), ref.probability)
    for names in ([*PAD_NAMES[:-1], "f9_distal"], [*PAD_NAMES[:-1], PAD_NAMES[0]]):
        rig.send_frame(features(rig.next_stamp(), names=names))
    assert rig.node.counts["invalid_channel_names"] == 2
    check_state(rig.decide())


def test_bad_joint_states_are_skipped(rig):
    for effort in ([np.nan] * 14, [1e300] * 14, [0.0] * 13):
        js = joints(rig.next_stamp())
        js.effort = effort
        rig.send_joints(js)
    dup = JointState(name=[*JOINT_NAMES, JOINT_NAMES[0]], effort=[0.0] * 15)
    dup.header.stamp = joints(rig.next_stamp()).header.stamp
    rig.send_joints(dup)
    neg = joints(0)
    neg.header.stamp.sec = -5
    rig.send_joints(neg)
    assert rig.node.counters["skipped_joint_states"] == 5
    s = rig.decide()
    check_state(s)
    assert "no valid joint effort" not in s.status_message


def pzr_frame(stamp_ns: int, peaks: dict[str, float]) -> PzrFrame:
    """A PzR frame: the listed pads pressed (a 2 x 2 taxel blob at ``peak`` kPa), the others at rest."""
    m = PzrFrame()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, NSEC_PER_SEC)
    for name in PAD_NAMES:
        p = np.full(64, 0.4)
        if name in peaks:
            p[[27, 28, 35, 36]] = peaks[name]
        m.pads.append(TaxelPad(pad_name=name, link=name, rows=8, cols=8, pitch=0.002, pressures=p.tolist()))
    return m


def test_pzr_contacts_gate_the_pads_and_bad_pzr_frames_are_refused(rig):
    """Over DDS: pads that touch nothing in the PzR frame get probability 0 in the SlipState
    (contact gating); malformed PzR frames are refused with reasons, never a crash."""
    pub = rig.h.publisher(PzrFrame, "tactile/pzr/frames")
    handled = rig.h.count_calls("tactile/pzr/frames")
    assert rig.h.wait(lambda: pub.get_subscription_count() > 0)
    sent = 0

    def send(msg: PzrFrame) -> None:
        nonlocal sent
        sent += 1
        pub.publish(msg)
        assert rig.h.wait(lambda: handled[0] >= sent), "PzR frame never reached the node"

    touching = {"f1_intermediate": 40.0, "f3_intermediate": 40.0}
    idx = [PAD_NAMES.index(n) for n in touching]
    loud = np.full((C, B), -2.0)  # every pad vibrating as in a slip
    t = rig.next_stamp()
    send(pzr_frame(t, touching))
    s = rig.decide(features(t + 15_000_000, loud))  # PZR_LAG 10 ms: reads the frame at t
    p = np.asarray(s.probability)
    assert np.all(np.delete(p, idx) == 0.0), p
    assert np.all(p[idx] > 0.0), p
    assert "no PzR" not in s.status_message
    # Without a young enough PzR frame the gate is off (and a model that reads loads says so).
    s = rig.decide(features(t + 200_000_000, loud))
    assert ("no PzR pad loads" in s.status_message) == rig.node.detector.uses_load, s.status_message
    assert np.count_nonzero(s.probability) > len(idx)
    # Bad frames: a NaN pad, a wrong size, an unknown pad, a negative stamp.
    t = rig.next_stamp()
    bad = pzr_frame(t, touching)
    bad.pads[idx[0]].pressures = [float("nan")] * 64
    bad.pads[5].pressures = [1.0] * 10
    bad.pads.append(TaxelPad(pad_name="f9_distal", rows=8, cols=8, pitch=0.002, pressures=[0.0] * 64))
    send(bad)
    neg = pzr_frame(0, touching)
    neg.header.stamp.sec = -3
    send(neg)
    assert rig.node.counts["pzr_pads"] == 1 and rig.node.counts["invalid_pzr_header.stamp.sec"] == 1
    s = rig.decide(features(t + 15_000_000, loud))
    check_state(s)
    p = np.asarray(s.probability)
    assert p[idx[0]] > 0.0  # its reading was bad: kept its last load, not gated out
    assert p[5] > 0.0  # the wrong-size pad: never read, so not gated out either
    assert p[idx[1]] > 0.0 and p[PAD_NAMES.index("f4_distal")] == 0.0


def test_thresholds_refused_by_their_names_not_the_model_path():
    import rclpy
    from rclpy.context import Context

    ctx = Context()
    rclpy.init(context=ctx)
    try:
        for kind in ("gru", "baseline"):
            with pytest.raises(ParameterRefused) as err:
                SlipDetectorNode(context=ctx, parameter_overrides=[
                    Parameter("detector", value=kind), Parameter("on_threshold", value=0.3),
                    Parameter("off_threshold", value=0.5), Parameter("use_model_thresholds", value=False)])
            text = str(err.value)
            assert "on_threshold" in text and "off_threshold" in text and "model_path" not in text
            assert "baseline_path" not in text
    finally:
        rclpy.try_shutdown(context=ctx)


def _fuzzed_frames(rig: Rig) -> st.SearchStrategy[PzeFeatures]:
    def base() -> PzeFeatures:
        return features(rig.next_stamp())

    n = C * B
    return st.one_of(
        messages(PzeFeatures, names=PAD_NAMES, max_size=8),
        mutations(base, names=PAD_NAMES, max_size=64),
        mutations(base, ["log_energy"], overrides={"log_energy": st.lists(field_values("float32"), min_size=n, max_size=n)}),
        mutations(base, ["channel_names"], overrides={"channel_names": st.permutations(list(PAD_NAMES)) | st.lists(
            st.sampled_from([*PAD_NAMES, "f9_distal", ""]), min_size=C, max_size=C)}),
    )


def _fuzzed_joints(rig: Rig) -> st.SearchStrategy[JointState]:
    def base() -> JointState:
        return joints(rig.next_stamp())

    return st.one_of(messages(JointState, names=JOINT_NAMES, max_size=16),
                     mutations(base, names=JOINT_NAMES, max_size=16),
                     mutations(base, ["effort"], overrides={"effort": st.lists(field_values("float64"), min_size=14,
                                                                                max_size=14)}))


def test_slip_detector_survives_generated_frames_and_joint_states(rig):
    rig.decide()

    @settings(max_examples=200, deadline=None, derandomize=True, database=None,
              suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
    @given(data=st.data())
    def run(data: st.DataObject) -> None:
        n0 = len(rig.got)
        if data.draw(st.booleans()):
            rig.send_frame(data.draw(_fuzzed_frames(rig)))
        else:
            rig.send_joints(data.draw(_fuzzed_joints(rig)))
        check_state(rig.decide())
        for s in rig.got[n0:]:
            check_state(s)
        assert hidden_finite(rig.node)

    run()


# -- pze_input: raw (the chunks featurized in the node) ---------------------------------------
RAW_PARAMS = {**reliable_overrides(("/tactile/pze/raw", "subscription"), ("/joint_states", "subscription"),
                                   ("/tactile/pzr/frames", "subscription")), "pze_input": "raw"}


def raw_chunk(first: int, n: int, stamp_ns: int) -> PzeChunk:
    m = PzeChunk()
    m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, NSEC_PER_SEC)
    m.header.frame_id = "palm"
    m.sample_rate = CFG.sample_rate
    m.first_sample_index = first
    m.num_channels, m.num_samples = C, n
    m.channel_names = list(PAD_NAMES)
    m.data = RNG.normal(0.0, 1e-3, n * C).astype(np.float32).tolist()
    return m


def test_raw_input_survives_generated_chunks_and_keeps_deciding():
    """The stream core inside the detector refuses what pze_stream refuses (counted in
    ``pze_counts``), and after any generated chunk the next valid one gives finite slip states."""
    with InProcess(SlipDetectorNode, RAW_PARAMS) as h:
        node: SlipDetectorNode = h.node
        assert node.intake is not None and node.features_pub is None
        pub = h.publisher(PzeChunk, "tactile/pze/raw")
        jpub = h.publisher(JointState, "joint_states")
        got: list[SlipState] = h.collect(SlipState, "slip/state")
        handled = h.count_calls("tactile/pze/raw")
        sent = [0]
        assert h.wait(lambda: pub.get_subscription_count() > 0 and jpub.get_subscription_count() > 0
                      and node.pub.get_subscription_count() > 0)

        def send(msg: PzeChunk) -> None:
            sent[0] += 1
            pub.publish(msg)
            assert h.wait(lambda: handled[0] >= sent[0]), "chunk never reached the node"

        def decide() -> list[SlipState]:
            """A valid 160-sample chunk that goes on with (or restarts) the stream; its slip states."""
            ex = node.intake.extractor
            e = ex.expected_index
            first = e if e is not None and e < 2**62 else 0
            last = max(node.intake.stamps.last_ns or 0, node._frame_stamps.last_ns or 0,
                       int(node.efforts.newest * 1e9) if len(node.efforts) else 0)
            t = last + 2_000_000
            if t > (MAX_STAMP_SEC - 10) * NSEC_PER_SEC:
                t = 10 * NSEC_PER_SEC  # far before: the streams restart
            end_ns = t + 159 * 100_000
            for ts in (t, end_ns + 1_000_000):  # the efforts of its frames, and one after them
                jpub.publish(joints(ts))
            n0 = len(got)
            send(raw_chunk(first, 160, t))
            # Its last frame ends within one hop (16 samples) of its last sample.
            ok = h.wait(lambda: any(stamp_to_ns(s.header.stamp) > end_ns - 17 * 100_000 for s in got[n0:]), 10.0)
            assert ok, (first, t, node.pze_counts, node.counters)
            return got[n0:]

        decide()
        bad = raw_chunk(10**6, 10, 1)
        bad.data = bad.data[:-1]  # inconsistent length: refused by name
        send(bad)
        nan = raw_chunk(node.intake.extractor.expected_index, 10, (node.intake.stamps.last_ns or 0) + 1_000_000)
        nan.data[7] = float("nan")  # zeroed, the channel flagged invalid for a window
        send(nan)
        assert node.pze_counts["invalid_data"] == 1
        # Warned as this node's "pze_" kinds, so /diagnostics lists them, with the stream's counters.
        assert node._warn.kinds["pze_invalid_data"] == 1
        _, values = node._findings()
        assert values["PzE chunks refused"] == 1 and values["PzE chunks"] >= 2
        states = decide()
        assert all(non_finite_fields(s) == [] for s in states) and hidden_finite(node)

        def base() -> PzeChunk:
            e = node.intake.extractor.expected_index
            return raw_chunk(e if e is not None and e < 2**62 else 0, 10, (node.intake.stamps.last_ns or 0) + 1_000_000)

        chunks = st.one_of(
            messages(PzeChunk, names=PAD_NAMES, max_size=48),
            mutations(base, ["header.stamp.sec", "header.stamp.nanosec", "first_sample_index", "sample_rate",
                             "num_channels", "num_samples", "channel_names", "data"], names=PAD_NAMES, max_size=48),
            mutations(base, ["data"], overrides={"data": st.lists(field_values("float32"), min_size=10 * C,
                                                                  max_size=10 * C)}),
        )

        @settings(max_examples=120, deadline=None, derandomize=True, database=None,
                  suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
        @given(data=st.data())
        def run(data: st.DataObject) -> None:
            n0 = len(got)
            send(data.draw(chunks))
            decide()
            for s in got[n0:]:
                check_state(s)
            assert hidden_finite(node)

        run()
