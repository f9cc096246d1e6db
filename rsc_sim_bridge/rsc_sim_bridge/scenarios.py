"""Scenario files: YAML descriptions of a bench trial, with seeded randomization.

A scenario is a YAML mapping (see ``scenarios/*.yaml`` shipped with the package and the
package README). Numbers anywhere in it may be written as expressions of the variables
drawn in its ``random`` section (``"t_step + delay"``), so one file describes a family of
trials and the seed picks one. ROS-free.

Loading validates the whole file (:mod:`rsc_sim_bridge.scenario_config`): an unknown key,
a wrong type, an out-of-range value, malformed YAML or a missing file raise
:class:`rsc_common.errors.ConfigError` (a ``ValueError``) with one line naming it.
"""

from __future__ import annotations

import ast
import copy
import operator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rsc_common.errors import ConfigError, did_you_mean
from rsc_description.paths import shipped_path
from rsc_sim_bridge.scenario_config import RANDOM_KEY, ScenarioConfig

_PKG_DIR = Path(__file__).resolve().parent / "scenarios"

_OPS = {
    ast.Add: operator.add,
    ast.Sub: operator.sub,
    ast.Mult: operator.mul,
    ast.Div: operator.truediv,
    ast.USub: operator.neg,
    ast.UAdd: operator.pos,
    ast.Pow: operator.pow,
}
_FUNCS = {"min": min, "max": max, "abs": abs}


def _eval(expr: str, env: dict[str, float]) -> float:
    """Evaluate an arithmetic expression over ``env`` (numbers, names, + - * / **, min/max/abs)."""

    def ev(node: ast.AST) -> float:
        if isinstance(node, ast.Expression):
            return ev(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)):
            return float(node.value)
        if isinstance(node, ast.Name):
            if node.id not in env:
                raise ValueError(
                    f"unknown variable {node.id!r}{did_you_mean(node.id, env)} in expression {expr!r} "
                    f"(known: {sorted(env)})"
                )
            return float(env[node.id])
        if isinstance(node, ast.BinOp) and type(node.op) in _OPS:
            return _OPS[type(node.op)](ev(node.left), ev(node.right))
        if isinstance(node, ast.UnaryOp) and type(node.op) in _OPS:
            return _OPS[type(node.op)](ev(node.operand))
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Name) and node.func.id in _FUNCS:
            return float(_FUNCS[node.func.id](*[ev(a) for a in node.args]))
        raise ValueError(f"unsupported syntax in expression {expr!r}")

    return ev(ast.parse(expr, mode="eval"))


def _resolve(obj: Any, env: dict[str, float], path: str = "") -> Any:
    if isinstance(obj, dict):
        return {k: _resolve(v, env, f"{path}.{k}" if path else str(k)) for k, v in obj.items()}
    if isinstance(obj, list):
        return [_resolve(v, env, f"{path}[{i}]") for i, v in enumerate(obj)]
    if isinstance(obj, str) and obj.startswith("="):
        try:
            return _eval(obj[1:], env)
        except (SyntaxError, ValueError, TypeError, ZeroDivisionError, OverflowError) as exc:
            why = f"invalid expression {obj!r}: {exc.msg}" if isinstance(exc, SyntaxError) else str(exc)
            raise ConfigError(f"{path}: {why}") from exc
    return obj


_RANDOM_FORMS = "[low, high], {normal: [mean, sd], clip: [low, high]} or {choice: [a, b, ...]}"


def _random_number(v: Any, out: dict[str, float], where: str) -> float:
    if isinstance(v, str):
        try:
            return _eval(v.removeprefix("="), out)
        except (SyntaxError, ValueError, TypeError, ZeroDivisionError) as exc:
            why = f"invalid expression {v!r}: {exc.msg}" if isinstance(exc, SyntaxError) else str(exc)
            raise ConfigError(f"{where}: {why}") from exc
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not np.isfinite(v):
        raise ConfigError(f"{where}: expected a finite number, got {v!r}")
    return float(v)


def _pair(v: Any, out: dict[str, float], where: str) -> tuple[float, float]:
    if not isinstance(v, list) or len(v) != 2:
        raise ConfigError(f"{where}: expected [a, b], got {v!r}")
    return _random_number(v[0], out, f"{where}[0]"), _random_number(v[1], out, f"{where}[1]")


