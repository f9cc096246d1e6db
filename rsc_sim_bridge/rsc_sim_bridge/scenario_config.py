"""The typed, validated form of a scenario (ROS-free).

:func:`ScenarioConfig.from_dict` turns a resolved scenario tree (every ``"=..."``
expression already evaluated, see :mod:`rsc_sim_bridge.scenarios`) into frozen
dataclasses, or raises :class:`rsc_common.errors.ConfigError` with one line that names
the culprit:

- an unknown key: its full dotted path, a difflib suggestion and the known keys at
  that level (``unknown key 'bench.dampnig' (did you mean 'damping'?); known keys in
  bench: axis, damping, ...``);
- a wrong type or an out-of-range value: the path, the value and the rule
  (``grasp.ramp_time must be >= 0 [s], got -1.0``).

Defaults are those the simulator has always used, so a valid file gives the same trial
as before. The schema is the fields below; each carries its unit and meaning in its
metadata, and :func:`schema_rows` lists every key for the README.
"""

# _key() returns a dataclasses.field carrying the schema metadata, not a shared default.
# ruff: noqa: RUF009

from __future__ import annotations

import functools
import itertools
import math
import re
import typing
from collections.abc import Callable, Iterator
from dataclasses import MISSING, Field, dataclass, field, fields, is_dataclass
from typing import Any

from rsc_common.errors import ConfigError, did_you_mean
from rsc_description.hand import JOINT_NAMES, PAD_NAMES
from rsc_sim_bridge.object_spec import ObjectSpec
from rsc_sim_bridge.pze import PzeParams
from rsc_sim_bridge.pzr import PzrParams
from rsc_sim_bridge.upstream import ReflexParams

# ----------------------------------------------------------------------------- schema


def _key(
    default: Any = MISSING,
    unit: str = "",
    doc: str = "",
    *,
    kind: str | None = None,
    low: float | None = None,
    high: float | None = None,
    above: float | None = None,
    choices: tuple[str, ...] | None = None,
    factory: Callable[[], Any] | None = None,
) -> Any:
    """A schema field: default, unit, meaning and the rule its value must follow.

    ``low``/``high``: inclusive bounds; ``above``: strict lower bound. ``kind`` names a
    structured value (see :func:`_convert`); plain numbers and strings follow the type.
    """
    meta = {"unit": unit, "doc": doc, "kind": kind, "low": low, "high": high, "above": above, "choices": choices}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


@dataclass(frozen=True)
class HandConfig:
    """``hand:`` the gripper's posture, gains, friction factors and actuation noise."""

    q0: dict[str, float] = _key(unit="rad", doc="initial and held posture {joint: angle}; unlisted joints 0",
                                kind="joints", factory=dict)
    kp: dict[str, float] = _key(unit="N m/rad", doc="PD stiffness of the held joints {joint: gain} "
                                "(defaults: 2.0 _rot/_j1, 1.0 _j2, 0.4 _j3)", kind="joints", factory=dict)
    kd: dict[str, float] = _key(unit="N m s/rad", doc="PD damping {joint: gain} (defaults: 0.004 _rot/_j1, "
                                "0.002 _j2, 0.001 _j3)", kind="joints", factory=dict)
    pad_friction: dict[str, float] = _key(unit="1", doc="per-pad factor on object.friction {pad: factor}; "
                                          "unlisted pads 1", kind="pads", factory=dict, low=0.0)
    torque_ripple: float = _key(0.002, "N m", "rms ripple on every applied torque", low=0.0)
    effort_noise: float = _key(0.004, "N m", "rms noise of the measured joint torque (effort)", low=0.0)


@dataclass(frozen=True)
class FingerConfig:
    """One entry of ``grasp.fingers``: a finger that closes on the object."""

    finger: int = _key(unit="", doc="finger number", low=1, high=4)
    pad: str = _key(unit="", doc="pad that makes the contact (a PAD_NAMES entry)", choices=PAD_NAMES)
    target_force: float = _key(unit="N", doc="normal force the squeeze ramps to", low=0.0)
    approach: dict[str, float] = _key(unit="N m", doc="closing torques before contact {joint: torque}",
                                      kind="joints", factory=dict)


