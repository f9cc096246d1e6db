"""Sample bags: the shipped model detects each slip and stays quiet on the no-slip bag;
replay through the real nodes gives exactly the offline cores' decisions."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from rsc_slip_detector.evaluation import make_detector
from rsc_slip_detector.replay import SCORE_START, offline_decisions, read_bag, ros_decisions, score

ROOT = Path(os.environ.get("RSC_ROOT", Path(__file__).resolve().parents[2]))
BAGS = sorted(p.parent for p in (ROOT / "bags").glob("*/metadata.yaml"))


def _has_slip(data) -> bool:
    t0 = data.truth_t[0] + SCORE_START
    return bool(np.any(data.truth_slip[data.truth_t >= t0]))


def test_sample_bags_exist_with_slip_and_no_slip_cases():
    assert BAGS, f"no sample bags in {ROOT / 'bags'}"
    kinds = {_has_slip(read_bag(b)) for b in BAGS}
    assert kinds == {True, False}, f"need slip and no-slip bags, got {[b.name for b in BAGS]}"


@pytest.mark.parametrize("bag", BAGS, ids=[b.name for b in BAGS])
def test_shipped_model_detects_each_slip_and_no_alarm_without_slip(bag):
    data = read_bag(bag)
    rep = score(data, offline_decisions(data, make_detector("gru")), "gru")
    if _has_slip(data):
        assert rep["events"] >= 1 and rep["detected"] >= 1, rep
        assert rep["onset_delay_ms"]["median"] is not None and rep["onset_delay_ms"]["median"] < 50.0, rep
    else:
        assert rep["events"] == 0 and rep["false_alarms"] == 0, rep["detections"]


def test_replay_through_the_nodes_equals_the_offline_mode(tmp_path):
    slip_bags = [b for b in BAGS if _has_slip(read_bag(b))]
    assert slip_bags
    bag = min(slip_bags, key=lambda b: sum(f.stat().st_size for f in b.glob("*.mcap")))
    data = read_bag(bag)
    det = make_detector("gru")
    offline = offline_decisions(data, det)
    ros, info = ros_decisions(data, "gru", det.feature_config, log_dir=tmp_path)
    assert info["lost_frames"] == 0 and info["exit_codes"] == [0, 0], info
    assert [(ns, s) for ns, s, _ in ros] == [(ns, s) for ns, s, _ in offline]
    np.testing.assert_allclose([p for *_, p in ros], [p for *_, p in offline], rtol=0, atol=1e-6)
    assert any(s for _, s, _ in ros)


def test_replay_command_offline_writes_the_issue_json_keys(tmp_path):
    out = tmp_path / "r.json"
    bag = BAGS[0]
    env = {**os.environ}
    res = subprocess.run([str(ROOT / "rsc"), "replay", str(bag), "--offline", "--json", str(out)],
                         capture_output=True, text=True, env=env, timeout=120)
    assert res.returncode == 0, res.stderr[-2000:]
    rep = json.loads(out.read_text())
    for key in ("recall", "false_alarms_per_min", "detector"):
        assert key in rep
    assert set(rep["onset_delay_ms"]) >= {"median", "p95"} and "median" in rep["offset_delay_ms"]
    assert rep["detector"] == "gru" and rep["replay"]["mode"] == "offline"
