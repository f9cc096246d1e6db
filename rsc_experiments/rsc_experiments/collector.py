"""Observe a running graph from a probe node and turn what it saw into a TrialTrace.

Subscribes to ground truth (``bench/state``), the slip state the controller consumes,
the controller status, the torque commands, and the PzE chunks and feature frames (for
per-hop timing). Every message is keyed by the sensor stamp it carries, so the trace can
be followed from the PzE samples to the torque command; the wall time at which the probe
received each message gives the per-hop transport + compute time.
"""

from __future__ import annotations

import time
from bisect import bisect_right
from dataclasses import dataclass, field

import numpy as np
from rclpy.node import Node
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

from rsc_common.conversions import stamp_to_sec
from rsc_common.qos import SENSOR
from rsc_description import JOINT_NAMES, PAD_NAMES, default_hand
from rsc_experiments.metrics import TrialTrace, object_motion, reaction_index, truth_onset
from rsc_msgs.msg import BenchState, ControllerStatus, PzeChunk, PzeFeatures, SlipState, TorqueCommand


@dataclass
class Collected:
    bench_t: list[float] = field(default_factory=list)
    bench_pos: list[np.ndarray] = field(default_factory=list)
    bench_quat: list[np.ndarray] = field(default_factory=list)
    bench_axis: np.ndarray | None = None
    bench_axial_speed: list[float] = field(default_factory=list)
    bench_disp: list[float] = field(default_factory=list)
    bench_slipping: list[bool] = field(default_factory=list)
    bench_traction: list[float] = field(default_factory=list)
    bench_normals: list[np.ndarray] = field(default_factory=list)
    bench_net_force: list[np.ndarray] = field(default_factory=list)  # contact forces on the object [N]
    bench_recv: list[float] = field(default_factory=list)  # wall time received [s, perf_counter]
    bench_applied: list[float] = field(default_factory=list)  # stamp of the newest command the hand applied [s]
    slip_t: list[float] = field(default_factory=list)
    slip_flag: list[bool] = field(default_factory=list)
    slip_prob: list[float] = field(default_factory=list)
    slip_compute_ms: list[float] = field(default_factory=list)
    slip_recv: dict[int, float] = field(default_factory=dict)
    status_t: list[float] = field(default_factory=list)
    status_alpha: list[float] = field(default_factory=list)
    status_qp_ms: list[float] = field(default_factory=list)
    status_watchdog: list[bool] = field(default_factory=list)
    cmd_t: list[float] = field(default_factory=list)
    cmd_recv: dict[int, float] = field(default_factory=dict)
    cmd_max_violation: float = 0.0
    cmd_sim_t: list[float] = field(default_factory=list)  # newest bench time when received
    cmd_effort: list[np.ndarray] = field(default_factory=list)
    base_t: list[float] = field(default_factory=list)
    base_effort: list[np.ndarray] = field(default_factory=list)
    cmd_bad_names: int = 0
    status_active: list[bool] = field(default_factory=list)  # alpha > 0 and a non-zero increment
    status_recv_sim: list[float] = field(default_factory=list)  # newest bench time when received
    chunk_start_ns: list[int] = field(default_factory=list)
    chunk_end_ns: list[int] = field(default_factory=list)
    chunk_recv: list[float] = field(default_factory=list)
    chunk_first_index: list[int] = field(default_factory=list)
    chunk_samples: list[int] = field(default_factory=list)
    feat_recv: dict[int, float] = field(default_factory=dict)


#: The probe must not lose ground truth or commands while it is busy: deep reliable queues.
DEEP_RELIABLE = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=5000, reliability=ReliabilityPolicy.RELIABLE)


