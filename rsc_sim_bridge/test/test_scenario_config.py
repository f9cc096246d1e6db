"""The typed scenario config: shipped scenarios give exactly the trials they gave before;
every kind of mistake is refused with one line naming it (unit tests and `./rsc sim`)."""

from __future__ import annotations

import dataclasses
import json
import os
import re
import subprocess
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from rsc_common.errors import ConfigError
from rsc_sim_bridge.scenario_config import ScenarioConfig, schema_rows
from rsc_sim_bridge.scenarios import list_scenarios, load_scenario, randomize_trial, scenario_dir

HERE = Path(__file__).resolve().parent
SNAPSHOTS = HERE / "data" / "scenario_snapshots.json"
ROOT = HERE.parent.parent
SYM2 = "sym2_intermediate_20N"


# ----------------------------------------------------------------------------- same trials as before


def _plain(x: Any) -> Any:
    if dataclasses.is_dataclass(x):
        return {f.name: _plain(getattr(x, f.name)) for f in dataclasses.fields(x)}
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.ndarray):
        return _plain(x.tolist())
    if isinstance(x, np.generic):
        return x.item()
    return x


def snapshot(name: str, seed: int) -> dict[str, Any]:
    """Everything a Simulation takes from its scenario (values, not objects)."""
    from rsc_sim_bridge.sim import Simulation

    sc = load_scenario(name, seed)
    with Simulation(name, seed, tactile=True) as s:
        u = s.upstream
        return _plain({
            "name": sc.name, "seed": sc.seed, "variables": sc.variables, "data": sc.data, "duration": sc.duration,
            "dt": s.dt, "object": s.object_spec, "q0": s._state.q, "pad_friction": s.physics.pad_friction,
            "upstream": {k: getattr(u, k, None) for k in ("q_hold", "kp", "kd", "ramp_time", "touch_force", "_st",
                                                          "_sv", "_qt_t", "_qt_q", "approach_speed", "approach_gain",
                                                          "open_windows")},
            "fingers": [(f.finger, f.pad, f.target_force, f.approach) for f in u.fingers],
            "reflex": s.reflex.p if s.reflex is not None else None,
            "fixture": (s.fixture_force, s.release_start, s.release_end, s.fixture_phases),
            "bench": (s.axis, s._prof_t, s._prof_f, s.bench_damping, s.bench_stroke, s.bench_end_stiffness),
            "noise": (s.torque_ripple, s.effort_noise), "pze": s.pze_params, "pzr": s.pzr_params,
            "pzr_every": s.pzr_every,
        })


def snapshot_with_overrides(name: str, seed: int, overrides: dict[str, Any]) -> dict[str, Any]:
    from rsc_sim_bridge.sim import Simulation

    sc = load_scenario(name, seed, overrides)
    with Simulation(name, seed, overrides=overrides) as s:
        return _plain({"data": sc.data, "pze": s.pze_params, "object": s.object_spec,
                       "reflex": s.reflex.p if s.reflex is not None else None})


def _same(a: Any, b: Any, path: str = "") -> list[str]:
    """Paths where two JSON trees differ (exact: floats compared with ==)."""
    if isinstance(a, dict) and isinstance(b, dict):
        out = [f"{path}.{k}: only on one side" for k in set(a) ^ set(b)]
        for k in set(a) & set(b):
            out += _same(a[k], b[k], f"{path}.{k}")
        return out
    if isinstance(a, list) and isinstance(b, list) and len(a) == len(b):
        return [d for i, (x, y) in enumerate(zip(a, b, strict=True)) for d in _same(x, y, f"{path}[{i}]")]
    return [] if a == b and type(a) is type(b) else [f"{path}: {a!r} != {b!r}"]


