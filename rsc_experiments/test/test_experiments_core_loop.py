"""The oracle closed loop (ROS-free): the controller against the physics, perception perfect."""

from __future__ import annotations

import numpy as np
import pytest
from rsc_experiments.core_loop import OracleConfig, run_oracle_trial

from rsc_controller.intensity import IntensityParams

ONLINE = ("sym2_intermediate_20N", "distal2_2to6N", "tri_asym_10N")


@pytest.mark.parametrize("scenario", ONLINE)
def test_oracle_integrated_arrests_every_online_scenario(scenario: str) -> None:
    r = run_oracle_trial(scenario, 0, OracleConfig(command_delay=0.003))
    m = r.metrics
    assert m["arrested"], m
    assert m["travel_mm"] < 1.0, m
    assert m["max_torque_violation_Nm"] == 0.0
    assert r.qp_failures == 0  # every two- and three-contact profile solved
    # The slip is not arrested without a reaction (the scenario is a real test).
    off = run_oracle_trial(scenario, 0, OracleConfig(mode="off"))
    assert not off.metrics["arrested"] and off.metrics["travel_mm"] > 5.0


def test_oracle_internal_force_disturbs_far_less_than_uniform() -> None:
    i = run_oracle_trial("tri_asym_10N", 0, OracleConfig(mode="internal_force")).metrics
    u = run_oracle_trial("tri_asym_10N", 0, OracleConfig(mode="uniform")).metrics
    assert i["induced_rotation_deg"] < 0.1 * u["induced_rotation_deg"], (i, u)
    assert i["induced_off_axis_mm"] < 0.1 * u["induced_off_axis_mm"], (i, u)


def test_delayed_replace_commands_destabilize_the_hand_loop_add_does_not() -> None:
    """Why sim_bridge's command_mode defaults to 'add': a command that replaces tau_base
    carries a copy of the hand's position-hold PD that is a few ms old, which destabilizes
    the fingers once the contact slips; adding the increment to the fresh tau_base does not."""
    delayed = dict(command_delay=0.003, intensity=IntensityParams(rate=60.0))
    rep = run_oracle_trial("sym2_intermediate_20N", 0, OracleConfig(command_mode="replace", **delayed)).metrics
    add = run_oracle_trial("sym2_intermediate_20N", 0, OracleConfig(command_mode="add", **delayed)).metrics
    assert add["arrested"] and add["travel_mm"] < 2.0, add
    assert not rep["arrested"] and rep["travel_mm"] > 10.0, rep


def test_oracle_is_deterministic_and_validates() -> None:
    a = run_oracle_trial("distal2_2to6N", 3, OracleConfig(contacts="pzr"))
    b = run_oracle_trial("distal2_2to6N", 3, OracleConfig(contacts="pzr"))
    np.testing.assert_array_equal(a.trace.displacement, b.trace.displacement)
    assert a.metrics["arrested"] and a.metrics["travel_mm"] < 1.0
    for bad, what in ((OracleConfig(contacts="guess"), "contacts"), (OracleConfig(detection_delay=-1.0), "detection_delay"),
                      (OracleConfig(command_mode="mix"), "command_mode"), (OracleConfig(period=1e-5), "period")):
        with pytest.raises(ValueError, match=what):
            run_oracle_trial("distal2_2to6N", 0, bad)
