"""Typed, validated ROS parameters.

Every node declares its parameters from a table of :class:`ParamSpec`. Each parameter
gets a ``ParameterDescriptor`` (description with units, a numeric range, read-only where
it fits), and a set-parameters callback registered *before* declaration validates the
type, the range and the allowed choices, so command-line overrides and runtime changes
are refused with a reason that names the parameter.
"""

from __future__ import annotations

import math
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
    """

    name: str
    default: Any
    description: str
    low: float | None = None
    high: float | None = None
    choices: Sequence[str] | None = None
    read_only: bool = False
    list_type: type | None = None

    @property
    def ros_type(self) -> int:
        if isinstance(self.default, (list, tuple)):
            elem = self.list_type or (type(self.default[0]) if self.default else float)
            return {
                bool: ParameterType.PARAMETER_BOOL_ARRAY,
                int: ParameterType.PARAMETER_INTEGER_ARRAY,
                float: ParameterType.PARAMETER_DOUBLE_ARRAY,
                str: ParameterType.PARAMETER_STRING_ARRAY,
            }[elem]
        return _TYPES[type(self.default)]

    def descriptor(self) -> ParameterDescriptor:
        text = self.description
        if self.choices:
            text += f" One of: {', '.join(self.choices)}."
        # Types are enforced by the validation callback, which names the parameter in
        # its reason (rclpy's own type check does not), hence dynamic_typing.
        desc = ParameterDescriptor(
            name=self.name, type=self.ros_type, description=text, read_only=self.read_only, dynamic_typing=True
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
        """Return why ``value`` is not acceptable, or None."""
        expected = self.ros_type
        scalar_type = {v: k for k, v in _TYPES.items()}.get(expected)
        if scalar_type is float and isinstance(value, int) and not isinstance(value, bool):
            value = float(value)
        if scalar_type is not None:
            if type(value) is not scalar_type:
                return (
                    f"parameter '{self.name}' must be of type {scalar_type.__name__}, "
                    f"got {type(value).__name__} {value!r}"
                )
            values: Iterable[Any] = [value]
        else:
            if not isinstance(value, (list, tuple)) and not hasattr(value, "__len__"):
                return f"parameter '{self.name}' must be an array, got {value!r}"
            values = list(value)
        for v in values:
            if isinstance(v, float) and not math.isfinite(v):
                return f"parameter '{self.name}' must be finite, got {v!r}"
            if self.low is not None and isinstance(v, (int, float)) and not isinstance(v, bool) and v < self.low:
                return f"parameter '{self.name}' = {v!r} is below its minimum {self.low!r}"
            if self.high is not None and isinstance(v, (int, float)) and not isinstance(v, bool) and v > self.high:
                return f"parameter '{self.name}' = {v!r} is above its maximum {self.high!r}"
            if self.choices is not None and v not in self.choices:
                return f"parameter '{self.name}' = {v!r} is not one of {list(self.choices)}"
        return None


class ParameterRefused(ValueError):
    """A parameter override given at start-up was refused."""


def declare_parameters(
    node: Node,
    specs: Sequence[ParamSpec],
    on_change: Callable[[dict[str, Any]], str | None] | None = None,
) -> dict[str, Any]:
    """Declare ``specs`` on ``node`` with validation; return the values in force.

    ``on_change`` is called with the accepted new values of a runtime change; it may
    return a reason to refuse them (e.g. a cross-parameter check).

    Raises
    ------
    ParameterRefused
        When a start-up override (``-p`` or a params file) is invalid.
    """
    by_name = {s.name: s for s in specs}
    declaring = True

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

    node.add_on_set_parameters_callback(validate)
    values: dict[str, Any] = {}
    for spec in specs:
        try:
            param = node.declare_parameter(spec.name, spec.default, spec.descriptor())
        except (ParameterException, TypeError, ValueError) as exc:
            # The validation callback above runs during declaration too, so an invalid
            # override surfaces here with its reason.
            raise ParameterRefused(f"parameter '{spec.name}': {exc}") from exc
        values[spec.name] = param.value
    declaring = False
    return values