def test_every_shipped_scenario_gives_the_trial_it_gave_before():
    """Bit-identical inputs (resolved tree, drawn variables, every value the simulator
    uses) for every shipped scenario at seeds 0, 3, 11: the same trials."""
    golden = json.loads(SNAPSHOTS.read_text())["seeds"]
    assert sorted({k.split("/")[0] for k in golden}) == list_scenarios(), "a scenario without a snapshot"
    for key, want in golden.items():
        name, seed = key.split("/")
        got = json.loads(json.dumps(snapshot(name, int(seed))))
        diff = _same(want, got)
        assert not diff, f"{key}: {diff[:5]}"


def test_domain_randomization_overrides_give_the_trial_they_gave_before():
    """The slip detector's training overrides (object.friction, pze.*, grasp.reflex)."""
    for case in json.loads(SNAPSHOTS.read_text())["overrides"]:
        got = json.loads(json.dumps(snapshot_with_overrides(case["scenario"], case["seed"], case["overrides"])))
        diff = _same(case["snapshot"], got)
        assert not diff, f"{case['scenario']}/{case['seed']}: {diff[:5]}"


def test_shipped_files_are_loaded_unchanged_and_resolved_per_seed():
    for name in list_scenarios():
        sc = load_scenario(name, 5)
        assert isinstance(sc.config, ScenarioConfig)
        assert sc.config.duration == sc.duration == float(sc.data.get("duration", 2.0))
        assert sc.variables == randomize_trial(name, 5)
    a, b = load_scenario("controlled_trials", 4), load_scenario("controlled_trials", 5)
    assert a.config.grasp.fingers[0].target_force == a.variables["Fn0"] != b.variables["Fn0"]
    # An expression of drawn variables, resolved: the force schedule's ramp end.
    t_end = a.variables["t_step"] + a.variables["delay"] + a.variables["ramp"]
    assert a.config.grasp.force_schedule[2] == (t_end, a.variables["Fn1"] / a.variables["Fn0"])


# ----------------------------------------------------------------------------- refusals


def _write(tmp_path: Path, text: str, name: str = "sc.yaml") -> Path:
    p = tmp_path / name
    p.write_text(text)
    return p


def _edited(tmp_path: Path, old: str, new: str) -> Path:
    src = (scenario_dir() / f"{SYM2}.yaml").read_text()
    assert old in src
    return _write(tmp_path, src.replace(old, new, 1))


def _refusal(path: Path | str, overrides: dict | None = None) -> str:
    with pytest.raises(ConfigError) as info:
        load_scenario(path, 0, overrides)
    msg = str(info.value)
    assert "\n" not in msg
    return msg


