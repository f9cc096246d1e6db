"""``./rsc bench graph``: the product nodes' own capacity on the wall clock, no simulator.

A recorded bag's sensor topics (``tactile/pze/raw`` PzeChunk, ``joint_states``,
``tactile/pzr/frames``, ``hand/torque_base``, as the recorded CDR bytes) are played on
the WALL clock at x1, x2, x4, ... into the five product nodes (pze_stream,
slip_detector, contact_estimator, grasp_model, internal_force_controller: the
``closed_loop`` graph minus sim_bridge, ``use_sim_time`` false, no /clock, the nodes'
own QoS and pairing waits (the graph file's lockstep ``qos_overrides`` and ``effort_wait`` /
``model_wait`` / ``joint_wait`` dropped; ``--set`` adds any)), started as
separate processes (:class:`rsc_bringup.runner.GraphRunner`) and, second mode, composed
on one executor in one process (:func:`rsc_bringup.composed.run_composed`, through
``rsc graph run --composed``), and, third mode (``fused``), as four processes without
pze_stream: slip_detector with ``pze_input: raw`` makes the feature frames from the raw
chunks in its own process (no feature topic; its frames are counted by their slip states). Every (mode, rate) run starts a fresh graph in a ROS
domain of its own (domain_coordinator) with ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``.

Alone (``--modes alone``, or ``alone:NAME`` for one of :data:`ALONE`): each node in a
process of its own, fed the bag's recording of every topic it subscribes to (upstream
nodes' outputs as they were recorded: feature frames, contacts, grasp models, slip
states), so the node has a core to itself and the player the other. Each output message
is timed from the publish of the input message with its header stamp on the driving topic
(slip_detector: the feature frame, or the PzE chunk with ``slip_detector_raw``; the
controller: the slip state; contact_estimator: the PzR frame; grasp_model: the contact
set). This is what a machine with a core per node would see per hop; ``alone_layouts``
adds up the nodes of each layout (the rate all of them hold, their summed CPU per rate).

Playing. Message i is due at ``w0 + (t_i - t_0) / F`` (wall, monotonic), t_i its bag
time: the header stamp, except a PzE chunk, which is due when its last sample period
ends (``stamp + num_samples / sample_rate``), as a sensor delivers it; equal times go
in the bridge's order (PzE, joints, PzR, tau_base). The player sleeps until a message
is due and never spins during the play, so it cannot delay the graph; it keeps, per
PzE chunk, the wall time (CLOCK_REALTIME) just before it published it.

Observing. A probe in the same process subscribes (raw, deep queues: reliable where
the publisher is, best effort with a deep history on the best-effort feature frames)
``hand/torque_command``, ``slip/state``, ``tactile/pze/features``, ``contacts`` and
``grasp/model``, and takes each message's DDS reception time (``received_timestamp``
of the message info, CLOCK_REALTIME, stamped by the middleware on arrival, so the
probe's own Python does not enter the figures). Messages are taken after the play.
A torque command's header stamp is the PzE stamp of the slip state that drove it (the
newest sample of the feature window), so its latency is its reception time minus the
publish time of the PzE chunk that holds that sample (the first command per stamp
counts). Commands whose stamp is no feature frame's (tau_base stamps: watchdog
fallback) are counted apart (``commands_fallback``).

Before playing, the run waits (on conditions, with a timeout) until every node is in
the graph, every node has its input subscriptions, every player publisher is matched
with every subscriber discovered on its topic and every probe subscription with a
publisher; then it primes the graph (:func:`prime`): inputs stamped before the slice go
through until every stage has answered, which proves the links between the nodes are
matched too, and a rejected one-channel chunk restarts pze_stream's stream. To leave
room for the priming, a slice stamped before 2 s has every header stamp shifted by
whole seconds (``slice.stamps_shifted_s``); nothing else in the recorded bytes changes.

Report (JSON, and a table on stderr). Top level: ``bag``, ``slice`` (``start_s``,
``duration_s``, ``messages`` per input topic, ``pze_samples``, ``stamps_shifted_s``), ``rates``, ``modes``,
``machine`` (``cpus``, ``loadavg_before``, ``loadavg_after``, ``speed_ms_before``, ``speed_ms_after``: a
fixed single-thread workload's time, :func:`machine_speed_ms`), ``runs[mode][rate]``,
``capacity_factor[mode]``, ``targets``. Each run: ``rate``, ``achieved_rate`` (bag
seconds per wall second over the play), ``max_lateness_ms`` (the player behind its
schedule), ``latency_ms`` (``p50``, ``p95``, ``p99``, ``max``, ``n``: sensor stamp ->
torque command, wall clock), ``hops_ms`` (p50/p99 of chunk -> feature frame and chunk
-> slip state), ``p99_ratio_to_x1``, ``topics`` (``expected``, ``received``,
``dropped`` for ``features`` = samples/hop, ``slip_states`` = features, ``contacts`` =
PzR frames, ``commands`` = slip states; ``grasp_models`` received only),
``commands_total``, ``commands_fallback``, ``cpu_s`` (per node process, or
``composed``, and ``player``: utime + stime from /proc/<pid>/stat over the play),
``cpu_percent`` (the same per play wall second), ``play_wall_s``, ``priming_attempts``, ``priming_s``,
``ok`` (no drop and p99 <= 10 ms), ``exit_codes``, ``loadavg_1min``; or ``error``. Each (mode, rate) runs
``--repeats`` times (default 3, interleaved with the rates; top-level ``repeats``): its entry is the
worst run's (an error, else one not ok, else the highest p99), ``ok`` only if every run was, with
``repeats``, ``repeats_ok``, ``repeat_p99_ms`` and ``repeat_dropped`` (per run, in run order), so one
lucky run cannot make a rate held. ``capacity_factor``: the largest rate
that is ok with every lower rate tested ok too (0 if x1 fails). An alone run has
``topics`` with its one output (expected: one per driving message), ``latency_ms`` from
the driving message, and ``outputs_other`` (outputs with no driving message's stamp: the
controller's tau_base-stamped commands); ``alone_layouts[layout]``: ``nodes``,
``capacity_factor`` (the smallest of theirs), ``cpu_percent`` per rate (their sum).

Timings are wall-clock figures of whatever else the machine runs: the JSON carries the
load average; compare runs of one invocation, not across machines.
"""

from __future__ import annotations

import argparse
import array
import bisect
import gc
import json
import math
import os
import signal
import struct
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rsc_bringup.graph import GraphSpec, as_fused, as_streamed, load_graph

