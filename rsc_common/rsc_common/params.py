"""Typed, validated ROS parameters.

Every node declares its parameters from a table of :class:`ParamSpec`. Each parameter
gets a ``ParameterDescriptor`` (description with units, a numeric range, read-only where
it fits), and a set-parameters callback registered *before* declaration validates the
type, the range and the allowed choices, so command-line overrides and runtime changes
are refused with a reason that names the parameter.

Types are strict, and declared so (``dynamic_typing=False``: ``ros2 param describe`` and
the describe_parameters service report the type and static typing): a parameter keeps its
declared type for the node's lifetime. An integer given for a double parameter
(``-p alpha_rate:=150``, ``ros2 param set ... 150``) is stored as the double 150.0 (integer
arrays for double arrays likewise, an empty array of any type as an empty array of the
parameter's type); any other type is refused: at start-up with a reason that names the
parameter (``parameter 'rate' must be of type float, got str 'fast'``), at run time by
rclpy's own type check, whose reason names the types (``Wrong parameter type, expected
'Type.DOUBLE' got 'Type.STRING'``; the node logs the parameter's name too). A start-up override that names no declared parameter (a typo in ``-p``, a params
file or a graph's ``--set``) is refused with the closest declared name; ``qos_overrides.*``
and the parameters rclpy declares itself (``use_sim_time``, ...) are legitimate.
"""

from __future__ import annotations

import array
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    ParameterType,
    SetParametersResult,
)
from rclpy.exceptions import ParameterException
from rclpy.node import Node
from rclpy.parameter import Parameter

from rsc_common.config import check_value, default_of, kind_of, settings_of
from rsc_common.errors import ConfigError, did_you_mean

_TYPES: dict[type, int] = {
    bool: ParameterType.PARAMETER_BOOL,
    int: ParameterType.PARAMETER_INTEGER,
    float: ParameterType.PARAMETER_DOUBLE,
    str: ParameterType.PARAMETER_STRING,
}


