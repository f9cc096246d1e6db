"""``./rsc replay BAG``: a recorded bag through the real nodes (or the cores) and its score.

ROS mode starts the real ``pze_stream`` and ``slip_detector`` executables (resolved as
``ros2 run`` does), plays the bag's ``tactile/pze/raw``, ``joint_states`` and
``tactile/pzr/frames`` into them
(serialized bytes as recorded, RELIABLE QoS overrides with deep queues), collects
``slip/state`` and scores it against the bag's ``bench/state`` ground truth.
``--fast`` (default) paces the player on the echo: after each PzE chunk it waits for
the slip states of the frames that chunk completes, so nothing is lost or reordered;
``--rate R`` plays at R x bag time instead. ``--pze-input raw`` starts ``slip_detector``
alone with ``pze_input: raw`` (it featurizes the chunks in its own process): the same
decisions again (tested).

Offline mode (``--offline``) runs the same cores (PzeFeatureExtractor, the detector,
the stamp pairing of :mod:`rsc_slip_detector.pairing`) on the same messages, without ROS processes; both modes give the same
per-frame decisions (tested).

Before the bag, the player primes the pipeline (a joint state + short zero chunks until
a slip state with a valid effort comes back), then sends a one-channel chunk, which
pze_stream rejects with a reset: the bag then starts a fresh stream in both nodes.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from rsc_common.conversions import stamp_to_sec
from rsc_description.hand import default_hand
from rsc_sensing.pze_features import FeatureConfig, PzeFeatureExtractor
from rsc_slip_detector.metrics import SCORE_START, aggregate, intervals, score_trial
from rsc_slip_detector.pairing import EffortBuffer, EffortPairer, PadLoadStream

RAW, JOINTS, BENCH, SLIP, FEATURES = "tactile/pze/raw", "joint_states", "bench/state", "slip/state", "tactile/pze/features"
PZR = "tactile/pzr/frames"
#: [s] after the first ground-truth sample: grasp closing, not scored (see metrics.py).


@dataclass
class BagData:
    """The messages of a bag that replay needs (decoded) plus the raw bytes to publish."""

    path: Path
    # (kind, stamp [s], raw CDR bytes, decoded message), in bag order, kind in {"pze", "joints", "pzr"}
    stream: list[tuple[str, float, bytes, object]] = field(default_factory=list)
    truth_t: np.ndarray = field(default_factory=lambda: np.zeros(0))
    truth_slip: np.ndarray = field(default_factory=lambda: np.zeros(0, bool))
    scenario: str = ""
    seed: int = 0


def _topic_kind(topic: str) -> str | None:
    t = topic.lstrip("/")
    for name, kind in ((RAW, "pze"), (JOINTS, "joints"), (BENCH, "bench"), (PZR, "pzr")):
        if t == name or t.endswith("/" + name):
            return kind
    return None


def mcap_files(bag: Path) -> list[Path]:
    bag = Path(bag)
    if bag.is_file() and bag.suffix == ".mcap":
        return [bag]
    files = sorted(bag.glob("*.mcap"))
    if not files:
        raise FileNotFoundError(f"no .mcap file in {bag} (expected a rosbag2 folder with metadata.yaml and .mcap)")
    return files


def read_bag(bag: str | Path) -> BagData:
    """Decode the PzE chunks, joint states and bench states of a rosbag2 MCAP bag."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    data = BagData(Path(bag))
    tt: list[float] = []
    ts: list[bool] = []
    for f in mcap_files(Path(bag)):
        with open(f, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            for _schema, channel, message, msg in reader.iter_decoded_messages(log_time_order=True):
                kind = _topic_kind(channel.topic)
                if kind is None:
                    continue
                stamp = stamp_to_sec(msg.header.stamp)
                if kind == "bench":
                    tt.append(stamp)
                    ts.append(bool(msg.slipping))
                    data.scenario = str(msg.scenario)
                    data.seed = int(msg.seed)
                else:
                    data.stream.append((kind, stamp, bytes(message.data), msg))
    order = np.argsort(np.asarray(tt), kind="stable")
    data.truth_t = np.asarray(tt)[order]
    data.truth_slip = np.asarray(ts, bool)[order]
    if not any(k == "pze" for k, *_ in data.stream):
        raise ValueError(f"bag {bag} has no {RAW} messages")
    return data


def _chunk_arrays(msg) -> tuple[int, np.ndarray, int, float, float]:
    t0 = stamp_to_sec(msg.header.stamp)
    return int(msg.first_sample_index), np.asarray(msg.data, dtype=np.float32), int(msg.num_channels), t0, float(msg.sample_rate)


def _ns(t: float) -> int:
    return round(t * 1e9)


def offline_decisions(data: BagData, detector) -> list[tuple[int, bool, float]]:
    """(stamp [ns], slip, max probability) per frame, through the cores only.

    Mirrors the nodes exactly: malformed chunks skipped, chunk stamps in ns, frame stamps
    rounded to ns before the detector sees them, efforts by stamp (EffortBuffer).
    """
    ex = PzeFeatureExtractor(detector.feature_config)
    # The node's pairing (rsc_slip_detector.pairing) on a clock that never runs out: every
    # frame waits for the joint state that makes its pairing final, as the node does when
    # its joint states are not later than effort_wait.
    pairer = EffortPairer(EffortBuffer(detector.joint_names, 0.1), budget=1.0, clock=lambda: 0.0)
    pad = default_hand().pad
    loads = PadLoadStream(detector.channel_names, pad.rows, pad.cols, pad.pitch)
    detector.reset()
    out = []

    def decide(ready: list) -> None:
        for p in ready:
            d = detector.step(p.frame, p.effort, p.stamp, loads.at(p.stamp))
            out.append((_ns(p.stamp), bool(d.slip), float(d.probability.max())))

    for kind, stamp, _raw, msg in data.stream:
        if kind == "pzr":
            loads.add(stamp, msg.pads)  # the node's stamp_to_sec of the same stamp
            continue
        if kind == "joints":
            decide(pairer.add_joint_state(list(msg.name), list(msg.effort), stamp)[1])
            continue
        first, flat, c, t0, rate = _chunk_arrays(msg)
        if len(flat) != int(msg.num_samples) * c or len(msg.channel_names) != c:
            continue
        for f in ex.push_interleaved(first, flat, c, t0, rate):
            f.stamp = _ns(f.stamp) * 1e-9
            decide(pairer.add_frame(f, f.stamp))
    decide(pairer.release(flush=True))
    return out


def _frames_per_chunk(data: BagData, config: FeatureConfig) -> list[int]:
    ex = PzeFeatureExtractor(config)
    counts = []
    for kind, _stamp, _raw, msg in data.stream:
        if kind != "pze":
            counts.append(0)
            continue
        first, flat, c, t0, rate = _chunk_arrays(msg)
        if len(flat) != int(msg.num_samples) * c or len(msg.channel_names) != c:
            counts.append(0)
            continue
        counts.append(len(ex.push_interleaved(first, flat, c, t0, rate)))
    return counts


#: [s] the longest the two nodes may take to start and connect (the detector imports torch to
#: load its model file: seconds when idle, tens of seconds beside a busy loop on both cores).
STARTUP_TIMEOUT = 120.0


class ReplaySession:
    """The real ``pze_stream`` and ``slip_detector`` processes and a player node, started
    once; :meth:`play` sends one bag through them (any number of times, any pacing).

    Use as a context manager. See the module docstring for priming and pacing.
    """

    def __init__(self, detector_kind: str, config: FeatureConfig, log_dir: Path | None = None,
                 extra_args: list[str] | None = None, timeout: float = 30.0, pze_input: str = "features") -> None:
        if pze_input not in ("features", "raw"):
            raise ValueError(f"pze_input must be 'features' or 'raw', got {pze_input!r}")
        self.detector_kind, self.config, self.timeout = detector_kind, config, timeout
        #: ``raw``: no pze_stream process; slip_detector featurizes the chunks itself.
        self.pze_input = pze_input
        self.extra_args = list(extra_args or [])
        self.log_dir = Path(log_dir) if log_dir else None
        self.procs: list = []
        self.info: dict = {}

    def __enter__(self) -> ReplaySession:
        import rclpy
        from rclpy.context import Context
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.node import Node
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        from rsc_common.processes import start_node, wait_for
        from rsc_msgs.msg import PzeChunk, PzrFrame, SlipState

        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE)

        def overrides(topic: str, kind: str) -> list[str]:
            return ["-p", f"qos_overrides./{topic}.{kind}.reliability:=reliable",
                    "-p", f"qos_overrides./{topic}.{kind}.depth:=5000"]

        config = self.config
        stream_args = [*overrides(RAW, "subscription"), *overrides(FEATURES, "publisher"),
                       "-p", f"window_samples:={config.window_samples}", "-p", f"hop_samples:={config.hop_samples}",
                       "-p", f"band_edges_hz:={list(config.band_edges_hz)}"]
        # effort_wait 1 s: a replay reproduces the decisions, so a frame waits for the joint
        # state after it also when the player or the machine stalls past the live 10 ms.
        det_args = [*overrides(JOINTS, "subscription"), *overrides(PZR, "subscription"),
                    "-p", f"detector:={self.detector_kind}", "-p", "effort_wait:=1.0", *self.extra_args]
        if self.pze_input == "raw":
            det_args += [*overrides(RAW, "subscription"), "-p", "pze_input:=raw"]
        else:
            det_args += overrides(FEATURES, "subscription")
        log_dir = self.log_dir
        if log_dir:
            log_dir.mkdir(parents=True, exist_ok=True)
        self.ctx = Context()
        rclpy.init(context=self.ctx)
        self.node = Node("rsc_replay_player", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.got: list = []
        self.raw_pub = self.node.create_publisher(PzeChunk, RAW, qos)
        self.js_pub = self.node.create_publisher(JointState, JOINTS, qos)
        self.pzr_pub = self.node.create_publisher(PzrFrame, PZR, qos)
        self.node.create_subscription(SlipState, SLIP, self.got.append, qos)
        try:
            if self.pze_input == "features":
                self.procs.append(start_node("rsc_sensing", "pze_stream", stream_args,
                                             log_path=log_dir / "pze_stream.log" if log_dir else None))
            self.procs.append(start_node("rsc_slip_detector", "slip_detector", det_args,
                                         log_path=log_dir / "slip_detector.log" if log_dir else None))
            ok = wait_for(lambda: self.raw_pub.get_subscription_count() > 0 and self.js_pub.get_subscription_count() > 0
                          and self.pzr_pub.get_subscription_count() > 0 and self.node.count_publishers(SLIP) > 0,
                          max(self.timeout, STARTUP_TIMEOUT), self.spin)
            self.alive()
            if not ok:
                raise RuntimeError("the nodes did not connect in time")
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self

    def spin(self) -> None:
        self.ex.spin_once(timeout_sec=0.005)

    def alive(self) -> None:
        for p in self.procs:
            if p.poll() is not None:
                raise RuntimeError(f"a node exited early with code {p.returncode} (see logs in {self.log_dir})")

    def _prime(self, data: BagData) -> int:
        """Prime until a slip state with a valid effort comes back, then restart both nodes' streams."""
        from sensor_msgs.msg import JointState

        from rsc_common.conversions import sec_to_stamp
        from rsc_common.processes import wait_for
        from rsc_msgs.msg import PzeChunk

        config, got = self.config, self.got
        first_js = next((m for k, _s, _r, m in data.stream if k == "joints"), None)
        first_pze = next(m for k, _s, _r, m in data.stream if k == "pze")
        n_ch = int(first_pze.num_channels)
        n_prime = config.window_samples + config.hop_samples
        # Primed after the bag's end: the bag's first joint state then restarts the
        # detector's joint stream (stamped far before the primer's), as a fresh one would.
        t_prime = float(data.stream[-1][1]) + 10.0
        last = next(m for k, _s, _r, m in reversed(data.stream) if k == "pze")
        first_index = int(last.first_sample_index) + 100_000

        def chunk(first: int, n: int, c: int, t0: float) -> PzeChunk:
            m = PzeChunk()
            m.header.stamp = sec_to_stamp(t0)
            m.header.frame_id = first_pze.header.frame_id
            m.sample_rate = float(first_pze.sample_rate)
            m.first_sample_index = first
            m.num_channels, m.num_samples = c, n
            m.channel_names = list(first_pze.channel_names)[:c]
            m.data = [0.0] * (n * c)
            return m

        # (A message sent while a reader is still matching the writer can be lost: retry.)
        deadline = time.monotonic() + self.timeout
        attempt = 0
        while True:
            if time.monotonic() > deadline:
                self.alive()
                raise RuntimeError("no slip state with a valid joint effort came back while priming the pipeline")
            if first_js is not None:
                # The primer frames' effort, and a joint state after them (pairing final).
                js = JointState(name=list(first_js.name), effort=list(first_js.effort))
                for t in (t_prime + 0.01 * attempt, t_prime + 0.01 * attempt + 0.009):
                    js.header.stamp = sec_to_stamp(t)
                    self.js_pub.publish(js)
            n0 = len(got)
            # Sample indices after the bag's: pze_stream takes the primer as the stream going on.
            self.raw_pub.publish(chunk(first_index + attempt * 10 * n_prime, n_prime, n_ch, t_prime + 0.01 * attempt))
            attempt += 1
            if not wait_for(lambda n0=n0: len(got) > n0, 0.5, self.spin):
                self.alive()
                continue
            wait_for(lambda: False, 0.01, self.spin)
            if first_js is None or "no valid joint effort" not in got[-1].status_message:
                break
        self.raw_pub.publish(chunk(0, 1, 1, t_prime))  # rejected by pze_stream: both nodes restart clean
        wait_for(lambda: False, 0.05, self.spin)
        got.clear()
        return attempt

    def play(self, data: BagData, rate: float | None = None, max_ahead: int = 40) -> tuple[list[tuple[int, bool, float]], dict]:
        """Play ``data`` (``rate`` x bag time, or echo-paced when None); (stamp ns, slip, max p) per slip state."""
        from rsc_common.processes import wait_for

        got = self.got
        info: dict = {"lost_frames": 0, "timeouts": 0, "priming_attempts": self._prime(data)}
        t_wall0 = time.perf_counter()
        expected = self._send(data, rate, max_ahead, info)
        # The last frames wait for a joint state after them (their pairing is final only
        # then): the end of the bag is one, after effort_wait.
        wait_for(lambda: len(got) >= expected, self.timeout, self.spin)
        info["play_wall_s"] = time.perf_counter() - t_wall0
        info["expected_frames"] = expected
        info["received_frames"] = len(got)
        info["lost_frames"] = max(0, expected - len(got))
        info["late_effort_frames"] = sum("effort late" in m.status_message for m in got)
        out = [(m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec, bool(m.slip),
                float(max(m.probability)) if len(m.probability) else 0.0) for m in got]
        self.last_states = list(got)  # the SlipState messages of this play (diagnostics)
        got.clear()
        return out, info

    def _send(self, data: BagData, rate: float | None, max_ahead: int, info: dict) -> int:
        """Publish the bag's messages, paced; the number of slip states they should give."""
        counts = _frames_per_chunk(data, self.config)
        pubs = {"pze": self.raw_pub, "joints": self.js_pub, "pzr": self.pzr_pub}
        expected = 0
        sent: list[int] = []  # frames expected after each message sent
        # Bag order: the detector pairs a frame with its effort by stamp and waits for the
        # joint state that makes the pairing final, whichever of the two arrives first.
        t_wall0, t_bag0 = time.perf_counter(), data.stream[0][1]
        for (kind, stamp, raw, _msg), n_frames in zip(data.stream, counts, strict=True):
            if rate:
                self._pace_rate((stamp - t_bag0) / rate - (time.perf_counter() - t_wall0))
            elif len(sent) > max_ahead and not self._pace_echo(sent[-max_ahead - 1]):
                info["timeouts"] += 1
            pubs[kind].publish(raw)
            expected += n_frames
            sent.append(expected)
            self.ex.spin_once(timeout_sec=0.0)  # take what has arrived, never block the player
        return expected

    def _pace_rate(self, lag: float) -> None:
        """Wall-clock pacing: the next message is due in ``lag`` s (spinning meanwhile)."""
        from rsc_common.processes import wait_for

        if lag > 0:
            wait_for(lambda: False, lag, self.spin)  # the wait is the pace itself, not a dodge

    def _pace_echo(self, need: int) -> bool:
        """Echo pacing: at most max_ahead messages in flight (the detector keeps 4 s of
        joint states, so the efforts a frame needs are still there). Wait until ``need``
        slip states came back; False after ``timeout`` (the nodes are checked alive)."""
        from rsc_common.processes import wait_for

        got = self.got
        if len(got) >= need or wait_for(lambda: len(got) >= need, self.timeout, self.spin):
            return True
        self.alive()
        return False

    def __exit__(self, *exc: object) -> None:
        from rsc_common.processes import stop_process

        # No idle wait before SIGINT: a node notes a stop signal and stops between two
        # callbacks (rsc_common.node_runtime), never inside one.
        self.info["exit_codes"] = [stop_process(p) for p in self.procs]
        if getattr(self, "ex", None) is not None:
            import rclpy

            self.ex.shutdown()
            self.node.destroy_node()
            rclpy.try_shutdown(context=self.ctx)
            self.ex = None


def ros_decisions(
    data: BagData,
    detector_kind: str,
    config: FeatureConfig,
    rate: float | None = None,
    log_dir: Path | None = None,
    extra_args: list[str] | None = None,
    timeout: float = 30.0,
    max_ahead: int = 40,
    pze_input: str = "features",
) -> tuple[list[tuple[int, bool, float]], dict]:
    """Play the bag into the real nodes once; (stamp ns, slip, max p) per received slip state."""
    session = ReplaySession(detector_kind, config, log_dir, extra_args, timeout, pze_input)
    with session:
        out, info = session.play(data, rate, max_ahead)
    info["exit_codes"] = session.info["exit_codes"]
    return out, info


def score(data: BagData, decisions: list[tuple[int, bool, float]], detector: str) -> dict:
    t = np.array([d[0] for d in decisions], dtype=float) * 1e-9
    s = np.array([d[1] for d in decisions], bool)
    t_start = (float(data.truth_t[0]) + SCORE_START) if data.truth_t.size else 0.0
    sc = score_trial(t, s, data.truth_t, data.truth_slip, data.scenario, t_start=t_start)
    rep = aggregate([sc], detector)
    rep["detections"] = [list(iv) for iv in intervals(t, s)]
    rep["frames"] = len(decisions)
    return rep


def iter_flags(decisions) -> Iterator[tuple[int, bool]]:
    return ((ns, slip) for ns, slip, _p in decisions)


def main(argv: list[str]) -> int:
    """Replay a bag through the real pze_stream and slip_detector nodes (or --offline cores) and score it."""
    ap = argparse.ArgumentParser(prog="rsc replay", description=main.__doc__)
    ap.add_argument("bag", help="rosbag2 folder (metadata.yaml + .mcap) or an .mcap file")
    pace = ap.add_mutually_exclusive_group()
    pace.add_argument("--rate", type=float, help="play at RATE x bag time")
    pace.add_argument("--fast", action="store_true", help="as fast as the nodes answer (default)")
    ap.add_argument("--detector", choices=("gru", "baseline"), default="gru")
    ap.add_argument("--offline", action="store_true", help="run the cores without ROS processes")
    ap.add_argument("--pze-input", choices=("features", "raw"), default="features",
                    help="features: pze_stream and slip_detector processes (default); raw: slip_detector alone, "
                         "featurizing the chunks in its own process (its pze_input parameter)")
    ap.add_argument("--model", help="GRU model file (default: the shipped one)")
    ap.add_argument("--json", help="write the report here")
    ap.add_argument("--log-dir", help="node logs (default: build/replay-logs)")
    args = ap.parse_args(argv)
    if args.rate is not None and args.rate <= 0:
        ap.error("--rate must be > 0")
    from rsc_slip_detector.evaluation import make_detector

    t0 = time.perf_counter()
    data = read_bag(args.bag)
    det = make_detector(args.detector, args.model)
    if args.offline:
        decisions, info = offline_decisions(data, det), {"mode": "offline"}
    else:
        root = Path(os.environ.get("RSC_ROOT", "."))
        extra = ["-p", f"model_path:={Path(args.model).resolve()}"] if args.model else []
        decisions, info = ros_decisions(data, args.detector, det.feature_config, args.rate,
                                        Path(args.log_dir) if args.log_dir else root / "build" / "replay-logs", extra,
                                        pze_input=args.pze_input)
        info["mode"] = "ros"
        info["pze_input"] = args.pze_input
    rep = score(data, decisions, det.name)
    rep.update({"bag": str(args.bag), "scenario": data.scenario, "seed": data.seed, "replay": info,
                "wall_s": time.perf_counter() - t0,
                "pacing": "offline" if args.offline else (f"rate {args.rate}" if args.rate else "fast (echo-paced)")})
    text = json.dumps(rep, indent=2)
    if args.json:
        Path(args.json).parent.mkdir(parents=True, exist_ok=True)
        Path(args.json).write_text(text + "\n")
    print(text)
    return 0 if info.get("lost_frames", 0) == 0 else 1


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