RAW, JOINTS, PZR, BASE = "/tactile/pze/raw", "/joint_states", "/tactile/pzr/frames", "/hand/torque_base"
FEATURES, SLIP, CONTACTS, MODEL, CMD = (
    "/tactile/pze/features", "/slip/state", "/contacts", "/grasp/model", "/hand/torque_command",
)
#: Played topics, in the bridge's publishing order (ties of due times keep it).
INPUTS = (RAW, JOINTS, PZR, BASE)
#: Each node's input subscriptions that must exist before the play starts.
NODE_INPUTS = {
    "pze_stream": (RAW,),
    "slip_detector": (FEATURES, JOINTS),
    "contact_estimator": (PZR, JOINTS),
    "grasp_model": (CONTACTS,),
    "internal_force_controller": (MODEL, SLIP, BASE),
}
#: The same without pze_stream: slip_detector takes the raw chunks (``pze_input: raw``).
FUSED_NODE_INPUTS = {**{k: v for k, v in NODE_INPUTS.items() if k != "pze_stream"}, "slip_detector": (RAW, JOINTS)}
#: The modes: five processes; the five nodes composed in one process; four processes,
#: slip_detector featurizing the raw chunks in its own process (no pze_stream).
MODES = ("processes", "composed", "fused")
#: ``alone:NAME`` modes: one node in a process of its own, fed the bag's recording of every
#: topic it subscribes to (the upstream nodes' outputs included, as they were recorded), on
#: the wall clock; what it publishes is timed against the input message that drove it
#: (same header stamp). NAME -> (node, pze_input or None, inputs, output, driving input).
#: ``slip_detector_raw`` is slip_detector with ``pze_input: raw`` (the fused layout's).
ALONE = {
    "pze_stream": ("pze_stream", None, (RAW,), FEATURES, RAW),
    "slip_detector": ("slip_detector", "features", (FEATURES, JOINTS, PZR), SLIP, FEATURES),
    "slip_detector_raw": ("slip_detector", "raw", (RAW, JOINTS, PZR), SLIP, RAW),
    "contact_estimator": ("contact_estimator", None, (PZR, JOINTS), CONTACTS, PZR),
    "grasp_model": ("grasp_model", None, (CONTACTS,), MODEL, CONTACTS),
    "internal_force_controller": ("internal_force_controller", None, (SLIP, MODEL, BASE), CMD, SLIP),
}
#: The nodes of each layout, alone: a machine with a core for each holds the rates all of them hold.
ALONE_LAYOUTS = {
    "processes": ("pze_stream", "slip_detector", "contact_estimator", "grasp_model", "internal_force_controller"),
    "fused": ("slip_detector_raw", "contact_estimator", "grasp_model", "internal_force_controller"),
}
#: Every topic the bench can play, in the bridge's (then the graph's) order for equal due times.
PLAYABLE = (*INPUTS, FEATURES, CONTACTS, MODEL, SLIP)
P99_TARGET_MS = 10.0
#: Header stamps below this are the priming's; a slice that starts earlier is shifted.
PRIME_ROOM_NS = 2_000_000_000
DEFAULT_BAG = "bags/closed_loop_tri_asym_10N_seed0"


# -- the bag ------------------------------------------------------------------------------
@dataclass
class Recording:
    """A slice of a bag's sensor topics, in play order."""

    due_ns: np.ndarray  # (N,) int64 bag time at which each message is due [ns]
    topic: list[str]
    raw: list[bytes]
    chunk_stamp_ns: np.ndarray  # (C,) PzE chunk stamps (sample 0), increasing [ns]
    chunk_index: np.ndarray  # (C,) position of each chunk in the play order
    pze_samples: int
    counts: dict[str, int] = field(default_factory=dict)
    first_stamp_ns: int = 0  # the earliest header stamp of the slice (after the shift)
    shift_s: int = 0  # whole seconds added to every header stamp (room for the priming)


#: Iterations of :func:`machine_speed_ms`'s workload (~30-60 ms on the development VM).
SPEED_ITERATIONS = 2000


def machine_speed_ms(repeats: int = 3) -> float:
    """Wall time [ms] of a fixed single-thread workload shaped like the nodes' per-message
    work (small numpy reductions, struct decoding, dict and float arithmetic in Python), the
    best of ``repeats``. A virtual machine's host can slow it down by 2x for an hour without
    any load inside it (the load average does not show it); the reports carry it before and
    after the runs, so runs of different moments are compared at the machine's speed."""
    payload = struct.pack("<12d", *range(12))
    best = math.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        acc: dict[str, float] = {}
        for i in range(SPEED_ITERATIONS):
            arr = np.frombuffer(payload, dtype="<f8")
            lo, hi = float(arr.min()), float(arr.max())
            vals = struct.unpack_from("<6d", payload, 8 * (i % 6))
            acc[f"k{i % 8}"] = acc.get(f"k{i % 8}", 0.0) + (hi - lo) * 0.5 + sum(vals) / (1.0 + i)
        best = min(best, time.perf_counter() - t0)
    return round(best * 1e3, 2)


def cdr_stamp_ns(data: bytes) -> int:
    """header.stamp [ns] of a CDR-serialized message whose first field is a std_msgs/Header."""
    fmt = "<iI" if data[1] == 1 else ">iI"  # encapsulation CDR_LE / CDR_BE
    sec, nanosec = struct.unpack_from(fmt, data, 4)
    return sec * 1_000_000_000 + nanosec


def shift_stamp(data: bytes, seconds: int) -> bytes:
    """The same CDR message with ``seconds`` added to its header.stamp.sec."""
    out = bytearray(data)
    fmt = "<i" if data[1] == 1 else ">i"
    struct.pack_into(fmt, out, 4, struct.unpack_from(fmt, data, 4)[0] + seconds)
    return bytes(out)


