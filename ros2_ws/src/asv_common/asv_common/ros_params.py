"""ROS parameters from a frozen config dataclass (generic; used by every node of the project).

The dataclass is the one source of names, types (from the annotations), defaults and
validation (its ``__post_init__``). Per-field settings come from the field's ``metadata``
and/or a ``metadata`` dict keyed by parameter name, with the keys ``description``,
``read_only``, ``range`` ((lo, hi) or (lo, hi, step); a Floating/IntegerRange on scalars) and
``additional_constraints``. Nested dataclasses become dotted names (``stage_cost.safe_distance``).
Supported field types: bool, int, float, str, Literal, a str Enum (by value), tuples of
bool/int/float/str; anything else must be listed in ``exclude`` or have ``ros=False`` in its
field metadata (it then keeps its value from ``defaults``: a setting of the ROS-free core
that the node does not use).
"""

from __future__ import annotations

import array
import dataclasses
import typing
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from enum import Enum
from typing import Any, Generic, TypeVar

from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.exceptions import (
    InvalidParameterTypeException,
    InvalidParameterValueException,
    ParameterUninitializedException,
)
from rclpy.node import Node
from rclpy.parameter import Parameter

from asv_common.config_io import ConfigError, from_mapping, to_mapping

T = TypeVar("T")
_SCALARS: dict[Any, Parameter.Type] = {
    bool: Parameter.Type.BOOL,
    int: Parameter.Type.INTEGER,
    float: Parameter.Type.DOUBLE,
    str: Parameter.Type.STRING,
}
_ARRAYS: dict[Any, Parameter.Type] = {
    bool: Parameter.Type.BOOL_ARRAY,
    int: Parameter.Type.INTEGER_ARRAY,
    float: Parameter.Type.DOUBLE_ARRAY,
    str: Parameter.Type.STRING_ARRAY,
}


@dataclass(frozen=True)
class ParamField:
    """One declared parameter: its ROS name, the field path in the dataclass, its type."""

    name: str
    path: tuple[str, ...]
    type_: Parameter.Type
    default: Any
    descriptor: ParameterDescriptor


def _ros_type(annotation: Any, where: str) -> tuple[Parameter.Type, tuple[Any, ...]]:
    """ROS type of a field annotation, and the allowed values of a Literal (else ())."""
    origin, args = typing.get_origin(annotation), typing.get_args(annotation)
    if origin is typing.Literal:
        kinds = {type(a) for a in args}
        if len(kinds) == 1 and kinds.pop() in _SCALARS:
            return _SCALARS[type(args[0])], args
    elif origin is tuple:
        elems = {a for a in args if a is not Ellipsis}
        if len(elems) == 1 and (elem := elems.pop()) in _ARRAYS:
            return _ARRAYS[elem], ()
    elif annotation in _SCALARS:
        return _SCALARS[annotation], ()
    elif (
        isinstance(annotation, type)
        and issubclass(annotation, str)
        and issubclass(annotation, Enum)
    ):
        return Parameter.Type.STRING, tuple(m.value for m in annotation)  # by value
    raise TypeError(f"{where}: field type {annotation!r} has no ROS parameter type; exclude it")


def _to_ros(value: Any, type_: Parameter.Type) -> Any:
    if isinstance(value, Enum):
        return value.value
    if type_ == Parameter.Type.DOUBLE:
        return float(value)
    if type_ == Parameter.Type.DOUBLE_ARRAY:
        return [float(v) for v in value]
    if isinstance(value, tuple | list | array.array):
        return list(value)
    return value


def _descriptor(
    name: str, type_: Parameter.Type, choices: tuple[Any, ...], meta: Mapping[str, Any]
) -> ParameterDescriptor:
    desc = ParameterDescriptor(
        name=name,
        type=type_.value,
        description=str(meta.get("description", "")),
        read_only=bool(meta.get("read_only", False)),
    )
    constraints = [str(meta["additional_constraints"])] if "additional_constraints" in meta else []
    if choices:
        constraints.append(f"one of {list(choices)}")
    bounds = meta.get("range")
    if bounds is not None:
        lo, hi, step = (*bounds, 0)[:3]
        if type_ == Parameter.Type.DOUBLE:
            desc.floating_point_range = [
                FloatingPointRange(from_value=float(lo), to_value=float(hi), step=float(step))
            ]
        elif type_ == Parameter.Type.INTEGER:
            desc.integer_range = [
                IntegerRange(from_value=int(lo), to_value=int(hi), step=int(step))
            ]
        else:
            constraints.append(f"elements in [{lo}, {hi}]")
    desc.additional_constraints = "; ".join(constraints)
    return desc


def parameter_fields(
    cls: type[Any],
    *,
    prefix: str = "",
    metadata: Mapping[str, Mapping[str, Any]] | None = None,
    exclude: Iterable[str] = (),
    defaults: Any = None,
) -> list[ParamField]:
    """The parameters of ``cls`` (names ``prefix + dotted field path``), in field order."""
    metadata = metadata or {}
    excluded = set(exclude)
    defaults = cls() if defaults is None else defaults
    out: list[ParamField] = []

    def walk(kind: type[Any], instance: Any, path: tuple[str, ...]) -> None:
        hints = typing.get_type_hints(kind)
        for f in dataclasses.fields(kind):
            fpath = (*path, f.name)
            dotted = ".".join(fpath)
            if dotted in excluded or not f.init or f.metadata.get("ros") is False:
                continue  # not a parameter (it keeps its value from ``defaults``)
            annotation, value = hints[f.name], getattr(instance, f.name)
            if dataclasses.is_dataclass(annotation):
                walk(annotation, value, fpath)
                continue
            name = prefix + dotted
            type_, choices = _ros_type(annotation, name)
            meta = {**f.metadata, **metadata.get(name, metadata.get(dotted, {}))}
            desc = _descriptor(name, type_, choices, meta)
            out.append(ParamField(name, fpath, type_, _to_ros(value, type_), desc))

    walk(cls, defaults, ())
    return out