@dataclass(frozen=True)
class GraspConfig:
    """``grasp:`` the scripted upstream grasp."""

    ramp_time: float = _key(0.15, "s", "squeeze from touch to target_force", low=0.0)
    touch_force: float = _key(0.05, "N", "normal force that ends a finger's approach", low=0.0)
    approach_speed: float = _key(0.15, "rad/s", "closing speed of the approach joints", above=0.0)
    fingers: tuple[FingerConfig, ...] = _key(unit="", doc="the grasping fingers (mappings as below)",
                                             kind="fingers", factory=tuple)
    force_schedule: tuple[tuple[float, float], ...] = _key(
        unit="[s, 1]", doc="[t, scale] breakpoints: multiplier of every held grasp torque (empty: 1)",
        kind="breakpoints", factory=tuple)
    posture: tuple[tuple[float, dict[str, float]], ...] = _key(
        unit="[s, {joint: rad}]", doc="posture keyframes of the PD-held joints (unlisted joints: q0)",
        kind="posture", factory=tuple)
    open: tuple[tuple[float, float], ...] = _key(unit="[s, s]", doc="[t_open, t_close] windows: let go, then "
                                                 "regrasp", kind="windows", factory=tuple)
    reflex: ReflexParams | None = _key(None, "", "emulated reactive grip (ReflexParams) for detector "
                                       "training; absent or empty: none", kind="reflex")


@dataclass(frozen=True)
class FixtureConfig:
    """``fixture:`` the bench clamp that holds the object while the grasp closes."""

    hold_force: float = _key(300.0, "N", "force cap of the fixture constraint", low=0.0)
    release_start: float = _key(0.3, "s", "release begins (the bench protocol starts)", low=0.0)
    release_end: float = _key(0.4, "s", "released (>= release_start)", low=0.0)
    rehold: tuple[tuple[float, float, float], ...] = _key(
        unit="[s, s, s]", doc="[hold_from, release_start, release_end] phases of a regrasp on the bench",
        kind="phases", factory=tuple)


@dataclass(frozen=True)
class BenchConfig:
    """``bench:`` the traction bench (a slide pulled by a motor)."""

    axis: tuple[float, float, float] = _key((0.0, 1.0, 0.0), "1", "traction direction (normalized; non-zero)",
                                            kind="axis")
    damping: float = _key(150.0, "N s/m", "slide drag (motor back-EMF and guide friction)", low=0.0)
    stroke: float = _key(0.05, "m", "slide travel before the end stop", low=0.0)
    end_stiffness: float = _key(5000.0, "N/m", "stiffness of the end stop", low=0.0)
    profile: tuple[tuple[float, float], ...] = _key(
        unit="[s, N]", doc="[t, F] traction breakpoints, linear in between (empty: no traction)",
        kind="breakpoints", factory=tuple)


@dataclass(frozen=True)
class ScenarioConfig:
    """A whole scenario (the YAML file minus its ``random`` section, resolved for a seed)."""

    name: str | None = _key(None, "", "scenario name (default: the file name)")
    description: str = _key("", "", "one line for listings")
    duration: float = _key(2.0, "s", "simulated time of a trial", above=0.0)
    time_step: float = _key(0.001, "s", "physics step", low=1e-5, high=0.01)
    gravity: tuple[float, float, float] = _key((0.0, 0.0, 0.0), "m/s^2", "gravity in the world (palm) frame",
                                               kind="vector")
    solver_iterations: int = _key(50, "", "PyBullet solver iterations per step", low=1)
    object: ObjectSpec = _key(kind="object", factory=ObjectSpec, doc="the grasped object (ObjectSpec)")
    hand: HandConfig = _key(kind="section", factory=HandConfig, doc="")
    grasp: GraspConfig = _key(kind="section", factory=GraspConfig, doc="")
    fixture: FixtureConfig = _key(kind="section", factory=FixtureConfig, doc="")
    bench: BenchConfig = _key(kind="section", factory=BenchConfig, doc="")
    pze: PzeParams = _key(kind="pze", factory=PzeParams, doc="PzE model parameters (PzeParams)")
    pzr: PzrParams = _key(kind="pzr", factory=PzrParams, doc="PzR model parameters (PzrParams)")

    @classmethod
    def from_dict(cls, data: Any, source: str = "<scenario>") -> ScenarioConfig:
        """Validate a resolved scenario tree (``random`` already drawn and removed).

        Raises
        ------
        ConfigError
            Naming the file, the key path and the value.
        """
        return _build(cls, data, "", _Ctx(source))