@pytest.mark.parametrize(
    ("old", "new", "expected"),
    [
        ("  damping: 150.0 ", "  dampnig: 5 ",
         r"unknown key 'bench\.dampnig' \(did you mean 'damping'\?\); known keys in bench: axis, damping, "
         r"end_stiffness, profile, stroke"),
        ("  ramp_time: 0.12", "  ramp_tme: 0.1",
         r"unknown key 'grasp\.ramp_tme' \(did you mean 'ramp_time'\?\); known keys in grasp: .*ramp_time"),
        ("fixture:", "fixtrue:", r"unknown key 'fixtrue' \(did you mean 'fixture'\?\); known keys at the top level"),
        ("  friction: 0.8", "  frction: 0.8",
         r"unknown key 'object\.frction' \(did you mean 'friction'\?\); known keys in object: "),
        ("{finger: 1, pad:", "{fnger: 1, pad:", r"unknown key 'grasp\.fingers\[0\]\.fnger' \(did you mean 'finger'\?\)"),
        ("hand:\n  q0: {f2_j1", "hand:\n  q0: {f2_j11", r"hand\.q0: unknown joint 'f2_j11' \(did you mean 'f2_j1'\?\)"),
        ("  ramp_time: 0.12", "  ramp_time: fast", r"grasp\.ramp_time: expected a number \[s\], got str 'fast'"),
        ("  ramp_time: 0.12", "  ramp_time: -1", r"grasp\.ramp_time: must be >= 0\.0 \[s\], got -1"),
        ("  ramp_time: 0.12", "  ramp_time: true", r"grasp\.ramp_time: expected a number \[s\], got bool True"),
        ("  mass: 0.15", "  mass: -1", r"object\.mass must be > 0, got -1"),
        ("  axis: y", "  axis: w", r"object\.axis must be 'x', 'y' or 'z', got 'w'"),
        ("duration: 2.0", "duration: 0", r"duration: must be > 0\.0 \[s\], got 0"),
        ("  axis: [0.0, 1.0, 0.0]", "  axis: [0.0, 0.0, 0.0]", r"bench\.axis: must be a non-zero 3-vector"),
        ("  axis: [0.0, 1.0, 0.0]", "  axis: [0.0, 1.0]", r"bench\.axis: expected a list of 3 numbers"),
        ("[10.0, 20.0]]", "[0.1, 20.0]]", r"bench\.profile: breakpoint times must be non-decreasing"),
        ("release_end: 0.4", "release_end: 0.2", r"fixture\.release_end: must be >= release_start 0\.3, got 0\.2"),
        ("pad: f1_intermediate", "pad: f1_intermediat", r"grasp\.fingers\[0\]\.pad: 'f1_intermediat' is not one of"),
        ('"=t_step + rise"', '"=t_stp + rise"',
         r"bench\.profile\[4\]\[0\]: unknown variable 't_stp' \(did you mean 't_step'\?\)"),
        ('"=t_step + rise"', '"=t_step +"', r"bench\.profile\[4\]\[0\]: invalid expression"),
        ("  rise: [0.03, 0.08]", "  rise: {normal: [0.05, 0.01], clp: [0, 1]}",
         r"random\.rise: unknown key 'clp' \(did you mean 'clip'\?\)"),
        ("  rise: [0.03, 0.08]", "  rise: {nromal: [0.05, 0.01]}", r"random\.rise: expected .* \(did you mean 'normal'\?\)"),
        ("  rise: [0.03, 0.08]", "  rise: [0.08, 0.03]", r"random\.rise: high 0\.03 < low 0\.08"),
    ],
    ids=["bench_key", "grasp_key", "top_key", "object_key", "finger_key", "joint_name", "type", "range", "bool",
         "object_range", "object_choice", "duration", "zero_axis", "axis_length", "profile_order", "release_order",
         "pad_name", "expression_variable", "expression_syntax", "random_key", "random_form", "random_bounds"],
)
def test_a_mistake_is_refused_with_its_path(tmp_path, old, new, expected):
    msg = _refusal(_edited(tmp_path, old, new))
    assert str(tmp_path) in msg, msg  # names the file
    assert re.search(expected, msg), msg


def test_pze_pzr_and_reflex_keys_are_checked(tmp_path):
    src = (scenario_dir() / f"{SYM2}.yaml").read_text()
    p = _write(tmp_path, src + "pze: {band_lwo: 20.0}\n")
    assert re.search(r"unknown key 'pze\.band_lwo' \(did you mean 'band_low'\?\)", _refusal(p))
    p = _write(tmp_path, src + "pzr: {rate: fast}\n")
    assert "pzr.rate: expected a number [Hz], got str 'fast'" in _refusal(p)
    p = _write(tmp_path, src + "pze: {band_low: 3000.0}\n")
    assert "pze: PzE band [3000.0, 2500.0] Hz invalid" in _refusal(p)
    p = _write(tmp_path, src + "pze: {filter_order: 2.5}\n")
    assert "pze.filter_order: expected an integer, got float 2.5" in _refusal(p)
    msg = _refusal(SYM2, {"grasp.reflex": {"dlay": 0.01}})
    assert "unknown key 'grasp.reflex.dlay' (did you mean 'delay'?)" in msg and "(with overrides)" in msg


