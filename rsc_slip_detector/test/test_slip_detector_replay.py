"""Sample bags: the shipped model detects each slip and stays quiet on the no-slip bag;
replay through the real nodes gives exactly the offline cores' decisions."""

from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import numpy as np
import pytest

from rsc_common.testing import cpu_hog
from rsc_slip_detector.evaluation import make_detector
from rsc_slip_detector.replay import SCORE_START, ReplaySession, offline_decisions, read_bag, score

ROOT = Path(os.environ.get("RSC_ROOT", Path(__file__).resolve().parents[2]))
BAGS = sorted(p.parent for p in (ROOT / "bags").glob("*/metadata.yaml"))


def _has_slip(data) -> bool:
    t0 = data.truth_t[0] + SCORE_START
    return bool(np.any(data.truth_slip[data.truth_t >= t0]))


def test_sample_bags_exist_with_slip_and_no_slip_cases():
    assert BAGS, f"no sample bags in {ROOT / 'bags'}"
    kinds = {_has_slip(read_bag(b)) for b in BAGS}
    assert kinds == {True, False}, f"need slip and no-slip bags, got {[b.name for b in BAGS]}"


#: (events, detected, false alarms, onset delay median [ms]) of the shipped model on each
#: bag, as the README states them. The offline cores are deterministic: any change of the
#: model, the features or the bags shows here (and the README must follow).
EXPECTED = {
    # Flagged before the truth onset: incipient slip, within the 50 ms guard of the scoring.
    "sym2_intermediate_20N_seed1": (1, 1, 0, -6.9),
    "distal2_2to6N_seed1": (1, 1, 0, -13.9),
    "tri_asym_10N_seed1": (1, 1, 0, 7.7),
    "manipulation_no_slip_seed1": (0, 0, 0, None),
    # The slip and one re-slip after the arrest (the controller's re-slip floor holds the rest).
    "closed_loop_tri_asym_10N_seed0": (2, 2, 0, 0.2),
}


def test_every_bag_has_its_expected_result():
    assert {b.name for b in BAGS} == set(EXPECTED)


@pytest.mark.parametrize("bag", BAGS, ids=[b.name for b in BAGS])
def test_shipped_model_detects_each_slip_and_no_alarm_without_slip(bag):
    data = read_bag(bag)
    rep = score(data, offline_decisions(data, make_detector("gru")), "gru")
    events, detected, false_alarms, onset_ms = EXPECTED[bag.name]
    assert (rep["events"], rep["detected"], rep["false_alarms"]) == (events, detected, false_alarms), rep
    assert _has_slip(data) == (events > 0)
    if onset_ms is None:
        assert rep["onset_delay_ms"]["median"] is None, rep
    else:
        assert rep["onset_delay_ms"]["median"] == pytest.approx(onset_ms, abs=0.05), rep


@pytest.mark.parametrize("hog", [False, True], ids=["idle", "cpu_hog"])
def test_live_equals_offline_on_every_bag_at_every_pace(hog, tmp_path):
    """Decisions depend on stamps only: echo-paced, x1 and x2 on the wall clock, idle or
    beside a busy loop on both cores, every shipped bag gives the offline decisions."""
    det = make_detector("gru")
    with cpu_hog(hog), ReplaySession("gru", det.feature_config, log_dir=tmp_path) as session:
        _assert_live_equals_offline(session, det, (None, 1.0, 2.0))
    assert session.info["exit_codes"] == [0, 0], session.info


def _assert_live_equals_offline(session: ReplaySession, det, rates) -> None:
    """Every shipped bag through ``session`` at each pace (None: echo) gives ``det``'s offline
    decisions, nothing lost, every effort pairing final."""
    for bag in BAGS:
        data = read_bag(bag)
        offline = offline_decisions(data, det)
        for rate in rates:
            ros, info = session.play(data, rate)
            what = f"{bag.name} at {'echo pace' if rate is None else f'x{rate:g}'}: {info}"
            assert info["lost_frames"] == 0 and info["late_effort_frames"] == 0, what
            assert [(ns, s) for ns, s, _ in ros] == [(ns, s) for ns, s, _ in offline], what
            np.testing.assert_allclose([p for *_, p in ros], [p for *_, p in offline], rtol=0, atol=1e-6,
                                       err_msg=what)


def test_raw_input_detector_alone_equals_offline_beside_a_cpu_hog(tmp_path):
    """``pze_input: raw`` (slip_detector featurizes the chunks itself, no pze_stream
    process) gives the offline decisions on every shipped bag, echo-paced and at x1,
    beside a busy loop on both cores; its malformed-chunk handling is pze_stream's."""
    det = make_detector("gru")
    with cpu_hog(True), ReplaySession("gru", det.feature_config, log_dir=tmp_path, pze_input="raw") as session:
        assert len(session.procs) == 1  # slip_detector alone
        _assert_live_equals_offline(session, det, (None, 1.0))
    assert session.info["exit_codes"] == [0], session.info
    log = (tmp_path / "slip_detector.log").read_text()
    # The primer's one-channel chunk is refused by the in-process stream, as by pze_stream.
    assert "chunk has 1 channels, expected 12" in log, log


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
