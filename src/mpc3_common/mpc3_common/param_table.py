"""A node's parameter table: one ParamSpec per parameter (type from its default, range, choices, unit, whether it
may change while running), the ParameterDescriptor declared for it, and the check of a value against it.

Shared by the three nodes, so every node words a refused value the same way ("... is not in [0, 360) deg"). Pure
apart from the rcl_interfaces message types; `declare` imports rclpy when it is called.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, ParameterType


@dataclass(frozen=True)
class ParamSpec:
    name: str
    default: object
    description: str
    low: float | None = None        # inclusive
    high: float | None = None       # inclusive unless high_open
    high_open: bool = False
    choices: tuple[str, ...] = ()
    dynamic: bool = False           # may change while running
    unit: str = ""
    may_be_empty: bool = False      # strings: "" allowed

    @property
    def type(self) -> int:
        if isinstance(self.default, bool):
            return ParameterType.PARAMETER_BOOL
        if isinstance(self.default, int):
            return ParameterType.PARAMETER_INTEGER
        if isinstance(self.default, float):
            return ParameterType.PARAMETER_DOUBLE
        return ParameterType.PARAMETER_STRING

    def allowed(self) -> str:
        """The allowed values in words, for error messages."""
        if self.choices:
            return "one of " + ", ".join(self.choices)
        if self.low is not None and self.high is not None:
            close = ")" if self.high_open else "]"
            return f"[{self.low:g}, {self.high:g}{close}" + (f" {self.unit}" if self.unit else "")
        if self.type == ParameterType.PARAMETER_STRING:
            return "a string" if self.may_be_empty else "a non-empty string"
        return "true or false"

    def check(self, value: object) -> str | None:
        """None when `value` is allowed, else the reason (naming the allowed range)."""
        if self.choices:
            return None if value in self.choices else f"{value!r} is not {self.allowed()}"
        if self.type == ParameterType.PARAMETER_STRING:
            ok = isinstance(value, str) and (self.may_be_empty or value.strip())
            return None if ok else f"{value!r} is not {self.allowed()}"
        if self.type == ParameterType.PARAMETER_BOOL:
            return None if isinstance(value, bool) else f"{value!r} is not {self.allowed()}"
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            return f"{value!r} is not a number in {self.allowed()}"
        if self.type == ParameterType.PARAMETER_INTEGER and not isinstance(value, int):
            return f"{value!r} is not an integer in {self.allowed()}"
        v = float(value)
        if not math.isfinite(v):
            return f"{value!r} is not finite"
        if self.low is not None and v < self.low:
            return f"{value!r} is not in {self.allowed()}"
        if self.high is not None and (v > self.high or (self.high_open and v >= self.high)):
            return f"{value!r} is not in {self.allowed()}"
        return None

    def descriptor(self) -> ParameterDescriptor:
        text = self.description if not self.choices else f"{self.description} Allowed: {', '.join(self.choices)}."
        d = ParameterDescriptor(name=self.name, type=self.type, description=text, read_only=False)
        # a double also takes an integer: `-p orientation_deg:=45` (or `45` in a params file) arrives as one, and
        # rclpy would refuse it on the type alone; check() still refuses what is not a number
        d.dynamic_typing = self.type == ParameterType.PARAMETER_DOUBLE
        d.additional_constraints = (f"allowed: {self.allowed()}" if self.dynamic
                                    else "cannot change while the node runs")
        if self.low is not None and self.high is not None:
            if self.type == ParameterType.PARAMETER_INTEGER:
                d.integer_range = [IntegerRange(from_value=int(self.low), to_value=int(self.high), step=0)]
            else:
                d.floating_point_range = [FloatingPointRange(from_value=float(self.low),
                                                             to_value=float(self.high), step=0.0)]
        return d

    def typed(self, value: object) -> object:
        """The value as the node holds it: doubles as float (a YAML `1` arrives as int), the rest unchanged."""
        return float(value) if self.type == ParameterType.PARAMETER_DOUBLE else value  # type: ignore[arg-type]


def by_name(specs: Iterable[ParamSpec]) -> dict[str, ParamSpec]:
    return {s.name: s for s in specs}


def check_all(specs: Mapping[str, ParamSpec], values: Mapping[str, object]) -> list[tuple[str, str]]:
    """(parameter, reason) for every value its spec refuses."""
    return [(n, r) for n, spec in specs.items() if (r := spec.check(values[n])) is not None]


def check_named(specs: Mapping[str, ParamSpec], name: str, value: object) -> str | None:
    """None when `value` is allowed for parameter `name` (or `name` is not in the table), else the reason."""
    spec = specs.get(name)
    return None if spec is None else spec.check(value)


def refuse_change(specs: Mapping[str, ParamSpec], name: str, value: object, current: object) -> str | None:
    """Why a run-time change of parameter `name` to `value` (from `current`) is refused, or None: a parameter that
    may not change while running keeps its value (setting the same value again is fine), a dynamic one must pass
    its check. Parameters not in the table are not ours to refuse (None)."""
    spec = specs.get(name)
    if spec is None:
        return None
    if not spec.dynamic:
        return None if value == current else f"{name} cannot change while the node runs (restart it)"
    reason = spec.check(value)
    return None if reason is None else f"{name}: {reason}"


def first_line(exc: BaseException) -> str:
    """The first line of an exception's message (rclpy's are long), or its type name."""
    text = str(exc).strip() or type(exc).__name__
    return text.splitlines()[0]


def declare(node: Any, spec: ParamSpec) -> object:
    """Declare `spec` on the rclpy `node` (a value from `-p` / `--params-file` overrides the default) and return its
    value; an integer given for a double is held, and reported, as that double. Raises ValueError naming the
    parameter and its allowed range when rclpy refuses the value (wrong type, out of the descriptor's range)."""
    try:
        value = node.declare_parameter(spec.name, spec.default, spec.descriptor()).value
    except Exception as exc:  # rclpy raises InvalidParameterTypeException / InvalidParameterValueException
        raise ValueError(f"parameter {spec.name}: {first_line(exc)} (allowed: {spec.allowed()})") from None
    if spec.type == ParameterType.PARAMETER_DOUBLE and isinstance(value, int) and not isinstance(value, bool):
        from rclpy.parameter import Parameter

        value = float(value)
        result = node.set_parameters([Parameter(spec.name, Parameter.Type.DOUBLE, value)])[0]
        if not result.successful:
            raise ValueError(f"parameter {spec.name}: {result.reason} (allowed: {spec.allowed()})")
    return value


def declare_all(node: Any, specs: Iterable[ParamSpec]) -> dict[str, object]:
    """`declare` every parameter of the table on `node` and return name -> value."""
    return {spec.name: declare(node, spec) for spec in specs}


def declare_validated(node: Any, specs: Iterable[ParamSpec],
                      validate: Callable[[Mapping[str, object]], tuple[Any, list[tuple[str, str]]]]) -> Any:
    """declare_all, then the table's own `validate` (values -> (params, problems)); ValueError on the first problem."""
    params, problems = validate(declare_all(node, specs))
    if problems:
        name, reason = problems[0]
        raise ValueError(f"parameter {name}: {reason}")
    return params
