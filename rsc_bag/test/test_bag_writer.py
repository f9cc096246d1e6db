"""rsc_bag without the simulator: the crash-safe writer (readable after every commit and
after a kill, complete after a clean close, by both readers), its refusals, and the
recorder node between real processes."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest
import yaml
from mcap.reader import make_reader
from rsc_bag.reader import committed_messages, read_bag_mcap, read_bag_rosbags
from rsc_bag.types import RosbagsTypes
from rsc_bag.writer import BagWriter

from rsc_common.processes import wait_for

TOPICS = [("/joint_states", "sensor_msgs/msg/JointState", "sensor"), ("/slip/state", "rsc_msgs/msg/SlipState", "reliable")]


def joint_state(T: RosbagsTypes, k: int):
    Header, Time, JS = T("std_msgs/msg/Header"), T("builtin_interfaces/msg/Time"), T("sensor_msgs/msg/JointState")
    return JS(header=Header(stamp=Time(sec=k // 1000, nanosec=(k % 1000) * 1_000_000), frame_id=""),
              name=["a", "b"], position=T.f64([0.1 * k, 0.0]), velocity=T.f64([]), effort=T.f64([float(k), -1.0]))


def write_joint_states(bag: BagWriter, T: RosbagsTypes, ks) -> None:
    for k in ks:
        bag.write("/joint_states", k * 1_000_000, T.serialize(joint_state(T, k), "sensor_msgs/msg/JointState"))


def summary(path) -> object:
    with open(next(path.glob("*.mcap")), "rb") as fh:
        return make_reader(fh).get_summary()


def test_a_committed_bag_is_readable_before_close_and_complete_after(tmp_path):
    T = RosbagsTypes()
    path = tmp_path / "bag"
    bag = BagWriter(path, TOPICS)
    write_joint_states(bag, T, range(100))
    bag.commit()
    write_joint_states(bag, T, range(100, 150))  # in memory only: not in the file yet
    # Readable now: a provisional footer ends the committed data, metadata.yaml is current.
    assert summary(path) is None
    a, b = read_bag_rosbags(path), read_bag_mcap(path)
    assert len(a["/joint_states"]) == len(b["/joint_states"]) == 100
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert info["message_count"] == 100
    bag.close()
    a, b = read_bag_rosbags(path), read_bag_mcap(path)
    assert [m.effort[0] for _, m in a["/joint_states"]] == [float(k) for k in range(150)]
    assert [t for t, _ in b["/joint_states"]] == [k * 1_000_000 for k in range(150)]
    s = summary(path)
    assert s is not None and s.statistics.message_count == 150  # index and statistics written at close
    info = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in info["topics_with_message_count"]}
    assert counts == {"/joint_states": 150, "/slip/state": 0}
    assert info["duration"]["nanoseconds"] == 149_000_000 and info["storage_identifier"] == "mcap"


def test_the_writer_refuses_what_it_cannot_write(tmp_path):
    (tmp_path / "full").mkdir()
    (tmp_path / "full" / "x").write_text("")
    with pytest.raises(ValueError, match="exists and is not empty"):
        BagWriter(tmp_path / "full", TOPICS)
    bag = BagWriter(tmp_path / "ok", TOPICS)
    with pytest.raises(ValueError, match=r"topic '/nope' was not declared; declared: \['/joint_states', '/slip/state'\]"):
        bag.write("/nope", 0, b"")
    bag.close()
    bag.close()  # a second close is harmless
    assert read_bag_rosbags(tmp_path / "ok") == {}


KILLED_WRITER = """
import sys
from rsc_bag.types import RosbagsTypes
from rsc_bag.writer import BagWriter
sys.path.insert(0, {test_dir!r})
from test_bag_writer import TOPICS, write_joint_states
T = RosbagsTypes()
bag = BagWriter({path!r}, TOPICS)
k = 0
while True:  # until killed
    write_joint_states(bag, T, range(k, k + 50))
    k += 50
    bag.commit()
    write_joint_states(bag, T, range(k, k + 7))  # never committed
    k += 7
"""


def test_a_killed_writer_leaves_a_readable_bag(tmp_path):
    path = tmp_path / "killed"
    code = KILLED_WRITER.format(test_dir=os.path.dirname(__file__), path=str(path))
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    try:
        ok = wait_for(lambda: committed_messages(path) >= 500 or proc.poll() is not None, 60.0)
        assert ok and proc.poll() is None, f"the writer did not commit 500 messages in 60 s: {proc.stderr.read()}"
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    a, b = read_bag_rosbags(path), read_bag_mcap(path)
    ks = [int(m.effort[0]) for _, m in a["/joint_states"]]
    assert len(ks) >= 500 and [int(m.effort[0]) for _, m in b["/joint_states"]] == ks
    # Everything written up to the last commit, gap-free, and nothing after it (the 7
    # messages written after a commit are lost with the kill, the batch before it is not).
    assert ks == list(range(len(ks))) and len(ks) % 57 == 50


def test_the_recorder_node_records_what_it_receives_and_closes_the_bag_on_sigint(tmp_path):
    from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy

    from rsc_common.processes import start_node, stop_process
    from rsc_common.testing import probe_node
    from rsc_msgs.msg import SlipState

    path = tmp_path / "recorded"
    log = tmp_path / "recorder.log"
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=100, reliability=ReliabilityPolicy.RELIABLE)
    with probe_node("bag_probe") as (node, ex):
        pub = node.create_publisher(SlipState, "/slip/state", qos)
        proc = start_node("rsc_bag", "recorder", ["-p", f"output:={path}", "-p", "topics:=['/slip/state']",
                                                  "-p", "commit_period:=0.05"], log_path=log)
        try:
            assert wait_for(lambda: pub.get_subscription_count() > 0, 30.0, lambda: ex.spin_once(timeout_sec=0.02)), log.read_text()
            for k in range(50):
                m = SlipState()
                m.header.stamp.sec = 1 + k
                m.status_message = f"message {k}"
                pub.publish(m)

            assert wait_for(lambda: committed_messages(path) >= 50, 30.0, lambda: ex.spin_once(timeout_sec=0.02)), log.read_text()
        finally:
            rc = stop_process(proc)
    assert rc == 0, log.read_text()
    assert "Traceback" not in log.read_text()
    got = read_bag_rosbags(path)["/slip/state"]
    assert [m.status_message for _, m in got] == [f"message {k}" for k in range(50)]
    assert summary(path) is not None  # closed cleanly: index and statistics written


def test_the_recorder_refuses_an_unknown_topic_with_the_reason(tmp_path):
    from rsc_common.processes import start_node

    log = tmp_path / "recorder.log"
    proc = start_node("rsc_bag", "recorder", ["-p", f"output:={tmp_path / 'x'}", "-p", "topics:=['/nope']"], log_path=log)
    assert proc.wait(timeout=60) != 0
    text = log.read_text()
    assert "parameter 'topics': unknown topics ['/nope']" in text and "Traceback" not in text
