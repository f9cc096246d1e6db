"""A shipped closed-loop bag, replayed through the real detector nodes, gives the slip
decisions the live graph recorded in it (and the ROS-free cores give them too)."""

from __future__ import annotations

from pathlib import Path

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

from rsc_slip_detector.evaluation import make_detector
from rsc_slip_detector.replay import mcap_files, offline_decisions, read_bag, ros_decisions

BAG = Path(__file__).resolve().parent.parent / "bags" / "closed_loop_tri_asym_10N_seed0"


def recorded_slip_states(bag: Path) -> dict[int, bool]:
    out: dict[int, bool] = {}
    for f in mcap_files(bag):
        with open(f, "rb") as fh:
            reader = make_reader(fh, decoder_factories=[DecoderFactory()])
            for _s, _channel, _m, msg in reader.iter_decoded_messages(topics=["/slip/state"]):
                out[msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec] = bool(msg.slip)
    return out


def _compare(recorded: dict[int, bool], replayed: list[tuple[int, bool, float]]) -> None:
    common = [(ns, s) for ns, s, _ in replayed if ns in recorded]
    assert len(common) >= 0.9 * len(recorded), f"only {len(common)} of {len(recorded)} recorded decisions replayed"
    mismatched = [ns * 1e-9 for ns, s in common if recorded[ns] != s]
    assert not mismatched, f"decisions differ at {mismatched[:5]} s"


def test_bag_holds_a_detected_slip():
    recorded = recorded_slip_states(BAG)
    assert len(recorded) > 500
    assert any(recorded.values()), "the recorded run never flagged slip: the comparison would be empty"
    assert not all(recorded.values())


def test_replay_through_the_nodes_reproduces_the_recorded_detections(tmp_path):
    recorded = recorded_slip_states(BAG)
    data = read_bag(BAG)
    det = make_detector("gru")
    replayed, _stats = ros_decisions(data, "gru", det.feature_config, log_dir=tmp_path)
    _compare(recorded, replayed)


def test_offline_cores_reproduce_the_recorded_detections():
    recorded = recorded_slip_states(BAG)
    _compare(recorded, offline_decisions(read_bag(BAG), make_detector("gru")))