def load_recording(bag: Path, start: float = 0.0, duration: float | None = None,
                   topics: tuple[str, ...] = INPUTS, needs: str = RAW) -> Recording:
    """The messages of ``topics`` (default: the sensor topics) in ``bag`` due in
    [start, start + duration) (bag time, s, from its first). A PzE chunk is due when its
    last sample period ends; any other message at its header stamp. The slice must hold a
    ``needs`` message (the stream that drives what is measured)."""
    if any(t not in PLAYABLE for t in topics):
        raise ValueError(f"cannot play {[t for t in topics if t not in PLAYABLE]}: playable topics are {list(PLAYABLE)}")
    order = [t for t in PLAYABLE if t in topics]
    from mcap.reader import make_reader
    from rclpy.serialization import deserialize_message

    from rsc_msgs.msg import PzeChunk
    from rsc_slip_detector.replay import mcap_files

    items: list[tuple[int, int, str, bytes, int]] = []
    for f in mcap_files(Path(bag)):
        with open(f, "rb") as fh:
            for _schema, channel, message in make_reader(fh).iter_messages():
                topic = "/" + channel.topic.lstrip("/")
                if topic not in order:
                    continue
                data = bytes(message.data)
                stamp = cdr_stamp_ns(data)
                due, n = stamp, 0
                if topic == RAW:
                    msg = deserialize_message(data, PzeChunk)
                    n = int(msg.num_samples)
                    due = stamp + round(n / float(msg.sample_rate) * 1e9)
                items.append((due, order.index(topic), topic, data, n))
    if not items:
        raise ValueError(f"bag {bag} has none of the topics {order}")
    items.sort(key=lambda it: (it[0], it[1]))
    t0 = items[0][0] + round(start * 1e9)
    t1 = t0 + round(duration * 1e9) if duration is not None else None
    items = [it for it in items if it[0] >= t0 and (t1 is None or it[0] < t1)]
    if not any(it[2] == needs for it in items):
        raise ValueError(f"no {needs} message in the slice start={start} s, duration={duration} s of {bag}")
    # The priming (see run_once) is stamped before the slice: make room for it.
    first = min(cdr_stamp_ns(it[3]) for it in items)
    shift = max(0, -(-(PRIME_ROOM_NS - first) // 1_000_000_000))
    if shift:
        items = [(d + shift * 1_000_000_000, k, t, shift_stamp(b, shift), n) for d, k, t, b, n in items]
    chunks = [(cdr_stamp_ns(it[3]), i) for i, it in enumerate(items) if it[2] == RAW]
    rec = Recording(
        due_ns=np.array([it[0] for it in items], dtype=np.int64),
        topic=[it[2] for it in items],
        raw=[it[3] for it in items],
        chunk_stamp_ns=np.array([c[0] for c in chunks], dtype=np.int64),
        chunk_index=np.array([c[1] for c in chunks], dtype=np.int64),
        pze_samples=sum(it[4] for it in items),
    )
    if np.any(np.diff(rec.chunk_stamp_ns) <= 0):
        raise ValueError(f"{bag}: PzE chunk stamps are not increasing")
    rec.counts = {t: rec.topic.count(t) for t in order}
    rec.first_stamp_ns, rec.shift_s = first + shift * 1_000_000_000, shift
    return rec


def bench_graph_spec(overrides: list[str] | None = None, fused: bool = False) -> GraphSpec:
    """``closed_loop`` without sim_bridge, on the wall clock (nothing publishes /clock), with
    the nodes' own QoS: the graph file's ``qos_overrides`` serve the lockstep simulator
    (which waits for the graph); a hand does not wait. ``fused``: without pze_stream,
    slip_detector with ``pze_input: raw``. ``overrides`` (``node.param=value``) apply last."""
    g = as_streamed(load_graph("closed_loop"))  # no lockstep QoS, no lockstep waits (effort_wait, ...)
    if fused:
        g = as_fused(g)
    g.nodes = [n for n in g.nodes if n.name != "sim_bridge"]
    g.name, g.use_sim_time = "bench_graph", False
    for n in g.nodes:
        n.required = False
        n.parameters = {k: v for k, v in n.parameters.items() if k != "use_sim_time"}
    g.connections = [c for c in dict.fromkeys([*g.connections, JOINTS])]
    return g.with_overrides(overrides or [])


def alone_graph_spec(name: str, overrides: list[str] | None = None) -> GraphSpec:
    """The bench graph (:func:`bench_graph_spec`) with only the node of ``ALONE[name]``, and
    its inputs and output as the connections to wait for."""
    node, pze_input, inputs, output, _ = ALONE[name]
    g = bench_graph_spec(overrides, fused=pze_input == "raw")
    g.nodes = [n for n in g.nodes if n.name == node]
    g.connections = [*inputs, output]
    g.name = f"bench_alone_{name}"
    return g


def parse_modes(text: str) -> list[str]:
    """``--modes``: a comma-separated choice of :data:`MODES`, ``alone`` (every node of
    :data:`ALONE`) and ``alone:NAME``; ValueError naming what is not one."""
    out: list[str] = []
    for m in (m.strip() for m in text.split(",")):
        if not m:
            continue
        if m == "alone":
            out += [f"alone:{k}" for k in ALONE]
        elif m in MODES or (m.startswith("alone:") and m.split(":", 1)[1] in ALONE):
            out.append(m)
        else:
            raise ValueError(f"unknown mode {m!r}: a comma-separated choice of {', '.join(MODES)}, alone, "
                             f"alone:NAME with NAME one of {', '.join(ALONE)}")
    if not out:
        raise ValueError("no mode given")
    return list(dict.fromkeys(out))


def alone_layouts(report_runs: dict[str, dict[str, Any]], capacity: dict[str, float]) -> dict[str, Any]:
    """For each layout whose nodes all ran alone: the largest rate all of them hold (a machine
    with a core for each node), and, per rate, the sum of their CPU [% of one core]."""
    out: dict[str, Any] = {}
    for layout, names in ALONE_LAYOUTS.items():
        modes = [f"alone:{n}" for n in names]
        if not all(m in report_runs for m in modes):
            continue
        rates = set.intersection(*(set(report_runs[m]) for m in modes))
        cpu = {}
        for key in sorted(rates, key=float):
            runs = [report_runs[m][key] for m in modes]
            if all("cpu_percent" in r for r in runs):
                cpu[key] = round(sum(v for r in runs for n, v in r["cpu_percent"].items() if n != "player"), 1)
        out[layout] = {"nodes": list(names), "capacity_factor": min(capacity[m] for m in modes), "cpu_percent": cpu}
    return out


def graph_yaml(g: GraphSpec) -> dict[str, Any]:
    return {
        "name": g.name, "use_sim_time": g.use_sim_time, "connections": list(g.connections),
        "nodes": [{"package": n.package, "executable": n.executable, "name": n.name, "namespace": n.namespace,
                   "parameters": dict(n.parameters), "remappings": dict(n.remappings)} for n in g.nodes],
    }


def expected_features(samples: int) -> int:
    """Frames pze_stream makes from ``samples`` continuous samples (its default window and hop)."""
    from rsc_sensing.pze_stream_node import PARAMS

    d = {p.name: p.default for p in PARAMS}
    w, h = int(d["window_samples"]), int(d["hop_samples"])
    return 0 if samples < w else (samples - w) // h + 1


# -- process accounting -------------------------------------------------------------------
_TICK = os.sysconf("SC_CLK_TCK")


def cpu_seconds(pid: int, main_thread: bool = False) -> float:
    """utime + stime of a process [s], or of its main thread only (NaN if it is gone)."""
    try:
        text = Path(f"/proc/{pid}/task/{pid}/stat" if main_thread else f"/proc/{pid}/stat").read_text()
    except OSError:
        return float("nan")
    fields = text[text.rfind(")") + 2:].split()
    return (int(fields[11]) + int(fields[12])) / _TICK


def _stats(values_ms: list[float]) -> dict[str, float]:
    a = np.asarray(values_ms, dtype=float)
    if a.size == 0:
        return {"p50": float("nan"), "p95": float("nan"), "p99": float("nan"), "max": float("nan"), "n": 0}
    p50, p95, p99 = np.percentile(a, [50, 95, 99])
    return {"p50": float(p50), "p95": float(p95), "p99": float(p99), "max": float(a.max()), "n": int(a.size)}


# -- one run ------------------------------------------------------------------------------
def topic_types() -> dict[str, type]:
    """The message type of every playable or observed topic."""
    from sensor_msgs.msg import JointState

    from rsc_msgs.msg import ContactSet, GraspModel, PzeChunk, PzeFeatures, PzrFrame, SlipState, TorqueCommand

    return {RAW: PzeChunk, JOINTS: JointState, PZR: PzrFrame, BASE: TorqueCommand, FEATURES: PzeFeatures,
            SLIP: SlipState, CONTACTS: ContactSet, MODEL: GraspModel, CMD: TorqueCommand}


def _publisher_qos() -> dict[str, Any]:
    """The QoS of each topic's publisher in the graph (the player stands in for it)."""
    from rsc_common.qos import LATCHED, RELIABLE, SENSOR

    return {RAW: SENSOR, JOINTS: SENSOR, PZR: SENSOR, FEATURES: SENSOR, BASE: RELIABLE, SLIP: RELIABLE,
            CONTACTS: RELIABLE, MODEL: LATCHED}


class Probe:
    """Publishers of the played topics and raw, deep subscriptions to the graph's outputs.

    Default: the sensor topics into the graph (``fused``: without pze_stream), its five
    outputs observed. ``alone``: one :data:`ALONE` entry, its inputs played, its output observed.
    """

    def __init__(self, node: Any, depth: int, fused: bool = False, alone: str | None = None) -> None:
        from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

        self.node = node
        types, qos = topic_types(), _publisher_qos()
        if alone is not None:
            name, _, inputs, output, _ = ALONE[alone]
            self.node_inputs: dict[str, tuple[str, ...]] = {name: inputs}
            observed = [output]
        else:
            inputs = INPUTS
            self.node_inputs = FUSED_NODE_INPUTS if fused else NODE_INPUTS
            #: Fused: no feature topic (slip_detector makes its frames in its own process).
            observed = [SLIP, CONTACTS, MODEL, CMD] if fused else [FEATURES, SLIP, CONTACTS, MODEL, CMD]
        self.fused, self.alone = fused, alone
        self.pubs = {t: node.create_publisher(types[t], t, qos[t]) for t in inputs}
        deep = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.RELIABLE)
        deep_be = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.got: dict[str, list[tuple[int, int]]] = {t: [] for t in (FEATURES, SLIP, CONTACTS, MODEL, CMD)}
        self.subs = [node.create_subscription(types[t], t, self._recorder(self.got[t]),
                                              deep_be if t == FEATURES else deep, raw=True) for t in observed]

    @staticmethod
    def _recorder(out: list[tuple[int, int]]) -> Callable[[bytes, dict], None]:
        def on_message(data: bytes, info: dict) -> None:
            out.append((cdr_stamp_ns(data), int(info["received_timestamp"])))

        return on_message

    def not_ready(self) -> list[str]:
        """What keeps the play from starting (empty when ready)."""
        node = self.node
        out = []
        for name, topics in self.node_inputs.items():
            for t in topics:
                if not any(i.node_name == name for i in node.get_subscriptions_info_by_topic(t)):
                    out.append(f"{name} has no subscription on {t}")
        for t, pub in self.pubs.items():
            found = len(node.get_subscriptions_info_by_topic(t))
            if found == 0 or pub.get_subscription_count() < found:
                out.append(f"{t}: {pub.get_subscription_count()} of {found} subscribers matched")
        for sub in self.subs:
            if sub.get_publisher_count() == 0:
                out.append(f"probe subscription {sub.topic_name} has no publisher")
        return out


def play(rec: Recording, pubs: dict[str, Any], rate: float) -> tuple[np.ndarray, dict[str, float]]:
    """Publish ``rec`` at ``rate`` x bag time; the wall time [ns, CLOCK_REALTIME] of each publish."""
    n = len(rec.raw)
    offs = ((rec.due_ns - rec.due_ns[0]) / rate).astype(np.int64).tolist()
    publish = [pubs[t].publish for t in rec.topic]
    raw = rec.raw
    sent = [0] * n
    late = 0
    gc_was = gc.isenabled()
    gc.disable()  # no collector pause inside the measurement
    try:
        w0 = time.monotonic_ns() + 2_000_000
        for i in range(n):
            due = w0 + offs[i]
            now = time.monotonic_ns()
            if due > now:
                time.sleep((due - now) * 1e-9)
            else:
                late = max(late, now - due)
            sent[i] = time.time_ns()
            publish[i](raw[i])
    finally:
        if gc_was:
            gc.enable()
    sent_ns = np.array(sent, dtype=np.int64)
    span_wall = (sent_ns[-1] - sent_ns[0]) * 1e-9
    span_bag = (rec.due_ns[-1] - rec.due_ns[0]) * 1e-9
    return sent_ns, {
        "achieved_rate": span_bag / span_wall if span_wall > 0 else float("nan"),
        "max_lateness_ms": late * 1e-6,
        "play_wall_s": span_wall,
    }


def first_per_stamp(msgs: list[tuple[int, int]], t0: int) -> dict[int, int]:
    """{header stamp: earliest reception} of the messages stamped at or after ``t0`` [ns]."""
    out: dict[int, int] = {}
    for s, r in msgs:
        if s >= t0 and (s not in out or r < out[s]):
            out[s] = r
    return out


def chunk_sent_for(rec: Recording, sent_ns: np.ndarray) -> Callable[[int], int | None]:
    """stamp [ns] -> publish time [ns] of the PzE chunk that holds the sample of that stamp."""
    chunk_sent = sent_ns[rec.chunk_index]
    stamps = rec.chunk_stamp_ns.tolist()

    def sent_for(stamp: int) -> int | None:
        i = bisect.bisect_right(stamps, stamp + 1000) - 1  # 1 us: stamps rounded to the ns
        return None if i < 0 else int(chunk_sent[i])

    return sent_for


def analyse(rec: Recording, sent_ns: np.ndarray, got: dict[str, list[tuple[int, int]]],
            fused: bool = False) -> dict[str, Any]:
    """Counts, drops and latencies of one run (see the module docstring)."""
    sent_for = chunk_sent_for(rec, sent_ns)

    def since_chunk(stamp: int, recv: int) -> float | None:
        w = sent_for(stamp)
        return None if w is None else (recv - w) * 1e-6

    t0 = rec.first_stamp_ns
    feats, slips, cmds = first_per_stamp(got[FEATURES], t0), first_per_stamp(got[SLIP], t0), first_per_stamp(got[CMD], t0)
    frame_stamps = set(feats) | set(slips)
    driven = {s: r for s, r in cmds.items() if s in frame_stamps}
    lat = [v for s, r in driven.items() if (v := since_chunk(s, r)) is not None]
    n_feat = expected_features(rec.pze_samples)
    expected = {"features": n_feat, "slip_states": n_feat, "contacts": rec.counts[PZR], "commands": n_feat}
    received = {"features": len(feats), "slip_states": len(slips), "contacts": len(first_per_stamp(got[CONTACTS], t0)),
                "commands": len(driven)}
    topics: dict[str, dict[str, int | None]] = {
        k: {"expected": expected[k], "received": received[k], "dropped": max(0, expected[k] - received[k])} for k in expected
    }
    if fused:  # no feature topic: its frames are counted by their slip states
        topics["features"] = {"expected": None, "received": None, "dropped": None}
    topics["grasp_models"] = {"expected": None, "received": sum(1 for st, _ in got[MODEL] if st >= t0),
                              "dropped": None}
    hop = {}
    for name, d in (("slip_states", slips),) if fused else (("features", feats), ("slip_states", slips)):
        st = _stats([v for s, r in d.items() if (v := since_chunk(s, r)) is not None])
        hop[name] = {"p50": st["p50"], "p99": st["p99"]}
    return {
        "latency_ms": _stats(lat),
        "hops_ms": hop,
        "topics": topics,
        "commands_total": sum(1 for st, _ in got[CMD] if st >= t0),
        "commands_fallback": len(cmds) - len(driven),
    }


def alone_expected(rec: Recording, alone: str) -> int:
    """Outputs a node alone owes: one per frame of the PzE samples, or per driving stamp."""
    driver = ALONE[alone][4]
    if driver == RAW:
        return expected_features(rec.pze_samples)
    return len({cdr_stamp_ns(b) for b, t in zip(rec.raw, rec.topic, strict=True) if t == driver})


def analyse_alone(rec: Recording, sent_ns: np.ndarray, got: dict[str, list[tuple[int, int]]], alone: str) -> dict[str, Any]:
    """Counts, drops and latencies of a node alone: each output message is timed from the
    publish of the input message with its header stamp on the driving topic (a PzE-driven
    output: from the chunk that holds its newest sample)."""
    _, _, _, output, driver = ALONE[alone]
    outs = first_per_stamp(got[output], rec.first_stamp_ns)
    if driver == RAW:
        sent_for = chunk_sent_for(rec, sent_ns)
    else:
        sent_for = {cdr_stamp_ns(rec.raw[i]): int(sent_ns[i]) for i, t in enumerate(rec.topic) if t == driver}.get
    expected = alone_expected(rec, alone)
    lat = [(r - w) * 1e-6 for st, r in outs.items() if (w := sent_for(st)) is not None]
    key = output.lstrip("/").replace("/", "_")
    return {
        "latency_ms": _stats(lat),
        "topics": {key: {"expected": expected, "received": len(lat), "dropped": max(0, expected - len(lat))}},
        "outputs_other": len(outs) - len(lat),
    }


def _drain(spin: Callable[[], None], probe: Probe, rec: Recording, expected: dict[str, int], quiet_s: float = 1.0,
           cap_s: float = 30.0) -> None:
    """Take what the probe received until every expected message is in (counted as
    :func:`analyse` counts them), or nothing new came for ``quiet_s``."""
    keys = (FEATURES, SLIP, CONTACTS, CMD)
    t0 = rec.first_stamp_ns

    def complete() -> bool:
        got = probe.got
        if probe.alone is not None:
            out = ALONE[probe.alone][3]
            return len({st for st, _ in got[out] if st >= t0}) >= expected[out]
        slips = {st for st, _ in got[SLIP] if st >= t0}
        return ((probe.fused or len({st for st, _ in got[FEATURES] if st >= t0}) >= expected[FEATURES])
                and len(slips) >= expected[SLIP]
                and len({st for st, _ in got[CONTACTS] if st >= t0}) >= expected[CONTACTS]
                and len({st for st, _ in got[CMD] if st in slips}) >= expected[CMD])

    t_end = time.monotonic() + cap_s
    last, last_change, checked = None, time.monotonic(), 0.0
    while time.monotonic() < t_end:
        spin()
        now = time.monotonic()
        counts = tuple(len(probe.got[k]) for k in (*keys, MODEL))
        if counts != last:
            last, last_change = counts, now
            if now - checked > 0.05:  # a few sets of ~1000 stamps: not after every message
                checked = now
                if complete():
                    return
        elif now - last_change > quiet_s:
            return


def _wait_ready(spin: Callable[[], None], probe: Probe, alive: Callable[[], None], timeout: float,
                missing_nodes: Callable[[], list[str]]) -> None:
    t0 = time.monotonic()
    while True:
        alive()
        why = missing_nodes() + probe.not_ready()
        if not why:
            return
        if time.monotonic() - t0 > timeout:
            raise RuntimeError(f"graph not ready after {timeout:.0f} s: {why}")
        spin()


def prime(spin: Callable[[], None], probe: Probe, rec: Recording, alive: Callable[[], None], timeout: float) -> int:
    """Push data through every link until each stage has answered; returns the attempts.

    Discovery by the probe does not prove that the nodes matched one another (a sample
    sent before that is lost on a best-effort link). So, as ``rsc replay`` does, the
    player sends stamped-before-the-slice inputs (zero PzE chunks, and the slice's first
    message of every other played topic, restamped) until features, a slip state, a
    command stamped with a slip state's stamp, contacts and a grasp model came back (a
    node alone: its output), then a one-channel chunk that pze_stream (or a raw-input
    detector) rejects with a stream restart, so the slice starts a fresh stream.
    """
    from rclpy.serialization import deserialize_message

    from rsc_msgs.msg import PzeChunk

    types = topic_types()
    first = {t: rec.raw[rec.topic.index(t)] for t in PLAYABLE if t in rec.topic}
    extra = [(t, deserialize_message(first[t], types[t])) for t in first if t != RAW]
    chunk0 = deserialize_message(first[RAW], PzeChunk) if RAW in first else None
    # One feature frame of the default layout, and more.
    n_prime = 2 * int(chunk0.num_samples) + 64 + 16 if chunk0 is not None else 0

    def chunk(index: int, n: int, c: int, stamp_ns: int) -> Any:
        assert chunk0 is not None
        m = PzeChunk()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(stamp_ns, 1_000_000_000)
        m.header.frame_id = chunk0.header.frame_id
        m.sample_rate = chunk0.sample_rate
        m.first_sample_index, m.num_channels, m.num_samples = index, c, n
        m.channel_names = list(chunk0.channel_names)[:c]
        m.data = array.array("f", bytes(4 * n * c))
        return m

    if probe.alone is not None:
        want = [ALONE[probe.alone][3]]
    else:
        want = [None if probe.fused else FEATURES, SLIP, CONTACTS if PZR in first else None,
                MODEL if PZR in first else None, CMD if BASE in first else None]
        want = [w for w in want if w is not None]

    def answered(topic: str) -> bool:
        if topic == CMD and probe.alone is None:  # a command that answers a slip state (not a tau_base fallback)
            slips = {st for st, _ in probe.got[SLIP]}
            return any(st in slips for st, _ in probe.got[CMD])
        return bool(probe.got[topic])

    deadline = time.monotonic() + timeout
    attempt = 0
    stamp = 500_000_000
    while not all(answered(w) for w in want):
        if time.monotonic() > deadline:
            missing = [w for w in want if not answered(w)]
            raise RuntimeError(f"priming: nothing came back on {missing} within {timeout:.0f} s")
        alive()
        stamp = 500_000_000 + min(attempt, 60) * 20_000_000  # [0.5, 1.7] s: before the slice
        for topic, msg in extra:
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(stamp, 1_000_000_000)
            probe.pubs[topic].publish(msg)
        if chunk0 is not None:
            probe.pubs[RAW].publish(chunk((attempt + 1) * 10 * n_prime, n_prime, int(chunk0.num_channels), stamp))
        attempt += 1
        t_end = time.monotonic() + 0.5
        while time.monotonic() < t_end and not all(answered(w) for w in want):
            spin()
    if chunk0 is not None:  # rejected by pze_stream: the slice starts a fresh stream
        probe.pubs[RAW].publish(chunk(0, 1, 1, stamp))
    for v in probe.got.values():
        v.clear()
    return attempt


def run_once(mode: str, rate: float, rec: Recording, graph: GraphSpec, log_dir: Path,
             connect_timeout: float = 120.0) -> dict[str, Any]:
    """One fresh graph in its own ROS domain, one play at ``rate``; the run's report."""
    import domain_coordinator
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node

    from rsc_bringup.runner import GraphRunner
    from rsc_common.processes import stop_process

    log_dir.mkdir(parents=True, exist_ok=True)
    n_feat = expected_features(rec.pze_samples)
    depth = max(1000, 4 * len(rec.raw))
    alone = mode.split(":", 1)[1] if mode.startswith("alone:") else None
    if alone is not None:
        expected = {ALONE[alone][3]: alone_expected(rec, alone)}
    else:
        expected = {FEATURES: n_feat, SLIP: n_feat, CONTACTS: rec.counts[PZR], CMD: n_feat}
    report: dict[str, Any] = {"rate": rate}
    load0 = os.getloadavg()
    if mode in ("processes", "fused") or alone is not None:
        runner = GraphRunner(graph, log_dir, isolate=True)
        holder: dict[str, Probe] = {}
        try:
            runner.start(before_launch=lambda node: holder.setdefault(
                "probe", Probe(node, depth, mode == "fused", alone=alone)))
            probe = holder["probe"]

            def alive() -> None:
                bad = runner.failed()
                if bad:
                    raise RuntimeError(runner._describe_failures(bad, "failed"))

            _wait_ready(lambda: runner.spin_once(0.02), probe, alive, connect_timeout, runner.missing)
            t_prime = time.monotonic()
            report["priming_attempts"] = prime(lambda: runner.spin_once(0.02), probe, rec, alive, connect_timeout)
            report["priming_s"] = round(time.monotonic() - t_prime, 3)
            pids = {p.name: p.proc.pid for p in runner.procs}
            report.update(_measured_play(rec, rate, probe, pids, lambda: runner.spin_once(0.02), expected))
            alive()
        finally:
            report["exit_codes"] = runner.stop()
    elif mode == "composed":
        with domain_coordinator.domain_id() as domain:
            env = os.environ.copy()
            env.update({"ROS_DOMAIN_ID": str(domain), "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST"})
            gfile = log_dir / "graph.yaml"
            gfile.write_text(yaml.safe_dump(graph_yaml(graph), sort_keys=False))
            cmd = [sys.executable, "-m", "rsc_bringup.cli", "graph", "run", str(gfile), "--composed", "--log-dir", str(log_dir)]
            ctx = Context()
            rclpy.init(context=ctx, domain_id=domain)
            node = Node("rsc_bench_probe", context=ctx)
            ex = SingleThreadedExecutor(context=ctx)
            ex.add_node(node)
            proc = None
            try:
                probe = Probe(node, depth)
                with open(log_dir / "composed.log", "wb") as out:
                    proc = subprocess.Popen(cmd, stdout=out, stderr=subprocess.STDOUT, env=env)
                missing = GraphRunner(graph, log_dir, probe=node).missing

                def alive() -> None:
                    if proc.poll() is not None:
                        tail = (log_dir / "composed.log").read_text(errors="replace").splitlines()[-15:]
                        raise RuntimeError(f"composed graph exited with {proc.returncode}:\n" + "\n".join(tail))

                def spin() -> None:
                    ex.spin_once(timeout_sec=0.02)

                _wait_ready(spin, probe, alive, connect_timeout, missing)
                t_prime = time.monotonic()
                report["priming_attempts"] = prime(spin, probe, rec, alive, connect_timeout)
                report["priming_s"] = round(time.monotonic() - t_prime, 3)
                report.update(_measured_play(rec, rate, probe, {"composed": proc.pid}, spin, expected))
                alive()
            finally:
                report["exit_codes"] = {"composed": stop_process(proc) if proc is not None else -1}
                ex.shutdown()
                node.destroy_node()
                rclpy.try_shutdown(context=ctx)
    else:
        raise ValueError(f"unknown mode {mode!r}")
    report["loadavg_1min"] = {"before": round(load0[0], 2), "after": round(os.getloadavg()[0], 2)}
    return report


def _measured_play(rec: Recording, rate: float, probe: Probe, pids: dict[str, int], spin: Callable[[], None],
                   expected: dict[str, int]) -> dict[str, Any]:
    me = os.getpid()
    cpu0 = {n: cpu_seconds(p) for n, p in pids.items()} | {"player": cpu_seconds(me)}
    main0 = {n: cpu_seconds(p, main_thread=True) for n, p in pids.items()}
    sent_ns, pace = play(rec, probe.pubs, rate)
    cpu1 = {n: cpu_seconds(p) for n, p in pids.items()} | {"player": cpu_seconds(me)}
    main1 = {n: cpu_seconds(p, main_thread=True) for n, p in pids.items()}
    _drain(spin, probe, rec, expected)
    out = dict(pace)
    if probe.alone is not None:
        out.update(analyse_alone(rec, sent_ns, probe.got, probe.alone))
    else:
        out.update(analyse(rec, sent_ns, probe.got, probe.fused))
    cpu = {n: round(cpu1[n] - cpu0[n], 3) for n in cpu0}
    out["cpu_s"] = cpu
    wall = pace["play_wall_s"]
    out["cpu_percent"] = {n: round(100.0 * v / wall, 1) if wall > 0 else float("nan") for n, v in cpu.items()}
    # The spinning thread (callbacks, message conversion); the rest is the middleware's threads.
    out["cpu_main_thread_percent"] = {n: round(100.0 * (main1[n] - main0[n]) / wall, 1) if wall > 0 else float("nan")
                                      for n in main0}
    return out


# -- command line -------------------------------------------------------------------------
def _dropped(run: dict[str, Any]) -> int:
    """Messages lost over every topic of a run that counts them."""
    return sum(v["dropped"] for v in run["topics"].values() if v["dropped"] is not None)


def judge(run: dict[str, Any]) -> dict[str, Any]:
    """``run`` with ``ok``: nothing dropped and p99 <= :data:`P99_TARGET_MS` (not for an error)."""
    if "error" not in run:
        p99 = run["latency_ms"]["p99"]
        run["ok"] = bool(_dropped(run) == 0 and p99 is not None and np.isfinite(p99) and p99 <= P99_TARGET_MS)
    return run


def _badness(run: dict[str, Any]) -> tuple[int, float]:
    if "error" in run:
        return (2, math.inf)
    p99 = run["latency_ms"]["p99"]
    return (0 if run["ok"] else 1, p99 if p99 is not None and np.isfinite(p99) else math.inf)


def merge_repeats(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """The repeats of one (mode, rate) as one run: the worst of them (an error, else a run
    that is not ok, else the highest p99) with ``ok`` only if every repeat was ok, and
    ``repeats`` (how many), ``repeats_ok`` (how many were ok), ``repeat_p99_ms`` and
    ``repeat_dropped`` (per repeat, in run order; None for an error). One lucky run cannot
    make a rate held."""
    worst = dict(max(runs, key=_badness))
    worst["ok"] = all(r.get("ok", False) for r in runs)
    worst["repeats"] = len(runs)
    worst["repeats_ok"] = sum(1 for r in runs if r.get("ok", False))
    worst["repeat_p99_ms"] = [r["latency_ms"]["p99"] if "latency_ms" in r else None for r in runs]
    worst["repeat_dropped"] = [_dropped(r) if "topics" in r else None for r in runs]
    return worst


def _capacity(runs: dict[str, dict[str, Any]]) -> float:
    best = 0.0
    for key in sorted(runs, key=float):
        if not runs[key].get("ok"):
            break
        best = float(key)
    return best


def _table(report: dict[str, Any]) -> str:
    W = max([10, *(len(m) for m in report["runs"])])
    lines = [f"{'mode':<{W}} {'rate':>5} {'achvd':>6} {'p50':>7} {'p95':>7} {'p99':>7} {'max':>7}  "
             f"{'drops f/s/c/cmd':<18} {'cpu %':>6}  ok"]
    for mode, runs in report["runs"].items():
        for key, r in runs.items():
            if "error" in r:
                lines.append(f"{mode:<{W}} {key:>5}  error: {r['error'].splitlines()[0][:80]}")
                continue
            lat = {k: (v if v is not None and np.isfinite(v) else float("nan")) for k, v in r["latency_ms"].items()}
            t = r["topics"]
            keys = list(t) if mode.startswith("alone:") else ["features", "slip_states", "contacts", "commands"]
            drops = "/".join(str(t[k]["dropped"] if t[k]["dropped"] is not None else "-") for k in keys)
            cpu = sum(v for n, v in r["cpu_percent"].items() if n != "player")
            lines.append(f"{mode:<{W}} {key:>5} {r['achieved_rate']:>6.2f} {lat['p50']:>7.2f} {lat['p95']:>7.2f} "
                         f"{lat['p99']:>7.2f} {lat['max']:>7.1f}  {drops:<18} {cpu:>6.0f}  {'yes' if r['ok'] else 'no'}"
                         + (f" ({r['repeats_ok']} of {r['repeats']} runs ok)" if r.get("repeats", 1) > 1 else ""))
        lines.append(f"{mode:<{W}} capacity factor {report['capacity_factor'][mode]:g} "
                     f"(target >= 3, x1 p99 <= {P99_TARGET_MS:g} ms, nothing dropped)")
    return "\n".join(lines)


def _clean(x: Any) -> Any:
    """NaN and inf as null: the report is strict JSON."""
    if isinstance(x, float):
        return x if np.isfinite(x) else None
    if isinstance(x, dict):
        return {k: _clean(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_clean(v) for v in x]
    return x


def _interrupt(*_: object) -> None:
    # SIGTERM ends the bench like Ctrl-C: the runs' finally blocks stop their nodes.
    raise KeyboardInterrupt


def main(argv: list[str]) -> int:
    """Product capacity: a bag's sensor topics on the wall clock at xF into the five nodes (JSON)."""
    ap = argparse.ArgumentParser(prog="rsc bench graph", description=main.__doc__)
    ap.add_argument("--bag", default=DEFAULT_BAG, help=f"rosbag2 folder with the sensor topics (default {DEFAULT_BAG})")
    ap.add_argument("--rates", default="1,2,4,8", help="comma-separated play rates (x bag time)")
    ap.add_argument("--modes", default="processes,composed,fused",
                    help="comma-separated: processes (five node processes), composed (one process), fused "
                         "(four processes: slip_detector takes the raw PzE, no pze_stream), alone (each node in "
                         "a process of its own, fed the bag's recording of its inputs; or alone:NAME, NAME one of "
                         f"{', '.join(ALONE)})")
    ap.add_argument("--start", type=float, default=0.0, help="[s] bag time to start at, from its first message")
    ap.add_argument("--duration", type=float, default=None, help="[s] bag time to play (default: all)")
    ap.add_argument("--set", action="append", default=[], metavar="NODE.PARAM=VALUE", help="parameter override")
    ap.add_argument("--json", type=Path, help="write the report here")
    ap.add_argument("--log-dir", type=Path, help="node logs (default: a temporary folder)")
    ap.add_argument("--connect-timeout", type=float, default=120.0, help="[s] for the graph to be ready")
    ap.add_argument("--repeats", type=int, default=3,
                    help="runs of each (mode, rate), interleaved; a rate is held only if every run holds it, and "
                         "the figures are the worst run's (default 3)")
    a = ap.parse_args(argv)
    try:
        rates = [float(r) for r in a.rates.split(",") if r.strip()]
    except ValueError:
        ap.error(f"--rates: not a list of numbers: {a.rates!r}")
    try:
        modes = parse_modes(a.modes)
    except ValueError as exc:
        ap.error(f"--modes: {exc}")
    if not rates or any(r <= 0 for r in rates):
        ap.error("--rates must be positive")
    if a.repeats < 1:
        ap.error("--repeats must be >= 1")
    if a.duration is not None and a.duration <= 0:
        ap.error("--duration must be > 0")
    bag = Path(a.bag)
    if not bag.is_absolute() and not bag.exists() and "RSC_ROOT" in os.environ:
        bag = Path(os.environ["RSC_ROOT"]) / bag
    try:
        rec = load_recording(bag, a.start, a.duration)
        recs = {m: rec for m in modes}
        graphs = {}
        for m in modes:
            if m.startswith("alone:"):
                name = m.split(":", 1)[1]
                graphs[m] = alone_graph_spec(name, a.set)
                recs[m] = load_recording(bag, a.start, a.duration, topics=ALONE[name][2], needs=ALONE[name][4])
            else:
                graphs[m] = bench_graph_spec(a.set, fused=m == "fused")
    except (OSError, ValueError, KeyError) as exc:
        print(f"rsc bench graph: {exc}", file=sys.stderr)
        return 2
    log_root = a.log_dir or Path(tempfile.mkdtemp(prefix="rsc_bench_graph_"))
    span = (rec.due_ns[-1] - rec.due_ns[0]) * 1e-9
    report: dict[str, Any] = {
        "bag": str(a.bag),
        "slice": {"start_s": a.start, "duration_s": span, "messages": {t.lstrip("/"): rec.counts[t] for t in INPUTS},
                  "pze_samples": rec.pze_samples, "stamps_shifted_s": rec.shift_s},
        "rates": rates, "modes": modes,
        "machine": {"cpus": os.cpu_count(), "loadavg_before": list(os.getloadavg()),
                    "speed_ms_before": machine_speed_ms()},
        "repeats": a.repeats, "runs": {}, "capacity_factor": {},
        "targets": {"p99_ms_at_x1": P99_TARGET_MS, "capacity_factor": 3.0, "dropped": 0},
        "log_dir": str(log_root),
    }
    failed = False
    signal.signal(signal.SIGTERM, _interrupt)
    for mode in modes:
        reps: dict[str, list[dict[str, Any]]] = {f"{rate:g}": [] for rate in rates}
        for i in range(a.repeats):  # repeats interleaved with the rates: a slow spell of the machine hits one of each
            for rate in rates:
                key = f"{rate:g}"
                tag = f" (repeat {i + 1} of {a.repeats})" if a.repeats > 1 else ""
                print(f"[bench graph] {mode} x{key}{tag}: {span:.2f} s of bag ...", file=sys.stderr, flush=True)
                log = log_root / (f"{mode.replace(':', '_')}_x{key}" + (f"_r{i + 1}" if a.repeats > 1 else ""))
                try:
                    r = judge(run_once(mode, rate, recs[mode], graphs[mode], log, a.connect_timeout))
                except RuntimeError as exc:
                    r, failed = {"rate": rate, "error": str(exc)}, True
                if any(c != 0 for c in r.get("exit_codes", {}).values()):
                    failed = True
                reps[key].append(r)
        runs = {key: merge_repeats(rs) for key, rs in reps.items()}
        x1 = runs.get("1", {}).get("latency_ms", {}).get("p99")
        for r in runs.values():
            if "latency_ms" in r:
                p99 = r["latency_ms"]["p99"]
                r["p99_ratio_to_x1"] = p99 / x1 if x1 and np.isfinite(x1) and np.isfinite(p99) else None
        report["runs"][mode] = runs
        report["capacity_factor"][mode] = _capacity(runs)
    layouts = alone_layouts(report["runs"], report["capacity_factor"])
    if layouts:
        report["alone_layouts"] = layouts
    report["machine"]["loadavg_after"] = list(os.getloadavg())
    report["machine"]["speed_ms_after"] = machine_speed_ms()
    text = json.dumps(_clean(report), indent=2, allow_nan=False)
    if a.json:
        a.json.parent.mkdir(parents=True, exist_ok=True)
        a.json.write_text(text + "\n")
    print(text)
    print(_table(report), file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