@dataclass(frozen=True)
class ParamSpec:
    """One node parameter.

    Parameters
    ----------
    name : str
        Parameter name.
    default : bool | int | float | str | list
        Default value; its type is the parameter's type (lists: element type of the
        first element, or ``list_type`` when the default is empty).
    description : str
        What it is, with the unit in brackets.
    low, high : float, optional
        Inclusive numeric range (for int, float and their arrays).
    choices : sequence of str, optional
        Allowed values of a string parameter.
    read_only : bool
        Cannot be changed after start.
    list_type : type, optional
        Element type of an array parameter with an empty default.
    size : int, optional
        Fixed length of an array parameter.
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    choices: Sequence[str] | None = None
    read_only: bool = False
    list_type: type | None = None
    size: int | None = None

    @property
    def ros_type(self) -> int:
        elem, is_array = kind_of(self.default, self.list_type)
        if is_array:
            return {
                bool: ParameterType.PARAMETER_BOOL_ARRAY,
                int: ParameterType.PARAMETER_INTEGER_ARRAY,
                float: ParameterType.PARAMETER_DOUBLE_ARRAY,
                str: ParameterType.PARAMETER_STRING_ARRAY,
            }[elem]
        return _TYPES[elem]

    def descriptor(self) -> ParameterDescriptor:
        text = self.description
        if self.choices:
            text += f" One of: {', '.join(self.choices)}."
        # Static typing, as the type is strict: rclpy 7.1's set path runs the pre-set
        # callbacks first (declare_parameters' coercion turns an integer for a double into
        # a double there), then its own type check against this descriptor (a wrong type
        # is refused with "Wrong parameter type, expected ... got ..."), then the
        # validation callback (range, choices, finiteness).
        desc = ParameterDescriptor(
            name=self.name, type=self.ros_type, description=text, read_only=self.read_only, dynamic_typing=False
        )
        if self.low is not None and self.high is not None:
            if self.ros_type in (ParameterType.PARAMETER_INTEGER,):
                desc.integer_range = [IntegerRange(from_value=int(self.low), to_value=int(self.high), step=0)]
            elif self.ros_type in (ParameterType.PARAMETER_DOUBLE,):
                desc.floating_point_range = [
                    FloatingPointRange(from_value=float(self.low), to_value=float(self.high), step=0.0)
                ]
        return desc

    def check(self, value: Any) -> str | None:
        """Return why ``value`` is not acceptable, or None (:func:`rsc_common.config.check_value`)."""
        kind, is_array = kind_of(self.default, self.list_type)
        return check_value(self.name, value, kind, is_array, self.low, self.high, self.choices, self.size)

    def coerce(self, value: Any) -> Any:
        """``value`` in this parameter's type where that is lossless (int -> float for
        double and double-array parameters, an empty array of any type -> a new empty
        list for an array parameter); anything else unchanged (``check`` judges it)."""
        if self.ros_type == ParameterType.PARAMETER_DOUBLE and _is_int(value):
            return float(value)
        if self.ros_type in _ARRAY_TYPES and isinstance(value, (list, tuple, array.array)):
            items = list(value)
            if not items:
                return []
            if self.ros_type == ParameterType.PARAMETER_DOUBLE_ARRAY and all(_is_int(v) for v in items):
                return [float(v) for v in items]
        return value


_ARRAY_TYPES = (
    ParameterType.PARAMETER_BOOL_ARRAY,
    ParameterType.PARAMETER_INTEGER_ARRAY,
    ParameterType.PARAMETER_DOUBLE_ARRAY,
    ParameterType.PARAMETER_STRING_ARRAY,
)


def _is_int(value: Any) -> bool:
    return isinstance(value, int) and not isinstance(value, bool)


#: Parameters a node may be given without declaring them in its specs: QoS overrides
#: (declared by rclpy when the publisher or subscription is created, see
#: ``QoSOverridingOptions``).
LEGITIMATE_PREFIXES = ("qos_overrides.",)


class ParameterRefused(ConfigError):
    """A parameter override given at start-up was refused (unknown name or bad value)."""


def _overrides(node: Node) -> dict[str, Parameter] | None:
    """The start-up overrides rclpy gave ``node`` (``-p``, params files, the constructor's
    ``parameter_overrides``); rclpy keeps them in ``Node._parameter_overrides`` (no public
    accessor in Jazzy). None if this rclpy has no such attribute."""
    overrides = getattr(node, "_parameter_overrides", None)
    return overrides if isinstance(overrides, dict) else None


def unknown_overrides(node: Node) -> list[str]:
    """Names of start-up overrides that name no parameter ``node`` has declared."""
    overrides = _overrides(node) or {}
    return sorted(
        n for n in overrides if not node.has_parameter(n) and not n.startswith(LEGITIMATE_PREFIXES)
    )


def refuse_unknown_overrides(node: Node, known: Iterable[str] = ()) -> None:
    """Raise :class:`ParameterRefused` if a start-up override names no declared parameter.

    Call it once every parameter is declared (:func:`declare_parameters` does, unless
    told not to). ``known``: names to suggest from (default: every declared parameter).
    """
    bad = unknown_overrides(node)
    if not bad:
        return
    names = list(known) or list(node._parameters)  # declared names, for the suggestion
    parts = [f"unknown parameter {n!r}{did_you_mean(n, names)}" for n in bad]
    raise ParameterRefused(f"{node.get_fully_qualified_name()}: {'; '.join(parts)}")


def declare_parameters(
    node: Node,
    specs: Sequence[ParamSpec],
    on_change: Callable[[dict[str, Any]], str | None] | None = None,
    refuse_unknown: bool = True,
) -> dict[str, Any]:
    """Declare ``specs`` on ``node`` with validation; return the values in force.

    ``on_change`` is called with the accepted new values of a runtime change; it may
    return a reason to refuse them (e.g. a cross-parameter check).

    ``refuse_unknown``: after declaring, refuse start-up overrides that name no declared
    parameter (see :func:`refuse_unknown_overrides`). A node that declares more
    parameters afterwards passes False and calls that function itself at the end.

    Raises
    ------
    ParameterRefused
        When a start-up override (``-p``, a params file) is invalid or unknown.
    """
    by_name = {s.name: s for s in specs}
    declaring = True

    def coerce(params: list[Parameter]) -> list[Parameter]:
        # Pre-set callback (runtime changes, e.g. the set_parameters service; rclpy runs it
        # before its type check): an integer for a double parameter becomes a double, so
        # the stored type never changes. A type still wrong after it is refused by rclpy's
        # check, whose reason names no parameter: log the name here.
        out = []
        for p in params:
            spec = by_name.get(p.name)
            if spec is not None and p.type_ != Parameter.Type.NOT_SET:
                value = spec.coerce(p.value)
                if value is not p.value:
                    p = Parameter(p.name, Parameter.Type(spec.ros_type), value)
                if p.type_.value != spec.ros_type:
                    node.get_logger().warning(
                        f"refused: parameter '{p.name}' is of type {Parameter.Type(spec.ros_type).name}, "
                        f"got {p.type_.name} {p.value!r}"
                    )
            out.append(p)
        return out

    def validate(params: list[Parameter]) -> SetParametersResult:
        changes: dict[str, Any] = {}
        for p in params:
            spec = by_name.get(p.name)
            if spec is None:
                continue
            if spec.read_only and not declaring:
                return SetParametersResult(successful=False, reason=f"parameter '{p.name}' is read-only")
            if p.type_ == Parameter.Type.NOT_SET:
                return SetParametersResult(successful=False, reason=f"parameter '{p.name}' cannot be unset")
            why = spec.check(p.value)
            if why is not None:
                return SetParametersResult(successful=False, reason=why)
            changes[p.name] = p.value
        if changes and on_change is not None and not declaring:
            why = on_change(changes)
            if why:
                return SetParametersResult(successful=False, reason=why)
        return SetParametersResult(successful=True)

    node.add_pre_set_parameters_callback(coerce)
    node.add_on_set_parameters_callback(validate)
    overrides = _overrides(node)
    values: dict[str, Any] = {}
    for spec in specs:
        try:
            if overrides is not None and spec.name in overrides:
                # rclpy's declaration path runs no pre-set callback: coerce the override
                # here and declare with it (the validation callback still runs on it).
                given = overrides[spec.name]
                if given.type_ == Parameter.Type.NOT_SET:
                    raise ParameterRefused(f"parameter '{spec.name}' cannot be unset")
                value = spec.coerce(given.value)
                why = spec.check(value)
                if why is not None:
                    raise ParameterRefused(why)
                desc = spec.descriptor()
                param = node.declare_parameter(spec.name, value, desc, ignore_override=True)
            else:
                desc = spec.descriptor()
                param = node.declare_parameter(spec.name, spec.default, desc)
            # A statically typed declaration takes its type from the value, and rclpy
            # reads an empty list as a byte array: give the stored descriptor (which
            # describe_parameter returns) the parameter's own type back, so that a later
            # non-empty value of that type is accepted and describe_parameters tells the
            # truth. (The stored empty value itself stays typed BYTE_ARRAY until set.)
            node.describe_parameter(spec.name).type = spec.ros_type
        except ParameterRefused:
            raise
        except (ParameterException, TypeError, ValueError) as exc:
            # The validation callback above runs during declaration too, so an invalid
            # value surfaces here with its reason.
            raise ParameterRefused(f"parameter '{spec.name}': {exc}") from exc
        values[spec.name] = param.value
    declaring = False
    if refuse_unknown:
        refuse_unknown_overrides(node, [s.name for s in specs])
    return values


def specs_of(cls: Any, only: Iterable[str] | None = None, exclude: Iterable[str] = ()) -> tuple[ParamSpec, ...]:
    """The parameter table of a configuration dataclass: one :class:`ParamSpec` per field
    with a :class:`rsc_common.config.Setting` (name, default, description with unit,
    bounds, choices, size, read-only). ``only`` / ``exclude``: field names."""
    keep = None if only is None else set(only)
    out = []
    for f, s in settings_of(cls):
        if (keep is not None and f.name not in keep) or f.name in exclude:
            continue
        default = default_of(f)
        kind, is_array = kind_of(default, s.element_type)
        out.append(ParamSpec(s.param or f.name, list(default) if is_array else default, s.text(), low=s.low, high=s.high,
                             choices=s.choices, read_only=s.read_only, list_type=kind if is_array else None, size=s.size))
    return tuple(out)


def config_from(cls: type, values: dict[str, Any], **extra: Any) -> Any:
    """An instance of configuration dataclass ``cls`` from parameter values (by parameter
    name; fields without a value keep their default). Raises what the core raises."""
    kwargs = {}
    for f, s in settings_of(cls):
        name = s.param or f.name
        if name in values:
            v = values[name]
            kwargs[f.name] = tuple(v) if isinstance(default_of(f), tuple) else list(v) if isinstance(default_of(f), list) else v
    return cls(**kwargs, **extra)