#: Top-level key of the randomized variables (see :func:`rsc_sim_bridge.scenarios.draw_random`).
RANDOM_KEY = "random"

#: Structured sections that hold another dataclass.
_SECTION_CLASSES: dict[str, type] = {
    "object": ObjectSpec, "pze": PzeParams, "pzr": PzrParams, "reflex": ReflexParams,
}


# ----------------------------------------------------------------------------- building


class _Ctx:
    def __init__(self, source: str) -> None:
        self.source = source

    def error(self, path: str, problem: str) -> ConfigError:
        return ConfigError(f"{self.source}: {path}: {problem}" if path else f"{self.source}: {problem}")


def _join(path: str, key: str) -> str:
    return f"{path}.{key}" if path else key


def _show(v: Any) -> str:
    text = repr(v)
    return text if len(text) <= 60 else text[:57] + "..."


def _type_name(v: Any) -> str:
    return "null" if v is None else type(v).__name__


def _check_keys(data: dict, known: list[str], path: str, ctx: _Ctx) -> None:
    for k in data:
        if not isinstance(k, str) or k not in known:
            where = f"in {path}" if path else "at the top level"
            names = sorted(known) if path else [*sorted(known), RANDOM_KEY]
            raise ConfigError(
                f"{ctx.source}: unknown key {_join(path, str(k))!r}{did_you_mean(str(k), names)}; "
                f"known keys {where}: {', '.join(names)}"
            )


def _unit(meta: dict) -> str:
    return f" [{meta['unit']}]" if meta.get("unit") else ""


def _number(v: Any, path: str, meta: dict, ctx: _Ctx) -> float:
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        hint = " (an expression starts with '=')" if isinstance(v, str) else ""
        raise ctx.error(path, f"expected a number{_unit(meta)}, got {_type_name(v)} {_show(v)}{hint}")
    x = float(v)
    if not math.isfinite(x):
        raise ctx.error(path, f"must be finite{_unit(meta)}, got {v!r}")
    low, high, above = meta.get("low"), meta.get("high"), meta.get("above")
    if low is not None and x < low:
        raise ctx.error(path, f"must be >= {low}{_unit(meta)}, got {v!r}")
    if above is not None and not x > above:
        raise ctx.error(path, f"must be > {above}{_unit(meta)}, got {v!r}")
    if high is not None and x > high:
        raise ctx.error(path, f"must be <= {high}{_unit(meta)}, got {v!r}")
    return x


def _integer(v: Any, path: str, meta: dict, ctx: _Ctx) -> int:
    if isinstance(v, float) and v.is_integer():
        v = int(v)
    if isinstance(v, bool) or not isinstance(v, int):
        raise ctx.error(path, f"expected an integer, got {_type_name(v)} {_show(v)}")
    _number(v, path, meta, ctx)
    return int(v)


def _string(v: Any, path: str, meta: dict, ctx: _Ctx) -> str:
    if not isinstance(v, str):
        raise ctx.error(path, f"expected a string, got {_type_name(v)} {_show(v)}")
    choices = meta.get("choices")
    if choices is not None and v not in choices:
        raise ctx.error(path, f"{v!r} is not one of {list(choices)}{did_you_mean(v, choices)}")
    return v


def _sequence(v: Any, path: str, ctx: _Ctx, what: str) -> list:
    if v is None:
        return []
    if not isinstance(v, (list, tuple)):
        raise ctx.error(path, f"expected a list of {what}, got {_type_name(v)} {_show(v)}")
    return list(v)


