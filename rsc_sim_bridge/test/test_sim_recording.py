"""Bags: a scenario run reads back completely with rosbags and with the mcap ROS 2 decoder;
a killed run's bag stays readable."""

from __future__ import annotations

import os
import signal
import subprocess
import sys

import numpy as np
import yaml
from rsc_bag.reader import committed_messages, read_bag_mcap, read_bag_rosbags

from rsc_common.processes import wait_for
from rsc_description.hand import JOINT_NAMES, PAD_NAMES
from rsc_sim_bridge import messages as M
from rsc_sim_bridge.recording import SimRecorder
from rsc_sim_bridge.sim import Simulation


def test_sim_bag_round_trip_with_two_readers(tmp_path):
    bag = tmp_path / "bag"
    outs = []
    with Simulation("distal2_2to6N", 3) as sim:
        rec = SimRecorder(bag, sim.scenario.name, sim.seed, commit_period=0.1)
        for _ in range(450):
            out = sim.step()
            outs.append(out)
            rec.record(out)
        rec.close()
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["storage_identifier"] == "mcap" and meta["version"] == 9
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    assert counts["/tactile/pze/raw"] == 450 and counts["/tactile/pzr/frames"] == 45
    assert set(counts) == {t for t, _, _ in M.TOPICS}
    a, b = read_bag_rosbags(bag), read_bag_mcap(bag)
    for topic, n in counts.items():
        assert len(a[topic]) == n and len(b[topic]) == n, topic
    # Content: PzE samples, joint states and ground truth survive both readers exactly.
    for k in (0, 200, 449):
        o = outs[k]
        for reader in (a, b):
            pze = reader["/tactile/pze/raw"][k][1]
            assert pze.first_sample_index == o.pze_first_index and pze.num_samples == 10
            assert list(pze.channel_names) == list(PAD_NAMES)
            np.testing.assert_array_equal(np.asarray(pze.data, dtype=np.float32), o.pze.reshape(-1))
            js = reader["/joint_states"][k][1]
            assert list(js.name) == list(JOINT_NAMES)
            np.testing.assert_array_equal(np.asarray(js.effort), o.effort)
            bs = reader["/bench/state"][k][1]
            assert bs.object_pose.position.y == o.object_position[1]
            assert [c.pad_name for c in bs.contacts] == [c.pad_name for c in o.contacts]
            assert bs.scenario == "distal2_2to6N" and bs.seed == 3
    frame = b["/tactile/pzr/frames"][-1][1]
    assert len(frame.pads) == 12 and frame.pads[0].rows == 8 and len(frame.pads[0].pressures) == 64
    t_pze = [t for t, _ in a["/tactile/pze/raw"]]
    assert t_pze == sorted(t_pze)


def test_sim_bag_of_a_killed_run_is_readable(tmp_path):
    bag = tmp_path / "killed"
    code = (
        "import sys; from rsc_sim_bridge.cli import sim; "
        f"sys.exit(sim(['--scenario', 'tri_asym_10N', '--duration', '30', '--realtime', '--record', {str(bag)!r}]))"
    )
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        assert wait_for(lambda: committed_messages(bag) >= 2000, 60.0), "the recording run did not commit two chunks in 60 s"
    finally:
        if proc.poll() is None:
            os.kill(proc.pid, signal.SIGKILL)
        proc.wait(timeout=10)
    assert proc.returncode == -signal.SIGKILL
    a, b = read_bag_rosbags(bag), read_bag_mcap(bag)
    n = len(a["/tactile/pze/raw"])
    assert n >= 400 and len(b["/tactile/pze/raw"]) == n
    assert len(a["/bench/state"]) == len(b["/bench/state"]) >= 400
    idx = [m.first_sample_index for _, m in a["/tactile/pze/raw"]]
    assert idx == list(range(0, 10 * n, 10)), "a killed bag keeps a gap-free prefix"
