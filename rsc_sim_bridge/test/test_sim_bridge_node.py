"""The sim_bridge executable as its own process: topics, lockstep sync, command checks, exit."""

from __future__ import annotations

import time

import numpy as np
import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from rsc_bag.reader import read_bag_mcap, read_bag_rosbags
from sensor_msgs.msg import JointState

from rsc_common.conversions import stamp_to_sec
from rsc_common.processes import start_node, stop_process, wait_for
from rsc_common.qos import RELIABLE, SENSOR
from rsc_common.testing import probe_node
from rsc_description import JOINT_NAMES, PAD_NAMES
from rsc_msgs.msg import BenchState, PzeChunk, PzrFrame, TorqueCommand
from rsc_sim_bridge.sim_bridge_node import check_command


@pytest.fixture
def probe():
    with probe_node("sim_bridge_probe") as pair:
        yield pair


def _cmd(t: float, effort, names=JOINT_NAMES, source: str = "test", delta=()) -> TorqueCommand:
    msg = TorqueCommand(joint_names=list(names), effort=[float(e) for e in effort],
                        delta_effort=[float(e) for e in delta], source=source)
    ns = round(t * 1e9)
    msg.header.stamp.sec, msg.header.stamp.nanosec = ns // 10**9, ns % 10**9
    return msg


def test_sim_bridge_command_validation():
    good, delta, why = check_command(_cmd(0.0, np.arange(14.0)))
    assert why == "" and np.array_equal(good, np.arange(14.0)) and delta is None
    perm = list(reversed(JOINT_NAMES))
    tau, delta, _ = check_command(_cmd(0.0, np.arange(14.0)[::-1], names=perm, delta=np.arange(14.0)[::-1] * 0.1))
    assert np.array_equal(tau, np.arange(14.0))
    np.testing.assert_allclose(delta, np.arange(14.0) * 0.1)  # reordered like effort
    for bad, what in (
        (_cmd(0.0, np.zeros(13), names=JOINT_NAMES[:13]), "joint names"),
        (_cmd(0.0, np.zeros(13)), "efforts"),
        (_cmd(0.0, [np.nan] + [0.0] * 13), "non-finite effort"),
        (_cmd(0.0, np.zeros(14), names=["x"] * 14), "joint names"),
        (_cmd(0.0, np.zeros(14), delta=np.zeros(3)), "delta_effort"),
        (_cmd(0.0, np.zeros(14), delta=[np.inf] + [0.0] * 13), "non-finite delta_effort"),
    ):
        tau, delta, why = check_command(bad)
        assert tau is None and delta is None and what in why


def test_sim_bridge_lockstep_closed_loop_records_and_exits(probe, tmp_path):
    """sync_period 2 ms: the bridge waits for the loop's commands; a bad command is never applied."""
    node, ex = probe
    bag = tmp_path / "bag"
    proc = start_node(
        "rsc_sim_bridge",
        "sim_bridge",
        [
            "-p",
            "scenario:=sym2_intermediate_20N",
            "-p",
            "use_sim_time:=true",
            "-p",
            "sync_period:=0.002",
            "-p",
            "sync_timeout:=10.0",
            "-p",
            "duration:=0.56",
            "-p",
            "exit_on_end:=true",
            "-p",
            f"record_dir:={bag}",
        ],
        log_path=tmp_path / "sim_bridge.log",
    )
    got: dict[str, list] = {"pze": [], "joint": [], "pzr": [], "bench": [], "base": [], "clock": []}
    deep = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)
    node.create_subscription(PzeChunk, "tactile/pze/raw", got["pze"].append, deep)
    node.create_subscription(JointState, "joint_states", got["joint"].append, deep)
    node.create_subscription(PzrFrame, "tactile/pzr/frames", got["pzr"].append, SENSOR)
    node.create_subscription(BenchState, "bench/state", got["bench"].append, RELIABLE)
    node.create_subscription(Clock, "/clock", got["clock"].append, 10)
    pub = node.create_publisher(TorqueCommand, "hand/torque_command", RELIABLE)
    zero = np.zeros(len(JOINT_NAMES))

    def on_base(msg: TorqueCommand) -> None:
        got["base"].append(msg)
        t = stamp_to_sec(msg.header.stamp)
        # Closed loop: echo tau_base; from 0.3 s a zero effort with a zero delta_effort
        # (command_mode "add": the hand keeps its own fresh tau_base, effort is ignored);
        # after 0.45 s a bad command, then zero torque without delta_effort (replace).
        if 0.45 <= t < 0.5:
            pub.publish(_cmd(t, [np.nan] * 14, source="bad"))
        if 0.3 <= t < 0.45:
            pub.publish(_cmd(t, zero, delta=zero))
            return
        effort = zero if t >= 0.5 else np.asarray(msg.effort)
        pub.publish(_cmd(t, effort))

    node.create_subscription(TorqueCommand, "hand/torque_base", on_base, RELIABLE)
    try:
        assert wait_for(lambda: proc.poll() is not None, timeout=120.0, spin=lambda: ex.spin_once(timeout_sec=0.01))
        assert proc.returncode == 0, (tmp_path / "sim_bridge.log").read_text()
        for _ in range(50):
            ex.spin_once(timeout_sec=0.01)
    finally:
        stop_process(proc)
    log = (tmp_path / "sim_bridge.log").read_text()
    assert "rejected torque command" in log and "0 sync timeouts" in log, log
    assert got["pze"] and got["bench"] and got["joint"] and got["pzr"]
    chunk = got["pze"][-1]
    assert chunk.num_samples == 10 and chunk.num_channels == 12 and list(chunk.channel_names) == list(PAD_NAMES)
    assert len(chunk.data) == 120 and chunk.sample_rate == 10000.0
    assert stamp_to_sec(chunk.header.stamp) == pytest.approx(chunk.first_sample_index / 10000.0)
    # Before 0.45 s the hand applies tau_base (echoed, then kept by "add" although the
    # commanded effort is zero), after 0.5 s zero: effort follows (measured torque =
    # applied + noise); the NaN command never shows up.
    js = [m for m in got["joint"] if 0.53 < stamp_to_sec(m.header.stamp) < 0.56]
    assert js and max(np.abs(np.asarray(m.effort)).max() for m in js) < 0.05
    early = [m for m in got["joint"] if 0.33 < stamp_to_sec(m.header.stamp) < 0.44]
    assert early and max(np.abs(np.asarray(m.effort)).max() for m in early) > 0.2
    assert all(np.all(np.isfinite(m.effort)) for m in got["joint"])
    # The node's bag has every topic, readable by both readers, up to the end.
    a, b = read_bag_rosbags(bag), read_bag_mcap(bag)
    assert len(a["/tactile/pze/raw"]) == len(b["/tactile/pze/raw"]) == 560
    assert len(a["/bench/state"]) == 560 and len(a["/tactile/pzr/frames"]) == 56