def _vector(v: Any, n: int, path: str, meta: dict, ctx: _Ctx) -> tuple[float, ...]:
    if not isinstance(v, (list, tuple)) or len(v) != n:
        raise ctx.error(path, f"expected a list of {n} numbers{_unit(meta)}, got {_show(v)}")
    return tuple(_number(x, f"{path}[{i}]", {}, ctx) for i, x in enumerate(v))


def _name_map(v: Any, names: tuple[str, ...], what: str, path: str, meta: dict, ctx: _Ctx) -> dict[str, float]:
    if v is None:
        return {}
    if not isinstance(v, dict):
        raise ctx.error(path, f"expected a mapping {{{what}: value}}, got {_type_name(v)} {_show(v)}")
    out: dict[str, float] = {}
    for k, x in v.items():
        if k not in names:
            raise ctx.error(path, f"unknown {what} {k!r}{did_you_mean(str(k), names)}; {what}s are {list(names)}")
        out[str(k)] = _number(x, f"{path}.{k}", {"unit": meta.get("unit"), "low": meta.get("low")}, ctx)
    return out


def _rows(v: Any, width: int, path: str, meta: dict, ctx: _Ctx, ordered: bool) -> tuple[tuple[float, ...], ...]:
    rows = []
    for i, r in enumerate(_sequence(v, path, ctx, f"[{', '.join(['x'] * width)}] rows")):
        rows.append(_vector(r, width, f"{path}[{i}]", {"unit": meta.get("unit")}, ctx))
    if ordered:
        times = [r[0] for r in rows]
        if any(b < a for a, b in itertools.pairwise(times)):
            raise ctx.error(path, f"breakpoint times must be non-decreasing, got {times}")
    return tuple(rows)


def _convert(hint: Any, meta: dict, v: Any, path: str, ctx: _Ctx) -> Any:
    kind = meta.get("kind")
    if kind == "section":
        return _build(hint, v, path, ctx)
    if kind in ("object", "pze", "pzr"):
        return _external(_SECTION_CLASSES[kind], v, path, ctx)
    if kind == "reflex":
        return None if not v else _external(ReflexParams, v, path, ctx)
    if kind == "joints":
        return _name_map(v, JOINT_NAMES, "joint", path, meta, ctx)
    if kind == "pads":
        return _name_map(v, PAD_NAMES, "pad", path, meta, ctx)
    if kind == "vector":
        return _vector(v, 3, path, meta, ctx)
    if kind == "axis":
        axis = _vector(v, 3, path, meta, ctx)
        if math.hypot(*axis) < 1e-9:
            raise ctx.error(path, f"must be a non-zero 3-vector, got {list(axis)}")
        return axis
    if kind == "breakpoints":
        return _rows(v, 2, path, meta, ctx, ordered=True)
    if kind == "windows":
        rows = _rows(v, 2, path, meta, ctx, ordered=False)
        for i, (a, b) in enumerate(rows):
            if b < a:
                raise ctx.error(f"{path}[{i}]", f"t_close {b} is before t_open {a}")
        return rows
    if kind == "phases":
        rows = _rows(v, 3, path, meta, ctx, ordered=False)
        for i, r in enumerate(rows):
            if not r[0] <= r[1] <= r[2]:
                raise ctx.error(f"{path}[{i}]", f"expected hold_from <= release_start <= release_end, got {list(r)}")
        return rows
    if kind == "posture":
        frames = []
        for i, fr in enumerate(_sequence(v, path, ctx, "[t, {joint: angle}] keyframes")):
            p = f"{path}[{i}]"
            if not isinstance(fr, (list, tuple)) or len(fr) != 2:
                raise ctx.error(p, f"expected [t, {{joint: angle}}], got {_show(fr)}")
            frames.append((_number(fr[0], f"{p}[0]", {"unit": "s"}, ctx),
                           _name_map(fr[1], JOINT_NAMES, "joint", f"{p}[1]", {"unit": "rad"}, ctx)))
        times = [t for t, _ in frames]
        if any(b < a for a, b in itertools.pairwise(times)):
            raise ctx.error(path, f"keyframe times must be non-decreasing, got {times}")
        return tuple(frames)
    if kind == "fingers":
        return tuple(_build(FingerConfig, g, f"{path}[{i}]", ctx)
                     for i, g in enumerate(_sequence(v, path, ctx, "finger mappings")))
    return _plain(hint, meta, v, path, ctx)