def declare_checked(
    node: Node, name: str, value: Any, descriptor: ParameterDescriptor | None = None
) -> Parameter:
    """``node.declare_parameter``; an override (params file, ``-p``, ``parameter_overrides``)
    that rclpy refuses (wrong type, outside the descriptor's range) raises ConfigError naming
    the parameter, instead of rclpy's exception."""
    try:
        return node.declare_parameter(name, value, descriptor)
    except (InvalidParameterTypeException, InvalidParameterValueException) as exc:
        raise ConfigError(f"parameter {name}: {exc}") from None


def reject_unknown_overrides(node: Node) -> None:
    """Raise ConfigError naming every parameter given to ``node`` (params file, ``-p``,
    ``parameter_overrides``) that it has not declared: rclpy would ignore a misspelt name
    silently. Call after the node declared all its parameters."""
    overrides = getattr(node, "_parameter_overrides", {})  # rclpy keeps no public accessor
    unknown = sorted(name for name in overrides if not node.has_parameter(name))
    if unknown:
        raise ConfigError(
            f"unknown parameter(s) {unknown} for node {node.get_fully_qualified_name()}"
        )


def declare_from_dataclass(node: Node, cls: type[Any], **kwargs: Any) -> list[ParamField]:
    """Declare every parameter of ``cls`` on ``node`` (overrides given to the node win; one
    that rclpy refuses raises ConfigError)."""
    fields = parameter_fields(cls, **kwargs)
    for p in fields:
        if isinstance(p.default, list) and not p.default:
            # rclpy cannot infer a type from []: declared typed but unset (reads as the default)
            declare_checked(node, p.name, p.type_, p.descriptor)
        else:
            declare_checked(node, p.name, p.default, p.descriptor)
    return fields


def config_from_values(
    cls: type[T], fields: list[ParamField], values: Mapping[str, Any], defaults: Any = None
) -> T:
    """Build ``cls`` from parameter values by name (missing/unset: ``defaults``); validates."""
    data = to_mapping(cls() if defaults is None else defaults)
    for p in fields:
        value = values.get(p.name)
        if value is None:
            continue
        target = data
        for key in p.path[:-1]:
            target = target[key]
        target[p.path[-1]] = list(value) if isinstance(value, array.array | tuple) else value
    return from_mapping(cls, data)


def current_values(node: Node, fields: list[ParamField]) -> dict[str, Any]:
    """Current values by name; an unset parameter (empty-list default) is None."""
    values: dict[str, Any] = {}
    for p in fields:
        try:
            values[p.name] = node.get_parameter(p.name).value
        except ParameterUninitializedException:
            values[p.name] = None
    return values


def config_from_parameters(
    node: Node, cls: type[T], fields: list[ParamField], defaults: Any = None
) -> T:
    """The config the node's current parameter values describe (raises ConfigError)."""
    return config_from_values(cls, fields, current_values(node, fields), defaults)


def make_on_set_callback(
    node: Node, cls: type[Any], fields: list[ParamField], defaults: Any = None
) -> Callable[[list[Parameter]], SetParametersResult]:
    """On-set callback: accept iff the current values with the proposed ones form a valid
    ``cls``; otherwise reject with the ConfigError reason (the old values stay)."""
    names = {p.name for p in fields}

    def callback(parameters: list[Parameter]) -> SetParametersResult:
        proposed = {p.name: p.value for p in parameters if p.name in names}
        if not proposed:
            return SetParametersResult(successful=True)
        values = current_values(node, fields)
        values.update(proposed)
        try:
            config_from_values(cls, fields, values, defaults)
        except ConfigError as exc:
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    return callback


class ConfigParameters(Generic[T]):
    """A config dataclass bound to a node's parameters: declared, validated on every set,
    ``config`` rebuilt and ``on_change(config)`` called after each accepted set."""

    def __init__(
        self,
        node: Node,
        cls: type[T],
        *,
        defaults: T | None = None,
        on_change: Callable[[T], None] | None = None,
        **kwargs: Any,
    ) -> None:
        self._node, self._cls, self._defaults = node, cls, defaults
        self.fields = declare_from_dataclass(node, cls, defaults=defaults, **kwargs)
        self.config: T = config_from_parameters(node, cls, self.fields, defaults)
        self._on_change = on_change
        node.add_on_set_parameters_callback(make_on_set_callback(node, cls, self.fields, defaults))
        node.add_post_set_parameters_callback(self._after_set)

    @property
    def names(self) -> list[str]:
        return [p.name for p in self.fields]

    def _after_set(self, parameters: list[Parameter]) -> None:
        if not any(p.name in self.names for p in parameters):
            return
        self.config = config_from_parameters(self._node, self._cls, self.fields, self._defaults)
        if self._on_change is not None:
            self._on_change(self.config)


__all__ = [
    "ConfigParameters",
    "ParamField",
    "config_from_parameters",
    "config_from_values",
    "current_values",
    "declare_checked",
    "declare_from_dataclass",
    "make_on_set_callback",
    "parameter_fields",
    "reject_unknown_overrides",
]
