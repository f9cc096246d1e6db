"""rsc experiment generated: a draw written as a scenario file is the same trial."""

import dataclasses

import pytest
from rsc_experiments.generated import scenario_file
from rsc_experiments.generator import draw

from rsc_sim_bridge.scenarios import load_scenario


@pytest.mark.parametrize(("split", "seed"), [("test", 0), ("test", 7), ("ood", 1), ("ood", 4)])
def test_the_written_scenario_is_the_draw(tmp_path, split, seed):
    path, d = scenario_file(split, seed, tmp_path)
    assert d == draw(seed, split)
    written = load_scenario(path, d.sim_seed)
    overrides = {k: v for k, v in d.overrides.items() if k != "grasp.reflex"}  # the controller reacts
    direct = load_scenario(d.scenario, d.sim_seed, {**overrides, "duration": d.duration})
    assert written.config.grasp.reflex is None
    # Every typed key, geometry to reflex, but its name.
    assert dataclasses.replace(written.config, name=direct.config.name) == direct.config
    assert written.name == f"gen_{split}_{seed}_{d.family}"