def _plain(hint: Any, meta: dict, v: Any, path: str, ctx: _Ctx) -> Any:
    """A value typed by its annotation alone: number, integer, string, bool, fixed tuple."""
    args = typing.get_args(hint)
    if type(None) in args:  # Optional[...]
        if v is None:
            return None
        hint = next(a for a in args if a is not type(None))
    if hint is float:
        return _number(v, path, meta, ctx)
    if hint is int:
        return _integer(v, path, meta, ctx)
    if hint is str:
        return _string(v, path, meta, ctx)
    if hint is bool:
        if not isinstance(v, bool):
            raise ctx.error(path, f"expected true or false, got {_show(v)}")
        return v
    if typing.get_origin(hint) is tuple and all(a is float for a in typing.get_args(hint)):
        return _vector(v, len(typing.get_args(hint)), path, meta, ctx)
    raise TypeError(f"scenario schema: no conversion for {path} ({hint!r})")  # a schema bug


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return typing.get_type_hints(cls)


def _build(cls: type, data: Any, path: str, ctx: _Ctx) -> Any:
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ctx.error(path, f"expected a mapping, got {_type_name(data)} {_show(data)}")
    flds = {f.name: f for f in fields(cls) if f.init}
    _check_keys(data, list(flds), path, ctx)
    hints = _hints(cls)
    kwargs = {}
    for name, f in flds.items():
        if name in data:
            kwargs[name] = _convert(hints[name], dict(f.metadata), data[name], _join(path, name), ctx)
        elif f.default is MISSING and f.default_factory is MISSING:
            raise ctx.error(path, f"missing key {name!r} (required: "
                                  f"{', '.join(n for n, g in flds.items() if _required(g))})")
    out = cls(**kwargs)
    if cls is FixtureConfig and out.release_end < out.release_start:
        raise ctx.error(_join(path, "release_end"),
                        f"must be >= release_start {out.release_start}, got {out.release_end}")
    return out


def _required(f: Field) -> bool:
    return f.default is MISSING and f.default_factory is MISSING


def _external(cls: type, data: Any, path: str, ctx: _Ctx) -> Any:
    """A parameter dataclass of the simulator (ObjectSpec, PzeParams, PzrParams,
    ReflexParams): keys and types checked here, ranges by the class's own checks."""
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise ctx.error(path, f"expected a mapping, got {_type_name(data)} {_show(data)}")
    flds = [f.name for f in fields(cls)]
    _check_keys(data, flds, path, ctx)
    hints = _hints(cls)
    units = field_units(cls)
    kw = {k: _plain(hints[k], {"unit": units.get(k, ("", ""))[0]}, v, _join(path, k), ctx) for k, v in data.items()}
    try:
        if cls is ObjectSpec:
            for k in ("spinning_friction", "rolling_friction"):
                if kw.get(k, 0.0) < 0:
                    raise ValueError(f"object.{k} must be >= 0, got {kw[k]!r}")
            obj = ObjectSpec(**kw)
            obj.validate()
            return obj
        return cls.from_dict(kw)
    except ValueError as exc:
        msg = str(exc)
        raise ConfigError(f"{ctx.source}: {msg}" if msg.startswith(path) else f"{ctx.source}: {path}: {msg}") from exc


# ----------------------------------------------------------------------------- documentation

#: ReflexParams explains its fields in its docstring; a line each here.
_REFLEX_DOC = {
    "delay": ("s", "reaction delay after the true slip flag rises"),
    "rate": ("1/s", "growth of the held grasp torques while it is up (multiplier per second)"),
    "limit": ("1", "growth cap: torques at most x (1 + limit)"),
    "hold": ("s", "hold after the flag falls"),
    "decay": ("1/s", "decay after the hold"),
    "false_rate": ("1/s", "spontaneous triggers (a detector's false alarms)"),
    "false_duration": ("s", "[low, high] uniform duration of a spontaneous trigger"),
}