class GraphCollector:
    """Attach to ``probe`` (a node in the runner's context) and record a trial.

    Parameters
    ----------
    probe : Node
        The runner's probe node.
    slip_topic : str
        The slip-state topic the controller consumes (``slip/state`` or the delayed one).
    """

    def __init__(self, probe: Node, slip_topic: str = "slip/state", timing: bool = True) -> None:
        self.c = Collected()
        self.pad_index = {p: i for i, p in enumerate(PAD_NAMES)}
        lo, hi = default_hand().torque_limits()
        self.limits = {n: (lo[i], hi[i]) for i, n in enumerate(JOINT_NAMES)}
        self.probe = probe
        # Ground truth comes last (observe_bench): the bridge's first step waits for its reader.
        self.subs = [
            probe.create_subscription(SlipState, slip_topic, self.on_slip, DEEP_RELIABLE),
            probe.create_subscription(ControllerStatus, "controller/status", self.on_status, DEEP_RELIABLE),
            probe.create_subscription(TorqueCommand, "hand/torque_command", self.on_cmd, DEEP_RELIABLE),
            probe.create_subscription(TorqueCommand, "hand/torque_base", self.on_base, DEEP_RELIABLE),
        ]
        if timing:
            self.subs += [
                probe.create_subscription(PzeChunk, "tactile/pze/raw", self.on_chunk, SENSOR),
                probe.create_subscription(PzeFeatures, "tactile/pze/features", self.on_features, SENSOR),
            ]

    def observing(self) -> bool:
        """Whether each of the probe's readers is matched to every publisher the graph has on
        its topic. A message published before its reader is matched is lost to the probe
        (reliable, volatile): beside a CPU hog the slip states of the first 0.3 s were."""
        return all(s.get_publisher_count() >= self.probe.count_publishers(s.topic_name) for s in self.subs)

    def observe_bench(self) -> None:
        """Subscribe to the ground truth. With ``wait_for_observer`` the bridge's first step
        waits for this reader, so call it once :meth:`observing` holds: the whole trial, from
        t = 0, reaches every reader of the probe."""
        self.subs.append(self.probe.create_subscription(BenchState, "bench/state", self.on_bench, DEEP_RELIABLE))

    def drained(self) -> bool:
        """Whether every slip state due for the simulated time so far has arrived (the next
        frame, one hop after the last, would be stamped past the last bench step) and the
        controller's cycle for the last one too (its status, when the graph has a controller)."""
        c = self.c
        if not c.bench_t or len(c.slip_t) < 2:
            return False
        hop = c.slip_t[-1] - c.slip_t[-2]
        if c.slip_t[-1] + hop <= c.bench_t[-1] + 1e-9:
            return False
        return not c.status_t or c.status_t[-1] >= c.slip_t[-1] - 1e-9

    # -- callbacks -------------------------------------------------------------------
    def on_bench(self, m: BenchState) -> None:
        c = self.c
        c.bench_t.append(stamp_to_sec(m.header.stamp))
        c.bench_recv.append(time.perf_counter())
        c.bench_applied.append(stamp_to_sec(m.applied_command_stamp))
        p, q = m.object_pose.position, m.object_pose.orientation
        c.bench_pos.append(np.array([p.x, p.y, p.z]))
        c.bench_quat.append(np.array([q.x, q.y, q.z, q.w]))
        axis = np.array([m.traction_axis.x, m.traction_axis.y, m.traction_axis.z])
        if c.bench_axis is None and np.linalg.norm(axis) > 0:
            c.bench_axis = axis / np.linalg.norm(axis)
        v = m.object_twist.linear
        c.bench_axial_speed.append(float(np.dot([v.x, v.y, v.z], c.bench_axis)) if c.bench_axis is not None else 0.0)
        c.bench_disp.append(m.displacement)
        c.bench_slipping.append(bool(m.slipping))
        c.bench_traction.append(m.traction_force)
        normals = np.zeros(len(PAD_NAMES))
        net = np.zeros(3)
        for ct in m.contacts:
            i = self.pad_index.get(ct.pad_name)
            if i is not None:
                normals[i] += ct.normal_force
            # The pad pushes along the inward normal, friction acts along tangential_force.
            net += ct.normal_force * np.array([ct.normal.x, ct.normal.y, ct.normal.z])
            net += np.array([ct.tangential_force.x, ct.tangential_force.y, ct.tangential_force.z])
        c.bench_normals.append(normals)
        c.bench_net_force.append(net)

    def on_slip(self, m: SlipState) -> None:
        t = stamp_to_sec(m.header.stamp)
        self.c.slip_t.append(t)
        self.c.slip_flag.append(bool(m.slip))
        self.c.slip_prob.append(float(max(m.probability)) if len(m.probability) else 0.0)
        self.c.slip_compute_ms.append(float(m.compute_time_ms))
        self.c.slip_recv.setdefault(self._ns(m.header.stamp), time.perf_counter())

    def on_status(self, m: ControllerStatus) -> None:
        t = stamp_to_sec(m.header.stamp)
        self.c.status_t.append(t)
        self.c.status_alpha.append(float(m.alpha))
        self.c.status_qp_ms.append(float(m.qp_solve_time_ms))
        self.c.status_watchdog.append(bool(m.watchdog_active))
        self.c.status_active.append(m.alpha > 0.0 and any(abs(x) > 0 for x in m.delta_tau))
        self.c.status_recv_sim.append(self.c.bench_t[-1] if self.c.bench_t else t)

    def on_cmd(self, m: TorqueCommand) -> None:
        self.c.cmd_t.append(stamp_to_sec(m.header.stamp))
        self.c.cmd_recv.setdefault(self._ns(m.header.stamp), time.perf_counter())
        if len(m.joint_names) != len(m.effort):
            self.c.cmd_bad_names += 1
            return
        self.c.cmd_sim_t.append(self.c.bench_t[-1] if self.c.bench_t else 0.0)
        self.c.cmd_effort.append(self._ordered(m))
        for name, tau in zip(m.joint_names, m.effort, strict=True):
            lim = self.limits.get(name)
            if lim is None:
                self.c.cmd_bad_names += 1
                continue
            v = max(lim[0] - tau, tau - lim[1], 0.0) if np.isfinite(tau) else float("inf")
            self.c.cmd_max_violation = max(self.c.cmd_max_violation, v)

    def on_base(self, m: TorqueCommand) -> None:
        if len(m.joint_names) == len(m.effort):
            self.c.base_t.append(stamp_to_sec(m.header.stamp))
            self.c.base_effort.append(self._ordered(m))

    @staticmethod
    def _ordered(m: TorqueCommand) -> np.ndarray:
        """Efforts in JOINT_NAMES order (NaN for a joint the message lacks)."""
        where = {n: i for i, n in enumerate(m.joint_names)}
        return np.array([m.effort[where[n]] if n in where else np.nan for n in JOINT_NAMES])

    def on_chunk(self, m: PzeChunk) -> None:
        t0 = self._ns(m.header.stamp)
        dt_ns = round(1e9 / m.sample_rate) if m.sample_rate > 0 else 0
        self.c.chunk_start_ns.append(t0)
        self.c.chunk_end_ns.append(t0 + dt_ns * max(0, m.num_samples - 1))
        self.c.chunk_recv.append(time.perf_counter())
        self.c.chunk_first_index.append(int(m.first_sample_index))
        self.c.chunk_samples.append(int(m.num_samples))

    def on_features(self, m: PzeFeatures) -> None:
        self.c.feat_recv.setdefault(self._ns(m.header.stamp), time.perf_counter())

    @staticmethod
    def _ns(stamp) -> int:
        return stamp.sec * 1_000_000_000 + stamp.nanosec

    # -- results ---------------------------------------------------------------------
    def trace(self, time_step: float = 0.001) -> TrialTrace:
        c = self.c
        if not c.bench_t:
            raise RuntimeError("no ground truth (bench/state) was received")
        order = np.argsort(c.bench_t)
        t = np.asarray(c.bench_t)[order]
        pos = np.asarray(c.bench_pos)[order]
        quat = np.asarray(c.bench_quat)[order]
        disp = np.asarray(c.bench_disp)[order]
        axis = c.bench_axis if c.bench_axis is not None else np.array([0.0, 0.0, 1.0])
        off, rot, net_perp = object_motion(pos, quat, np.asarray(c.bench_net_force)[order], axis)
        slipping = np.asarray(c.bench_slipping)[order]
        i = reaction_index(np.asarray(c.status_t), np.asarray(c.status_alpha), np.asarray(c.status_active, bool),
                           truth_onset(t, slipping))
        react_stamp = react_applied = None
        if i is not None:
            react_stamp = c.status_t[i]
            # The step at which the hand applied it (the bench says which command it applied):
            # a stamp fact, so lockstep runs give the same figure. A bench without that
            # field (zero throughout): when the probe received the status, plus a step.
            applied = np.asarray(c.bench_applied)[order] if len(c.bench_applied) == len(c.bench_t) else np.zeros(0)
            hit = np.flatnonzero(applied >= react_stamp - 1e-9) if applied.size and applied.max() > 0 else np.zeros(0, int)
            react_applied = (float(t[hit[0]]) if hit.size
                             else max(react_stamp, c.status_recv_sim[i]) + time_step)
        return TrialTrace(
            t=t,
            slipping=slipping,
            displacement=disp,
            axial_speed=np.asarray(c.bench_axial_speed)[order],
            off_axis=off,
            rotation_deg=rot,
            normal_forces=np.asarray(c.bench_normals)[order],
            traction=np.asarray(c.bench_traction)[order],
            slip_t=np.asarray(c.slip_t),
            slip_flag=np.asarray(c.slip_flag, bool),
            react_t=react_stamp,
            react_applied_t=react_applied,
            max_torque_violation=c.cmd_max_violation,
            net_force_perp=net_perp,
        )

    def series(self) -> dict[str, np.ndarray]:
        """Slip probability and alpha over time, for the plots."""
        c = self.c
        return {
            "slip_t": np.asarray(c.slip_t), "slip_prob": np.asarray(c.slip_prob),
            "slip_flag": np.asarray(c.slip_flag, bool),
            "alpha_t": np.asarray(c.status_t), "alpha": np.asarray(c.status_alpha),
        }

    def hop_timing_ms(self) -> dict[str, list[float]]:
        """Wall time between consecutive hops for the same sensor stamp [ms]."""
        c = self.c
        out: dict[str, list[float]] = {"pze_stream": [], "slip_detector": [], "controller": []}
        starts = c.chunk_start_ns
        for stamp, t_feat in c.feat_recv.items():
            i = bisect_right(starts, stamp) - 1
            if 0 <= i < len(starts) and starts[i] <= stamp <= c.chunk_end_ns[i]:
                out["pze_stream"].append((t_feat - c.chunk_recv[i]) * 1e3)
            if stamp in c.slip_recv:
                out["slip_detector"].append((c.slip_recv[stamp] - t_feat) * 1e3)
        for stamp, t_slip in c.slip_recv.items():
            if stamp in c.cmd_recv:
                out["controller"].append((c.cmd_recv[stamp] - t_slip) * 1e3)
        return out

    def sensor_to_command_ms(self) -> list[float]:
        """Wall time from the probe's receipt of the PzE chunk holding a decision's newest
        sample to its receipt of the torque command stamped with that sample [ms]."""
        c = self.c
        out = []
        starts = c.chunk_start_ns
        for stamp, t_cmd in c.cmd_recv.items():
            i = bisect_right(starts, stamp) - 1
            if 0 <= i < len(starts) and starts[i] <= stamp <= c.chunk_end_ns[i]:
                out.append((t_cmd - c.chunk_recv[i]) * 1e3)
        return out

    def delivery(self, time_step: float = 0.001, hop_samples: int = 16) -> dict[str, dict[str, float]]:
        """Messages expected and received per topic over the trial, as the probe saw them.

        bench/state: one per physics step; tactile/pze/raw: by sample index (the probe's
        own best-effort subscription: an upper bound of the graph's losses);
        slip/state: one per feature hop of the samples the bridge published; commands:
        one per slip state (answering it, by stamp).
        """
        c = self.c
        out: dict[str, dict[str, float]] = {}

        def row(expected: float, received: float) -> dict[str, float]:
            return {"expected": float(expected), "received": float(received),
                    "missing": float(max(0.0, expected - received))}

        if c.bench_t:
            span = max(c.bench_t) - min(c.bench_t)
            out["bench/state"] = row(round(span / time_step) + 1, len(set(np.round(np.asarray(c.bench_t) / time_step))))
        if c.chunk_first_index:
            first, last = min(c.chunk_first_index), max(c.chunk_first_index)
            n = c.chunk_samples[-1] if c.chunk_samples else 1
            out["tactile/pze/raw (probe)"] = row((last - first) // max(n, 1) + 1, len(set(c.chunk_first_index)))
            samples = last + n - first
            out["slip/state"] = row(max(0, (samples - 64) // hop_samples + 1), len(c.slip_recv))
        out["hand/torque_command (per slip state)"] = row(len(c.slip_recv), len(set(c.slip_recv) & set(c.cmd_recv)))
        return out

    def realtime_factor(self) -> float:
        """Sim seconds of ground truth per wall second of its receipt (NaN if too short)."""
        c = self.c
        if len(c.bench_t) < 2:
            return float("nan")
        wall = c.bench_recv[-1] - c.bench_recv[0]
        return (max(c.bench_t) - min(c.bench_t)) / wall if wall > 0 else float("nan")

    def watchdog_s(self, after: float = 0.0) -> float:
        """[s] of sensor time the controller reported its watchdog active, from ``after`` on."""
        t = np.asarray(self.c.status_t)
        w = np.asarray(self.c.status_watchdog, bool)
        if t.size < 2:
            return 0.0
        order = np.argsort(t, kind="stable")
        t, w = t[order], w[order]
        dt = np.diff(t)
        keep = (t[:-1] >= after) & w[:-1]
        return float(dt[keep].sum())

    def compute_ms(self) -> dict[str, list[float]]:
        return {"slip_detector": list(self.c.slip_compute_ms), "controller_qp": list(self.c.status_qp_ms)}