def test_sim_bridge_realtime_follows_the_wall_clock(probe, tmp_path):
    node, ex = probe
    proc = start_node(
        "rsc_sim_bridge",
        "sim_bridge",
        [
            "-p",
            "time_mode:=realtime",
            "-p",
            "scenario:=tri_asym_10N",
            "-p",
            "duration:=600.0",
            "-p",
            "tactile:=false",
            "-p",
            "bench_every:=10",
            "-p",
            "joint_state_every:=10",
            "-p",
            "base_every:=10",
        ],
        log_path=tmp_path / "sim_bridge.log",
    )
    clocks: list[float] = []
    node.create_subscription(Clock, "/clock", lambda m: clocks.append(stamp_to_sec(m.clock)), 10)
    try:
        assert wait_for(lambda: len(clocks) > 0, timeout=30.0, spin=lambda: ex.spin_once(timeout_sec=0.01))
        t0, w0 = clocks[-1], time.monotonic()
        wait_for(lambda: time.monotonic() - w0 > 1.0, timeout=5.0, spin=lambda: ex.spin_once(timeout_sec=0.01))
        rate = (clocks[-1] - t0) / (time.monotonic() - w0)
        # Paced by the wall clock: never ahead of it (how far it can fall behind on a loaded
        # machine is a capacity question, measured by ./rsc bench sim, not asserted here).
        assert 0.0 < rate < 1.1, f"sim seconds per wall second {rate:.2f}"
        assert clocks == sorted(clocks)
    finally:
        assert stop_process(proc) == 0


def test_sim_bridge_lockstep_runs_are_identical(tmp_path):
    """Two processes, same scenario and seed, lockstep: bit-identical PzE and ground truth."""
    bags = []
    for k in range(2):
        bag = tmp_path / f"run{k}"
        proc = start_node(
            "rsc_sim_bridge",
            "sim_bridge",
            [
                "-p",
                "scenario:=distal2_2to6N",
                "-p",
                "seed:=5",
                "-p",
                "duration:=0.3",
                "-p",
                "exit_on_end:=true",
                "-p",
                f"record_dir:={bag}",
            ],
            log_path=tmp_path / f"run{k}.log",
        )
        try:
            assert proc.wait(timeout=120) == 0
        finally:
            stop_process(proc)
        bags.append(read_bag_rosbags(bag))
    for topic in ("/tactile/pze/raw", "/bench/state", "/joint_states"):
        a, b = bags[0][topic], bags[1][topic]
        assert len(a) == len(b) == 300
        assert all(x[0] == y[0] and repr(x[1]) == repr(y[1]) for x, y in zip(a, b, strict=True)), topic


def test_sim_bridge_lockstep_without_a_loop_times_out_once_then_runs_open_loop(tmp_path):
    log = tmp_path / "sim_bridge.log"
    proc = start_node(
        "rsc_sim_bridge",
        "sim_bridge",
        [
            "-p",
            "scenario:=tri_asym_10N",
            "-p",
            "sync_period:=0.002",
            "-p",
            "sync_timeout:=0.2",
            "-p",
            "start_timeout:=0.2",
            "-p",
            "duration:=0.3",
            "-p",
            "exit_on_end:=true",
            "-p",
            "tactile:=false",
        ],
        log_path=log,
    )
    try:
        assert proc.wait(timeout=120) == 0
    finally:
        stop_process(proc)
    text = log.read_text()
    # One timeout waiting for a command publisher, one at the first period: then open loop.
    assert "(0 rejected commands, 2 sync timeouts," in text, text