def draw_random(spec: dict[str, Any], seed: int) -> dict[str, float]:
    """Draw the ``random`` variables of a scenario from ``seed``.

    Each entry is ``[low, high]`` (uniform) or ``{normal: [mean, sd], clip: [low, high]}``
    or ``{choice: [a, b, ...]}``. Variables are drawn in file order from one
    ``numpy.random.default_rng(seed)`` stream, so a seed always gives the same trial.
    Bounds may be numbers or expressions of the variables drawn before.

    Raises
    ------
    ConfigError
        A malformed entry, naming ``random.<name>``.
    """
    if spec is None:
        spec = {}
    if not isinstance(spec, dict):
        raise ConfigError(f"{RANDOM_KEY}: expected a mapping {{name: distribution}}, got {spec!r}")
    rng = np.random.default_rng(seed)
    out: dict[str, float] = {}
    for name, d in spec.items():
        where = f"{RANDOM_KEY}.{name}"
        if not isinstance(name, str) or not name.isidentifier():
            raise ConfigError(f"{where}: a variable name must be an identifier (used in expressions)")
        if isinstance(d, list) and len(d) == 2:
            lo, hi = _pair(d, out, where)
            if hi < lo:
                raise ConfigError(f"{where}: high {hi} < low {lo}")
            out[name] = float(rng.uniform(lo, hi))
        elif isinstance(d, dict) and "normal" in d:
            unknown = sorted(set(d) - {"normal", "clip"})
            if unknown:
                raise ConfigError(f"{where}: unknown key {unknown[0]!r}{did_you_mean(unknown[0], ['clip'])}; "
                                  f"a normal variable has: normal, clip")
            mean, sd = _pair(d["normal"], out, f"{where}.normal")
            if sd < 0:
                raise ConfigError(f"{where}.normal: the standard deviation must be >= 0, got {sd}")
            v = float(rng.normal(mean, sd))
            if "clip" in d:
                lo, hi = _pair(d["clip"], out, f"{where}.clip")
                if hi < lo:
                    raise ConfigError(f"{where}.clip: high {hi} < low {lo}")
                v = float(np.clip(v, lo, hi))
            out[name] = v
        elif isinstance(d, dict) and "choice" in d:
            unknown = sorted(set(d) - {"choice"})
            choice = d["choice"]
            if unknown:
                raise ConfigError(f"{where}: unknown key {unknown[0]!r}; a choice variable has: choice")
            if not isinstance(choice, list) or not choice:
                raise ConfigError(f"{where}.choice: expected a non-empty list of numbers, got {choice!r}")
            values = [_random_number(c, out, f"{where}.choice[{i}]") for i, c in enumerate(choice)]
            out[name] = values[int(rng.integers(len(values)))]
        else:
            hint = ""
            if isinstance(d, dict) and d:
                hint = did_you_mean(str(next(iter(d))), ["normal", "choice", "clip"])
            raise ConfigError(f"{where}: expected {_RANDOM_FORMS}, got {d!r}{hint}")
    return out


@dataclass
class Scenario:
    """A resolved scenario: the YAML tree with every expression evaluated for one seed.

    Attributes
    ----------
    name : str
    seed : int
    variables : dict
        The drawn random variables.
    data : dict
        The resolved YAML tree.
    source : str
        Where it came from (path).
    config : ScenarioConfig
        The validated, typed form of ``data`` (built from ``data`` when not given).
    """

    name: str
    seed: int
    variables: dict[str, float]
    data: dict[str, Any]
    source: str
    config: ScenarioConfig = field(default=None, repr=False)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        if self.config is None:
            self.config = ScenarioConfig.from_dict(self.data, self.source)

    def get(self, dotted: str, default: Any = None) -> Any:
        node: Any = self.data
        for part in dotted.split("."):
            if not isinstance(node, dict) or part not in node:
                return default
            node = node[part]
        return node

    @property
    def duration(self) -> float:
        return self.config.duration


