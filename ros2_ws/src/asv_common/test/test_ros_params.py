"""ros_params: ROS parameters declared from a config dataclass, validated by constructing it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import pytest
from rcl_interfaces.msg import ParameterType
from rclpy.node import Node
from rclpy.parameter import Parameter

from asv_common.config_io import ConfigError, require
from asv_common.ros_params import ConfigParameters, parameter_fields


@dataclass(frozen=True)
class Inner:
    gain: float = field(default=2.0, metadata={"range": (0.0, 10.0)})
    names: tuple[str, ...] = ("a",)


@dataclass(frozen=True)
class Demo:
    rate: float = field(default=1.5, metadata={"description": "a rate", "range": (0.0, 5.0)})
    count: int = field(default=3, metadata={"range": (1, 10)})
    fixed: int = field(default=7, metadata={"read_only": True})
    flag: bool = False
    kind: Literal["a", "b"] = "a"
    weights: tuple[float, float, float] = (1.0, 2.0, 3.0)
    empty: tuple[float, ...] = ()
    inner: Inner = field(default_factory=Inner)

    def __post_init__(self) -> None:
        require(self.rate < 2 * self.count, "rate", "must be < 2 count")


@dataclass(frozen=True)
class WithOptional:
    a: float = 1.0
    b: int | None = None


def _node(ctx, name="params_test", overrides=None):
    return Node(name, context=ctx, parameter_overrides=overrides or [])


def test_declare__types_defaults_descriptors(ros_context):
    node = _node(ros_context)
    changes = []
    bound = ConfigParameters(node, Demo, on_change=changes.append)
    try:
        assert bound.config == Demo()
        assert set(bound.names) == {
            "rate", "count", "fixed", "flag", "kind", "weights", "empty", "inner.gain",
            "inner.names",
        }  # fmt: skip
        desc = node.describe_parameter("rate")
        assert desc.type == ParameterType.PARAMETER_DOUBLE and desc.description == "a rate"
        assert desc.floating_point_range[0].to_value == 5.0
        assert node.describe_parameter("count").integer_range[0].from_value == 1
        assert node.describe_parameter("fixed").read_only
        assert "one of ['a', 'b']" in node.describe_parameter("kind").additional_constraints
        assert node.get_parameter("weights").type_ == Parameter.Type.DOUBLE_ARRAY
        assert node.get_parameter("inner.names").value == ["a"]
        assert changes == []
    finally:
        node.destroy_node()


def test_overrides__build_the_config(ros_context):
    overrides = [
        Parameter("rate", value=0.5),
        Parameter("inner.gain", value=3.0),
        Parameter("empty", value=[1.0, 2.0]),
        Parameter("kind", value="b"),
    ]
    node = _node(ros_context, overrides=overrides)
    try:
        cfg = ConfigParameters(node, Demo).config
        assert (cfg.rate, cfg.inner.gain, cfg.empty, cfg.kind) == (0.5, 3.0, (1.0, 2.0), "b")
    finally:
        node.destroy_node()


def test_invalid_override__raises_config_error(ros_context):
    node = _node(ros_context, overrides=[Parameter("kind", value="z")])
    try:
        with pytest.raises(ConfigError, match="kind"):
            ConfigParameters(node, Demo)
    finally:
        node.destroy_node()


@pytest.mark.parametrize(
    ("name", "value", "reason"),
    [
        ("rate", 4.5, "rate"),  # in range, but the dataclass rule rate < 2 count fails
        ("weights", [1.0, 2.0], "weights"),
        ("kind", "c", "kind"),
        ("rate", 7.0, ""),  # rclpy's FloatingPointRange
        ("fixed", 8, "read-only"),
        ("rate", 1, ""),  # wrong type: rclpy rejects before the callback
    ],
)
def test_set__invalid_rejected_old_value_kept(ros_context, name, value, reason):
    node = _node(ros_context, overrides=[Parameter("count", value=2)])
    changes = []
    try:
        bound = ConfigParameters(node, Demo, on_change=changes.append)
        before = node.get_parameter(name).value
        result = node.set_parameters([Parameter(name, value=value)])[0]
        assert not result.successful and reason in result.reason
        assert node.get_parameter(name).value == before
        assert bound.config.count == 2 and bound.config.rate == 1.5 and changes == []
    finally:
        node.destroy_node()


def test_set__valid_updates_config_atomically(ros_context):
    node = _node(ros_context)
    changes = []
    try:
        bound = ConfigParameters(node, Demo, on_change=changes.append)
        # rate 5.0 needs count 3 -> valid; with count 2 alone it would not be
        result = node.set_parameters_atomically(
            [Parameter("count", value=3), Parameter("rate", value=5.0)]
        )
        assert result.successful
        assert (bound.config.count, bound.config.rate) == (3, 5.0) and changes == [bound.config]
        result = node.set_parameters_atomically(
            [Parameter("count", value=2), Parameter("flag", value=True)]
        )
        assert not result.successful and "rate" in result.reason
        assert bound.config.count == 3 and not bound.config.flag
    finally:
        node.destroy_node()


def test_unsupported_type__needs_exclude(ros_context):
    with pytest.raises(TypeError, match="b"):
        parameter_fields(WithOptional)
    node = _node(ros_context)
    try:
        bound = ConfigParameters(node, WithOptional, exclude=("b",), defaults=WithOptional(b=4))
        assert bound.names == ["a"] and bound.config == WithOptional(a=1.0, b=4)
    finally:
        node.destroy_node()
