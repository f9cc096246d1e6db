"""Typed configuration, one source per setting (ROS-free).

A core's configuration dataclass declares each setting once, with its default, unit,
range, choices and (for arrays) fixed size, as field metadata::

    @dataclass
    class IntensityParams:
        rate: float = setting(200.0, "Growth rate of the force intensity while slipping", unit="N/s",
                              low=0.0, high=10000.0, param="alpha_rate")

        def __post_init__(self) -> None:
            validate(self)            # the same ranges the node's parameters are declared with

The node's ROS parameters are generated from it (``rsc_common.params.specs_of``: name,
default, descriptor with unit and range, read-only), its set-parameters callback checks a
value with :func:`check_value` (the same function :func:`validate` uses), and the core is
built from the parameter values with ``rsc_common.params.config_from``. So a default, a unit
or a bound is written in one place, and a value the node accepts is a value the core
accepts. Array settings are checked per element (``low``/``high``, like
generate_parameter_library's ``element_bounds<>``) and by length (``size``, its
``fixed_size<>``).
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from collections.abc import Sequence
from typing import Any

#: Key of a field's :class:`Setting` in ``dataclasses.Field.metadata``.
SETTING = "rsc.setting"


@dataclasses.dataclass(frozen=True)
class Setting:
    """What a configuration field is: description, unit, bounds, choices.

    ``param``: the ROS parameter name when it is not the field's name. ``size``: fixed
    length of an array setting. ``read_only``: the node cannot change it after start.
    ``element_type``: element type of an array setting (default: from the default value).
    """

    description: str
    unit: str = ""
    low: float | None = None
    high: float | None = None
    choices: tuple[str, ...] | None = None
    size: int | None = None
    read_only: bool = False
    param: str | None = None
    element_type: type | None = None

    def text(self) -> str:
        """The description with its unit, as a parameter descriptor shows it."""
        unit = f" [{self.unit}]" if self.unit else ""
        return f"{self.description}{unit}."


def setting(default: Any, description: str, **kwargs: Any) -> Any:
    """A dataclass field with a default and its :class:`Setting` (see the module doc)."""
    if "choices" in kwargs and kwargs["choices"] is not None:
        kwargs["choices"] = tuple(kwargs["choices"])
    meta = {SETTING: Setting(description, **kwargs)}
    if isinstance(default, (list, dict, set)):
        return dataclasses.field(default_factory=lambda d=default: type(d)(d), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


def settings_of(cls: Any) -> list[tuple[dataclasses.Field, Setting]]:
    """The fields of a dataclass (or instance) that carry a :class:`Setting`, in order."""
    return [(f, f.metadata[SETTING]) for f in dataclasses.fields(cls) if SETTING in f.metadata]


def default_of(f: dataclasses.Field) -> Any:
    if f.default is not dataclasses.MISSING:
        return f.default
    if f.default_factory is not dataclasses.MISSING:
        return f.default_factory()
    raise TypeError(f"setting {f.name!r} has no default")


def kind_of(default: Any, element_type: type | None = None) -> tuple[type, bool]:
    """(scalar type, is_array) of a setting, from its default value."""
    if isinstance(default, (list, tuple)):
        elem = element_type or (type(default[0]) if len(default) else float)
        return elem, True
    return type(default), False


def check_value(
    name: str,
    value: Any,
    kind: type,
    is_array: bool = False,
    low: float | None = None,
    high: float | None = None,
    choices: Sequence[str] | None = None,
    size: int | None = None,
) -> str | None:
    """Why ``value`` is not acceptable for setting ``name``, or None.

    Types are strict, except that an integer is a valid float (numpy scalars are numbers). Every number must be
    finite and within [low, high]; a string must be one of ``choices``; an array must
    have ``size`` elements when given.
    """
    if is_array:
        if isinstance(value, (str, bytes)) or not hasattr(value, "__len__"):
            return f"parameter '{name}' must be an array, got {value!r}"
        values = list(value)
        if size is not None and len(values) != size:
            return f"parameter '{name}' must have {size} elements, got {len(values)}"
    else:
        values = [value]
    for v in values:
        if kind is float:
            ok = isinstance(v, numbers.Real) and not isinstance(v, bool)
        elif kind is int:
            ok = isinstance(v, numbers.Integral) and not isinstance(v, bool)
        else:
            ok = type(v) is kind
        if not ok:
            what = f"an array of {kind.__name__}" if is_array else f"of type {kind.__name__}"
            return f"parameter '{name}' must be {what}, got {type(v).__name__} {v!r}"
        if kind is float and not math.isfinite(v):
            return f"parameter '{name}' must be finite, got {v!r}"
        number = isinstance(v, (int, float)) and not isinstance(v, bool)
        if low is not None and number and v < low:
            return f"parameter '{name}' = {v!r} is below its minimum {low!r}"
        if high is not None and number and v > high:
            return f"parameter '{name}' = {v!r} is above its maximum {high!r}"
        if choices is not None and v not in choices:
            return f"parameter '{name}' = {v!r} is not one of {list(choices)}"
    return None


def check_setting(f: dataclasses.Field, s: Setting, value: Any) -> str | None:
    """:func:`check_value` of one field of a configuration dataclass."""
    kind, is_array = kind_of(default_of(f), s.element_type)
    return check_value(s.param or f.name, value, kind, is_array, s.low, s.high, s.choices, s.size)


def validate(obj: Any) -> None:
    """Raise ValueError naming the first setting of ``obj`` out of its declared type or range."""
    for f, s in settings_of(obj):
        why = check_setting(f, s, getattr(obj, f.name))
        if why is not None:
            raise ValueError(why)