def scenario_dir() -> Path:
    """Folder of the shipped scenario files (installed share folder or source tree)."""
    return shipped_path("rsc_sim_bridge", "scenarios", _PKG_DIR.parent)


def list_scenarios() -> list[str]:
    """Names of the shipped scenarios."""
    return sorted(p.stem for p in scenario_dir().glob("*.yaml"))


def scenario_path(name_or_path: str | Path) -> Path:
    """The file of a shipped scenario name or a YAML path.

    Raises
    ------
    ConfigError
        No such file, not a YAML file, or no such shipped scenario (with the closest name).
    """
    p = Path(name_or_path)
    text = str(name_or_path)
    looks_like_path = p.suffix != "" or "/" in text
    if looks_like_path:
        if p.suffix not in (".yaml", ".yml"):
            raise ConfigError(f"scenario {text!r} is not a YAML file (.yaml or .yml) nor a shipped name; "
                              f"shipped: {', '.join(list_scenarios())}")
        if not p.exists():
            raise ConfigError(f"scenario file {text} does not exist")
        if not p.is_file():
            raise ConfigError(f"scenario {text} is not a file")
        return p
    cand = scenario_dir() / f"{text}.yaml"
    if cand.is_file():
        return cand
    shipped = list_scenarios()
    raise ConfigError(
        f"unknown scenario {text!r}{did_you_mean(text, shipped)}; shipped: {', '.join(shipped)} (or give a YAML path)"
    )


def read_scenario_file(path: Path) -> dict[str, Any]:
    """The raw YAML mapping of a scenario file (ConfigError if unreadable or not a mapping)."""
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read the scenario: {exc}") from exc
    try:
        raw = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
        problem = getattr(exc, "problem", None) or str(exc)
        raise ConfigError(f"{path}: not valid YAML{where}: {problem}") from exc
    if not isinstance(raw, dict):
        raise ConfigError(f"{path}: a scenario must be a YAML mapping, got {type(raw).__name__ if raw is not None else 'an empty file'}")
    bad = [k for k in raw if not isinstance(k, str)]
    if bad:
        raise ConfigError(f"{path}: keys must be strings, got {bad[0]!r}")
    return raw


def _apply_override(data: dict[str, Any], key: Any, value: Any, source: str) -> None:
    if not isinstance(key, str) or not key or any(not part for part in key.split(".")):
        raise ConfigError(f"{source}: override key {key!r} is not a dotted scenario key (e.g. 'object.friction')")
    node = data
    parts = key.split(".")
    for i, part in enumerate(parts[:-1]):
        node = node.setdefault(part, {})
        if node is None:
            node = {}
        if not isinstance(node, dict):
            raise ConfigError(f"{source}: override {key!r}: {'.'.join(parts[: i + 1])} is not a mapping")
    node[parts[-1]] = copy.deepcopy(value)


def load_scenario(name_or_path: str | Path, seed: int = 0, overrides: dict[str, Any] | None = None) -> Scenario:
    """Load a scenario by name (shipped) or YAML path and resolve it for ``seed``.

    ``overrides`` maps dotted keys (``"object.friction"``) to values applied after
    resolution (for tests and sweeps); they are validated with the file.

    Raises
    ------
    ConfigError
        A bad file, key, value or override; one line naming it.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"seed must be a non-negative int, got {seed!r}")
    path = scenario_path(name_or_path)
    raw = read_scenario_file(path)
    try:
        variables = draw_random(raw.get(RANDOM_KEY, {}), int(seed))
        data = _resolve({k: v for k, v in raw.items() if k != RANDOM_KEY}, variables)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from exc
    for key, value in (overrides or {}).items():
        _apply_override(data, key, value, str(path))
    source = f"{path} (with overrides)" if overrides else str(path)
    config = ScenarioConfig.from_dict(data, source)
    return Scenario(str(data.get("name", path.stem)), int(seed), variables, data, str(path), config)


def randomize_trial(name_or_path: str | Path, seed: int) -> dict[str, float]:
    """The random trial parameters a seed gives for a scenario (e.g. controlled_trials)."""
    path = scenario_path(name_or_path)
    try:
        return draw_random(read_scenario_file(path).get(RANDOM_KEY, {}), int(seed))
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from exc
