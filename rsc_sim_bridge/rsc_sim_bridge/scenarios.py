"""Scenario files: YAML descriptions of a bench trial, with seeded randomization.

A scenario is a YAML mapping (see ``scenarios/*.yaml`` shipped with the package and the
package README). Numbers anywhere in it may be written as expressions of the variables
drawn in its ``random`` section (``"t_step + delay"``), so one file describes a family of
trials and the seed picks one. ROS-free.
"""

from __future__ import annotations

import ast
import copy
import operator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from rsc_description.paths import shipped_path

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
                raise ValueError(f"unknown variable {node.id!r} in expression {expr!r} (known: {sorted(env)})")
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
        except (SyntaxError, ValueError) as exc:
            raise ValueError(f"scenario field {path}: {exc}") from exc
    return obj


def draw_random(spec: dict[str, Any], seed: int) -> dict[str, float]:
    """Draw the ``random`` variables of a scenario from ``seed``.

    Each entry is ``[low, high]`` (uniform) or ``{normal: [mean, sd], clip: [low, high]}``
    or ``{choice: [a, b, ...]}``. Variables are drawn in file order from one
    ``numpy.random.default_rng(seed)`` stream, so a seed always gives the same trial.
    """
    rng = np.random.default_rng(seed)
    out: dict[str, float] = {}
    for name, d in (spec or {}).items():
        if isinstance(d, list) and len(d) == 2:
            lo, hi = (_eval(str(v), out) if isinstance(v, str) else float(v) for v in d)
            if hi < lo:
                raise ValueError(f"random.{name}: high {hi} < low {lo}")
            out[name] = float(rng.uniform(lo, hi))
        elif isinstance(d, dict) and "normal" in d:
            mean, sd = (float(v) for v in d["normal"])
            v = float(rng.normal(mean, sd))
            if "clip" in d:
                lo, hi = (float(x) for x in d["clip"])
                v = float(np.clip(v, lo, hi))
            out[name] = v
        elif isinstance(d, dict) and "choice" in d:
            out[name] = float(d["choice"][int(rng.integers(len(d["choice"])))])
        else:
            raise ValueError(
                f"random.{name}: expected [low, high], {{normal: [m, sd]}} or {{choice: [...]}}, got {d!r}"
            )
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
    """

    name: str
    seed: int
    variables: dict[str, float]
    data: dict[str, Any]
    source: str

    def get(self, dotted: str, default: Any = None) -> Any:
        node: Any = self.data
        for part in dotted.split("."):
            if not isinstance(node, dict) or part not in node:
                return default
            node = node[part]
        return node

    @property
    def duration(self) -> float:
        return float(self.data.get("duration", 2.0))


def scenario_dir() -> Path:
    """Folder of the shipped scenario files (installed share folder or source tree)."""
    return shipped_path("rsc_sim_bridge", "scenarios", _PKG_DIR.parent)


def list_scenarios() -> list[str]:
    """Names of the shipped scenarios."""
    return sorted(p.stem for p in scenario_dir().glob("*.yaml"))


def scenario_path(name_or_path: str | Path) -> Path:
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") and p.is_file():
        return p
    cand = scenario_dir() / f"{name_or_path}.yaml"
    if cand.is_file():
        return cand
    raise ValueError(f"unknown scenario {str(name_or_path)!r}; shipped: {list_scenarios()} (or give a YAML path)")


def load_scenario(name_or_path: str | Path, seed: int = 0, overrides: dict[str, Any] | None = None) -> Scenario:
    """Load a scenario by name (shipped) or YAML path and resolve it for ``seed``.

    ``overrides`` maps dotted keys (``"object.friction"``) to values applied after
    resolution (for tests and sweeps).
    """
    if not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed must be a non-negative int, got {seed!r}")
    path = scenario_path(name_or_path)
    raw = yaml.safe_load(path.read_text(encoding="utf-8"))
    if not isinstance(raw, dict):
        raise ValueError(f"{path}: a scenario must be a YAML mapping")
    variables = draw_random(raw.get("random", {}), int(seed))
    data = _resolve({k: v for k, v in raw.items() if k != "random"}, variables)
    for key, value in (overrides or {}).items():
        node = data
        parts = key.split(".")
        for part in parts[:-1]:
            node = node.setdefault(part, {})
        node[parts[-1]] = copy.deepcopy(value)
    return Scenario(str(data.get("name", path.stem)), int(seed), variables, data, str(path))


def randomize_trial(name_or_path: str | Path, seed: int) -> dict[str, float]:
    """The random trial parameters a seed gives for a scenario (e.g. controlled_trials)."""
    raw = yaml.safe_load(scenario_path(name_or_path).read_text(encoding="utf-8"))
    return draw_random(raw.get("random", {}), int(seed))