def test_overrides_are_validated_with_the_file():
    assert "unknown key 'object.frction' (did you mean 'friction'?)" in _refusal(SYM2, {"object.frction": 0.3})
    assert "override 'object.friction.x': object.friction is not a mapping" in _refusal(
        SYM2, {"object.friction.x": 1.0})
    assert "unknown pad 'f9_tip'" in _refusal(SYM2, {"hand.pad_friction": {"f9_tip": 1.0}})
    # Valid overrides still apply, on top of the file.
    sc = load_scenario(SYM2, 0, {"object.friction": 0.3, "bench.profile": [[0, 0], [1, 2]]})
    assert sc.config.object.friction == 0.3 and sc.config.bench.profile == ((0.0, 0.0), (1.0, 2.0))


def test_malformed_missing_and_non_yaml_files_are_refused(tmp_path):
    msg = _refusal(_write(tmp_path, "name: x\nobject: {radius: [1\n"))
    assert re.search(r"sc\.yaml: not valid YAML at line 3, column 1: expected ',' or ']'", msg), msg
    assert "a scenario must be a YAML mapping, got list" in _refusal(_write(tmp_path, "- 1\n- 2\n"))
    assert "got an empty file" in _refusal(_write(tmp_path, ""))
    assert _refusal(tmp_path / "nope.yaml") == f"scenario file {tmp_path / 'nope.yaml'} does not exist"
    notes = _write(tmp_path, "hello\n", "notes.txt")
    assert f"scenario {str(notes)!r} is not a YAML file (.yaml or .yml)" in _refusal(notes)
    assert _refusal("sym2_intermediate_2ON").startswith(
        "unknown scenario 'sym2_intermediate_2ON' (did you mean 'sym2_intermediate_20N'?); shipped: ")
    with pytest.raises(ConfigError, match="seed must be a non-negative int"):
        load_scenario(SYM2, -1)


def test_a_valid_file_with_every_optional_section_loads(tmp_path):
    """Keys the shipped files do not use are accepted with their types."""
    src = (scenario_dir() / f"{SYM2}.yaml").read_text()
    extra = {
        "solver_iterations": 80,
        "pze": {"band_low": 40, "texture_wavelength": [0.0002, 0.0003]},
        "pzr": {"rate": 50.0, "subsamples": 2},
    }
    data = yaml.safe_load(src)
    data.update(extra)
    data["hand"].update({"kp": {"f1_j1": 3}, "kd": {"f1_j1": 0.01}, "pad_friction": {"f1_distal": 0.5},
                         "torque_ripple": 0.0, "effort_noise": 0.001})
    data["grasp"].update({"touch_force": 0.1, "open": [[1.0, 1.2]], "reflex": {"delay": 0.01, "false_duration": [0.01, 0.02]}})
    data["bench"]["end_stiffness"] = 1000
    data["fixture"]["rehold"] = [[1.0, 1.5, 1.6]]
    data["object"].update({"shape": "box", "size": [0.05, 0.03, 0.1], "spinning_friction": 0.001})
    cfg = load_scenario(_write(tmp_path, yaml.safe_dump(data)), 2).config
    assert cfg.solver_iterations == 80 and cfg.pze.band_low == 40.0 and type(cfg.pze.band_low) is float
    assert cfg.pze.texture_wavelength == (0.0002, 0.0003) and cfg.pzr.subsamples == 2
    assert cfg.grasp.reflex.delay == 0.01 and cfg.grasp.open == ((1.0, 1.2),)
    assert cfg.fixture.rehold == ((1.0, 1.5, 1.6),) and cfg.object.size == (0.05, 0.03, 0.1)
    assert cfg.hand.kp == {"f1_j1": 3.0} and cfg.bench.end_stiffness == 1000.0


def test_readme_documents_every_scenario_key():
    readme = (ROOT / "rsc_sim_bridge" / "README.md").read_text()
    missing = [p for p, *_ in schema_rows() if f"`{p}`" not in readme]
    assert not missing, f"rsc_sim_bridge/README.md does not document {missing}"


