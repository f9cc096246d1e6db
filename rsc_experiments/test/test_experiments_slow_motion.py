"""A slow-motion realtime trial (x F < 1) scales the nodes' wall-clock budgets by 1 / F; the
scaled defaults are the nodes' own."""

from __future__ import annotations

import pytest
from rsc_experiments.experiment import WALL_BUDGETS, trial_graph


def _defaults(node: str) -> dict[str, object]:
    if node == "slip_detector":
        from rsc_slip_detector.slip_detector_node import PARAMS
    elif node == "contact_estimator":
        from rsc_sensing.contact_estimator_node import PARAMS
    else:
        from rsc_controller.internal_force_controller_node import PARAMS
    return {p.name: p.default for p in PARAMS}


@pytest.mark.parametrize("key", sorted(WALL_BUDGETS))
def test_the_budgets_are_the_nodes_defaults(key):
    node, param = key
    assert _defaults(node)[param] == WALL_BUDGETS[key]


def test_slow_motion_scales_the_budgets_and_x1_or_lockstep_do_not():
    g = trial_graph("tri_asym_10N", 0, "integrated", time_mode="realtime", real_time_factor=0.25)
    for (node, param), default in WALL_BUDGETS.items():
        assert g.node(node).parameters[param] == pytest.approx(default / 0.25)
    for mode, factor in (("realtime", 1.0), ("lockstep", 0.25)):
        g = trial_graph("tri_asym_10N", 0, "integrated", time_mode=mode, real_time_factor=factor)
        for (node, param), default in WALL_BUDGETS.items():
            assert g.node(node).parameters.get(param, default) in (default, 30.0), (mode, node, param)
    # A configuration's own value (the prototype's chunked watchdog) and a user override win.
    g = trial_graph("tri_asym_10N", 0, "prototype", time_mode="realtime", real_time_factor=0.25,
                    overrides=["slip_detector.effort_wait=0.5"])
    assert g.node("internal_force_controller").parameters["watchdog_timeout"] > 0.5
    assert g.node("slip_detector").parameters["effort_wait"] == 0.5
