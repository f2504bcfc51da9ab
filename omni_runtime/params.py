"""Typed ROS parameters: declared with description and range, validated on load and at run time.

Every node lists its parameters as :class:`Param` specs. :func:`declare_params` declares them with a
``ParameterDescriptor`` (so ``ros2 param describe`` shows description and range), applies the
overrides from the command line or a ``ros__parameters`` YAML file, and refuses a bad value with
:class:`ParameterError`, whose message names the node, the parameter, the value and what is allowed.
A bad value set at run time is refused the same way through the set-parameters service.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

__all__ = ["Param", "ParameterError", "check_value", "declare_params", "section_params",
           "section_values"]

Value = bool | int | float | str | list[float] | list[int] | list[str] | list[bool]


class ParameterError(ValueError):
    """A parameter value that a node refuses; the message says what is accepted."""


@dataclass(frozen=True)
class Param:
    """One node parameter: name, default (which fixes its type), description and limits."""

    name: str
    default: Value
    description: str
    min: float | None = None
    max: float | None = None
    choices: tuple[str, ...] | None = None
    read_only: bool = False

    def allowed(self) -> str:
        """What values are accepted, in words."""
        kind = type(self.default).__name__
        if isinstance(self.default, list):
            inner = type(self.default[0]).__name__ if self.default else "value"
            kind = f"list of {inner}"
        if self.choices:
            return f"one of {', '.join(self.choices)}"
        if self.min is not None or self.max is not None:
            lo = "-inf" if self.min is None else f"{self.min:g}"
            hi = "inf" if self.max is None else f"{self.max:g}"
            return f"a finite {kind} in [{lo}, {hi}]"
        if isinstance(self.default, float):
            return "a finite float"
        return f"a {kind}"

    def descriptor(self) -> ParameterDescriptor:
        desc = ParameterDescriptor(
            description=self.description,
            read_only=self.read_only,
            additional_constraints=f"allowed: {self.allowed()}",
        )
        if self.min is not None and self.max is not None:
            if isinstance(self.default, bool):
                pass
            elif isinstance(self.default, int):
                desc.integer_range = [IntegerRange(
                    from_value=int(self.min), to_value=int(self.max), step=0)]
            elif isinstance(self.default, float):
                desc.floating_point_range = [FloatingPointRange(
                    from_value=float(self.min), to_value=float(self.max), step=0.0)]
        return desc


def _scalar_ok(spec: Param, value: Any) -> bool:
    if isinstance(value, float) and not math.isfinite(value):
        return False
    if spec.choices is not None and value not in spec.choices:
        return False
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        if spec.min is not None and value < spec.min:
            return False
        if spec.max is not None and value > spec.max:
            return False
    return True


def _same_type(spec: Param, value: Any) -> bool:
    want = type(spec.default)
    if want is float:
        return isinstance(value, float)
    if want is list:
        if not isinstance(value, (list, tuple)):
            return False
        default = spec.default
        assert isinstance(default, list)
        if not default:
            return True
        inner = type(default[0])
        return all(type(v) is inner or (inner is float and type(v) is int) for v in value)
    return type(value) is want


def check_value(spec: Param, value: Any) -> str | None:
    """None when ``value`` is acceptable for ``spec``, else the reason in words."""
    if not _same_type(spec, value):
        return (f"parameter '{spec.name}': value {value!r} has type {type(value).__name__}; "
                f"allowed: {spec.allowed()}")
    values: Sequence[Any] = value if isinstance(value, (list, tuple)) else [value]
    bad = [v for v in values if not _scalar_ok(spec, v)]
    if bad:
        return f"parameter '{spec.name}': value {value!r} is not allowed; allowed: {spec.allowed()}"
    return None


def _coerce(spec: Param, value: Any) -> Any:
    """YAML writes 1 for 1.0: accept an integer where a float is declared."""
    if isinstance(spec.default, float) and isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    floats = isinstance(spec.default, list) and spec.default and isinstance(spec.default[0], float)
    if floats and isinstance(value, (list, tuple)):
        return [float(v) if isinstance(v, int) and not isinstance(v, bool) else v for v in value]
    return value


def declare_params(
    node: Node,
    specs: Iterable[Param],
    on_change: Callable[[list[str]], None] | None = None,
) -> dict[str, Any]:
    """Declare ``specs`` on ``node``; return their values. Raises :class:`ParameterError`.

    The returned dict follows accepted run-time changes; ``on_change`` is then called with the
    names that changed.
    """
    by_name = {s.name: s for s in specs}
    overrides: Mapping[str, Parameter] = node._parameter_overrides
    values: dict[str, Any] = {}
    for spec in by_name.values():
        value = spec.default
        if spec.name in overrides:
            value = _coerce(spec, overrides[spec.name].value)
        reason = check_value(spec, value)
        if reason is not None:
            raise ParameterError(f"{node.get_fully_qualified_name()}: {reason}")
        node.declare_parameter(spec.name, value, spec.descriptor(), ignore_override=True)
        values[spec.name] = value

    def validate(params: list[Parameter]) -> SetParametersResult:
        for p in params:
            spec = by_name.get(p.name)
            if spec is None:
                continue
            reason = check_value(spec, _coerce(spec, p.value))
            if reason is not None:
                node.get_logger().warning(f"refused: {reason}")
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def coerce(params: list[Parameter]) -> list[Parameter]:
        out = []
        for p in params:
            spec = by_name.get(p.name)
            if spec is not None and p.value is not None:
                p = Parameter(p.name, value=_coerce(spec, p.value))
            out.append(p)
        return out

    def remember(params: list[Parameter]) -> None:
        changed = [p.name for p in params if p.name in by_name]
        for p in params:
            if p.name in by_name:
                values[p.name] = p.value
        if changed and on_change is not None:
            on_change(changed)

    node.add_pre_set_parameters_callback(coerce)
    node.add_on_set_parameters_callback(validate)
    node.add_post_set_parameters_callback(remember)
    return values


def section_params(prefix: str, defaults: Any,
                   limits: Mapping[str, tuple[float, float, str]]) -> tuple[Param, ...]:
    """``<prefix>.<field>`` parameters for the fields of a parameter dataclass named in
    ``limits`` (field -> (min, max, description)), defaulting to ``defaults``' values."""
    return tuple(Param(f"{prefix}.{name}", float(getattr(defaults, name)), text, min=lo, max=hi)
                 for name, (lo, hi, text) in limits.items())


def section_values(prefix: str, params: Mapping[str, Any]) -> dict[str, Any]:
    """The ``<prefix>.*`` values of a node's parameters, without the prefix (for the
    dataclass's constructor or ``from_mapping``)."""
    head = f"{prefix}."
    return {k.removeprefix(head): v for k, v in params.items() if k.startswith(head)}