# ----------------------------------------------------------------------------- ./rsc sim


def _rsc(*args: str, timeout: float = 60.0) -> subprocess.CompletedProcess:
    return subprocess.run([str(ROOT / "rsc"), *args], capture_output=True, text=True, timeout=timeout,
                          env={**os.environ, "RSC_TRACEBACK": ""})


def _stderr_lines(proc: subprocess.CompletedProcess) -> list[str]:
    # PyBullet prints its build banner on stderr when it is imported (C printf, not ours).
    return [ln for ln in proc.stderr.splitlines() if not ln.startswith("pybullet build time:")]


@pytest.mark.parametrize(
    ("kind", "expected"),
    [
        ("unknown_key", r"^rsc sim: .*bad\.yaml: unknown key 'bench\.dampnig' \(did you mean 'damping'\?\)"),
        ("malformed", r"^rsc sim: .*bad\.yaml: not valid YAML at line \d+"),
        ("missing", r"^rsc sim: scenario file .*missing\.yaml does not exist$"),
        ("not_yaml", r"^rsc sim: scenario '.*bad\.txt' is not a YAML file"),
        ("object_key", r"^rsc sim: .*bad\.yaml: unknown key 'object\.frction'"),
    ],
)
def test_rsc_sim_refuses_a_bad_scenario_in_one_line(tmp_path, kind, expected):
    src = (scenario_dir() / f"{SYM2}.yaml").read_text()
    path = {
        "unknown_key": lambda: _write(tmp_path, src.replace("  damping: 150.0", "  dampnig: 5", 1), "bad.yaml"),
        "malformed": lambda: _write(tmp_path, src + "bench: [\n", "bad.yaml"),
        "missing": lambda: tmp_path / "missing.yaml",
        "not_yaml": lambda: _write(tmp_path, "x\n", "bad.txt"),
        "object_key": lambda: _write(tmp_path, src.replace("  friction: 0.8", "  frction: 0.8", 1), "bad.yaml"),
    }[kind]()
    proc = _rsc("sim", "--scenario", str(path), "--duration", "0.01")
    lines = _stderr_lines(proc)
    assert proc.returncode == 2, proc.stderr
    assert len(lines) == 1 and re.search(expected, lines[0]), proc.stderr
    assert "Traceback" not in proc.stderr and proc.stdout.strip() == ""


def test_rsc_sim_refuses_a_missing_urdf_in_one_line(monkeypatch, capsys):
    """A broken install (the gripper URDF missing): one line, exit code 2."""
    from rsc_sim_bridge import cli, physics

    def missing():
        raise FileNotFoundError("gripper URDF not found (looked in the ament index and at /nowhere/rsc_hand.urdf)")

    monkeypatch.setattr(physics, "urdf_path", missing)
    monkeypatch.delenv("RSC_TRACEBACK", raising=False)
    assert cli.sim(["--scenario", SYM2, "--duration", "0.01"]) == 2
    err = capsys.readouterr().err.splitlines()
    assert err == ["rsc sim: gripper URDF not found (looked in the ament index and at /nowhere/rsc_hand.urdf)"]


if __name__ == "__main__" and "--regenerate" in sys.argv:
    # Only when a scenario file or a default changes on purpose (then the trials change).
    # The override cases are the slip detector's domain randomization of a few seeds
    # (rsc_experiments.sim_trials.domain_overrides), stored in the file: kept, re-simulated.
    old = json.loads(SNAPSHOTS.read_text())
    seeds = {f"{n}/{s}": snapshot(n, s) for n in list_scenarios() for s in (0, 3, 11)}
    overrides = [{**c, "snapshot": snapshot_with_overrides(c["scenario"], c["seed"], c["overrides"])}
                 for c in old["overrides"]]
    SNAPSHOTS.write_text(json.dumps({"_about": old["_about"], "seeds": seeds, "overrides": overrides},
                                    sort_keys=True, separators=(",", ":")) + "\n")