#: ObjectSpec documents its fields in its docstring; their units here.
_OBJECT_DOC = {
    "shape": ("", "'cylinder' or 'box'"),
    "radius": ("m", "cylinder radius (> 0)"),
    "length": ("m", "cylinder length (> 0)"),
    "size": ("m", "box edges [x, y, z] (> 0)"),
    "mass": ("kg", "mass (> 0)"),
    "friction": ("1", "Coulomb coefficient pad-object (>= 0)"),
    "position": ("m", "initial centre in the world (palm) frame"),
    "axis": ("", "cylinder axis (box z) in the world frame: 'x', 'y' or 'z'"),
    "spinning_friction": ("m", "PyBullet spinning friction (>= 0)"),
    "rolling_friction": ("m", "PyBullet rolling friction (>= 0)"),
}

_COMMENT = re.compile(r"^\s+(\w+)\s*:[^=]+=[^#]*#\s*(?:\[([^\]]*)\])?\s*(.*)$")


def field_units(cls: type) -> dict[str, tuple[str, str]]:
    """``{field: (unit, comment)}`` from the ``# [unit] comment`` after each field of a
    parameter dataclass (PzeParams etc. document their units that way)."""
    import inspect

    out: dict[str, tuple[str, str]] = {}
    try:
        src = inspect.getsource(cls)
    except (OSError, TypeError):
        return out
    for line in src.splitlines():
        m = _COMMENT.match(line)
        if m:
            out[m.group(1)] = ((m.group(2) or "").strip(), m.group(3).strip())
    out.update(_OBJECT_DOC if cls is ObjectSpec else _REFLEX_DOC if cls is ReflexParams else {})
    return out


def _default_text(f: Field) -> str:
    if f.default is not MISSING:
        d = f.default
        return "-" if d is None else (repr(d) if isinstance(d, str) else str(list(d) if isinstance(d, tuple) else d))
    if f.default_factory is not MISSING:
        d = f.default_factory()
        if is_dataclass(d):
            return ""
        return "[]" if isinstance(d, (tuple, list)) else "{}"
    return "required"


def schema_rows() -> Iterator[tuple[str, str, str, str]]:
    """``(key path, unit, default, meaning)`` for every scenario key (README table)."""

    def walk(cls: type, path: str) -> Iterator[tuple[str, str, str, str]]:
        units = field_units(cls)
        for f in fields(cls):
            meta = dict(f.metadata)
            p = _join(path, f.name)
            kind = meta.get("kind")
            if kind == "section":
                yield from walk(typing.get_type_hints(cls)[f.name], p)
                continue
            if kind in ("object", "pze", "pzr", "reflex"):
                yield from walk(_SECTION_CLASSES[kind], p)
                continue
            unit, doc = meta.get("unit", ""), meta.get("doc", "")
            if not meta and f.name in units:
                unit, doc = units[f.name]
            rule = []
            if meta.get("low") is not None:
                rule.append(f">= {meta['low']}")
            if meta.get("above") is not None:
                rule.append(f"> {meta['above']}")
            if meta.get("high") is not None:
                rule.append(f"<= {meta['high']}")
            if rule:
                doc = f"{doc} ({', '.join(rule)})" if doc else ", ".join(rule)
            yield p, unit, _default_text(f), doc
            if kind == "fingers":
                yield from walk(FingerConfig, f"{p}[]")

    yield from walk(ScenarioConfig, "")


def schema_markdown() -> str:
    """The scenario schema as a markdown table (``python -m rsc_sim_bridge.scenario_config``)."""
    lines = ["| key | unit | default | meaning |", "|---|---|---|---|"]
    for p, unit, default, doc in schema_rows():
        lines.append(f"| `{p}` | {unit} | {default} | {doc} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(schema_markdown())
