"""The sample bags under bags/ read back completely with both readers and carry PzE with ground truth."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml
from rsc_bag.reader import read_bag_mcap, read_bag_rosbags

BAGS = Path(__file__).resolve().parents[2] / "bags"
NAMES = ["sym2_intermediate_20N_seed1", "distal2_2to6N_seed1", "tri_asym_10N_seed1", "manipulation_no_slip_seed1"]


@pytest.mark.parametrize("name", NAMES)
def test_sim_sample_bag_is_complete(name):
    path = BAGS / name
    assert sum(f.stat().st_size for f in path.iterdir()) < 10 * 1024 * 1024
    meta = yaml.safe_load((path / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    counts = {t["topic_metadata"]["name"]: t["message_count"] for t in meta["topics_with_message_count"]}
    a, b = read_bag_rosbags(path), read_bag_mcap(path)
    for topic, n in counts.items():
        assert n > 0 and len(a[topic]) == n and len(b[topic]) == n, topic
    pze = a["/tactile/pze/raw"]
    idx = [m.first_sample_index for _, m in pze]
    assert idx == list(range(0, 10 * len(pze), 10))
    slipping = np.array([m.slipping for _, m in a["/bench/state"]])
    t = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for _, m in a["/bench/state"]])
    if name.startswith("manipulation"):
        assert not slipping[t > 0.45].any()
    else:
        assert slipping[t > 0.45].any() and not slipping[(t > 0.45) & (t < 0.8)].any()
