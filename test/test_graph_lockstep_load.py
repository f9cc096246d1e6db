"""Lockstep is load-independent: a trial beside a busy loop on both cores gives the trial run idle,
bit for bit.

Both runs are the whole graph as processes, each recorded by the recorder node. What must hold
(issue 11): nothing the loop depends on is lost (no sync timeout, no pairing decided by a wait
budget), and the two bags are identical, message by message and bit for bit, on every topic,
log times and wall-clock measurements (compute times) aside. Left out by design, as they are on
the wall clock: ``/diagnostics``, the parked simulator's repeats of its newest tau_base (each
stamp is compared once), and the commands the controller issues on its steady-clock liveness
path (``STAMP_TORQUE_BASE``: following tau_base while no slip state is fresh), which in
lockstep come only before the controller's first slip state.
"""

from __future__ import annotations

import numpy as np
import pytest
from rsc_bag.compare import compare_bags, without_repeats
from rsc_experiments.experiment import run_trial_graph

from rsc_common.testing import cpu_hog
from rsc_msgs.msg import TorqueCommand

SCENARIO = "tri_asym_10N"
CMD, STATUS = "/hand/torque_command", "/controller/status"


def _logs(work) -> str:
    return "\n".join(p.read_text(errors="replace") for p in work.glob("*.log"))


def _stamp(m: dict) -> int:
    return m["header"]["stamp"]["sec"] * 10**9 + m["header"]["stamp"]["nanosec"]


def _control_path(topics: dict[str, list[dict]]) -> dict[str, list[dict]]:
    """The slip-driven cycles (a status per command, published together, with its stamp), the
    tau_base stamps once.

    The liveness cycles come at start-up, on the steady clock, some before the recorder has
    matched the (volatile) status writer: their statuses may be missing from a bag, while
    their commands, latched, are there. They are left out on both topics; a slip-driven
    cycle's stamp (a PzE frame's: 6.3 ms + k x 1.6 ms) is never a tau_base stamp (whole ms)."""
    cmds, status = topics[CMD], topics[STATUS]
    slip_driven = [c["stamp_source"] == TorqueCommand.STAMP_SLIP_STATE for c in cmds]
    # The liveness commands all come before the first slip-driven one (the bag keeps publish order).
    first = slip_driven.index(True)
    assert all(c["stamp_source"] == TorqueCommand.STAMP_TORQUE_BASE for c in cmds[:first]) and all(slip_driven[first:]), \
        [(c["stamp_source"], _stamp(c)) for c in cmds if c["stamp_source"] != TorqueCommand.STAMP_SLIP_STATE]
    topics[CMD] = cmds[first:]
    stamps = {_stamp(c) for c in topics[CMD]}
    topics[STATUS] = [m for m in status if _stamp(m) in stamps]
    assert [_stamp(m) for m in topics[STATUS]] == [_stamp(c) for c in topics[CMD]]  # one status per command
    topics["/hand/torque_base"] = without_repeats(topics["/hand/torque_base"])
    return topics


def _check_clean(r, work) -> None:
    """Nothing lost, no pairing decided by a wait budget, the slip arrested within limits."""
    assert all(c == 0 for c in r.exit_codes.values()), r.exit_codes
    text = _logs(work)
    assert " 0 sync timeouts" in text, text[-3000:]
    for late in ("effort late", "without a grasp model stamped after it", "without a joint state stamped after it"):
        assert late not in text, text[-3000:]
    assert r.metrics["arrested"] and r.metrics["max_torque_violation_Nm"] == 0.0


@pytest.fixture(scope="module")
def idle_run(tmp_path_factory):
    """The default graph's trial on the idle machine, recorded: (result, work dir, bag)."""
    root = tmp_path_factory.mktemp("idle")
    r = run_trial_graph(SCENARIO, 0, "integrated", root / "work", record=root / "bag")
    _check_clean(r, root / "work")
    return r, root / "bag"


def _same_trial(idle, loaded, idle_bag, loaded_bag) -> None:
    a, b = idle.collector, loaded.collector
    assert a.bench_t == b.bench_t and len(a.bench_t) == 2000  # every ground-truth step, both runs
    assert np.array_equal(np.asarray(a.bench_pos), np.asarray(b.bench_pos))  # the probe's trajectory, exactly
    # Every figure of the trial, the reaction latency included (the step at which the bench
    # applied the reacting command, a stamp fact), equal: NaN where undefined in both.
    same = {k: v for k, v in idle.metrics.items() if v == loaded.metrics[k] or (v != v and loaded.metrics[k] != loaded.metrics[k])}
    assert set(same) == set(idle.metrics), {k: (idle.metrics[k], loaded.metrics[k]) for k in idle.metrics if k not in same}
    diffs = compare_bags(idle_bag, loaded_bag, skip=("/diagnostics",), select=_control_path)
    assert not diffs, "\n".join(map(str, diffs))


def test_a_lockstep_trial_beside_a_cpu_hog_gives_the_idle_bag_bit_for_bit(idle_run, tmp_path):
    idle, idle_bag = idle_run
    with cpu_hog():
        loaded = run_trial_graph(SCENARIO, 0, "integrated", tmp_path / "loaded", record=tmp_path / "loaded_bag")
    _check_clean(loaded, tmp_path / "loaded")
    _same_trial(idle, loaded, idle_bag, tmp_path / "loaded_bag")


def test_the_raw_input_layout_gives_the_two_node_bag_bit_for_bit(idle_run, tmp_path):
    """Without pze_stream (slip_detector on the raw PzE, publishing its frames for the
    recorder): the same trial, every topic, the feature frames included, bit for bit."""
    idle, idle_bag = idle_run
    raw = run_trial_graph(SCENARIO, 0, "integrated", tmp_path / "raw", record=tmp_path / "raw_bag", pze_input="raw")
    _check_clean(raw, tmp_path / "raw")
    assert "pze_stream" not in raw.exit_codes and not (tmp_path / "raw" / "pze_stream.log").exists()
    _same_trial(idle, raw, idle_bag, tmp_path / "raw_bag")
