"""theta as ROS parameters: the double arrays ``theta_l`` ... ``theta_g`` (codec:
``asv_mpc_controller.theta.THETA``) a node declares, with the same descriptors everywhere.

Two nodes hold them: the controller (the theta its MPC runs; the learner sets it) and the
learner (theta_0, the run's start: the learner owns theta, pushes it to every controller and
checks each controller's acceptance).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor
from rclpy.node import Node
from rclpy.parameter import Parameter

from asv_common.ros_params import declare_checked
from asv_mpc_controller.theta import THETA, THETA_0, THETA_LOWER, THETA_UPPER, validate_theta


def declare_theta_parameters(node: Node, role: str, *, read_only: bool = False) -> None:
    """Declare theta's parts on ``node`` with THETA_0 as the default (an override that rclpy
    refuses raises ConfigError naming the parameter); ``role``: what theta is on this node."""
    defaults = THETA.to_parameters(THETA_0)
    for name, sl in THETA.slices().items():
        desc = ParameterDescriptor(
            name=name,
            type=Parameter.Type.DOUBLE_ARRAY.value,
            read_only=read_only,
            description=f"{role}: {name} ({sl.stop - sl.start} values)",
            additional_constraints=(
                f"{sl.stop - sl.start} finite values in [{THETA_LOWER[sl][0]}, "
                f"{THETA_UPPER[sl][0]}]"
            ),
        )
        declare_checked(node, name, defaults[name], desc)


def theta_from_node(node: Node, proposed: Mapping[str, Any] | None = None) -> np.ndarray:
    """theta from ``proposed`` parts and the node's held ones for the rest, validated (length,
    finiteness, bounds; ValueError otherwise)."""
    held = {name: node.get_parameter(name).value for name in THETA.names}
    return validate_theta(THETA.from_parameters({**held, **(proposed or {})}))


__all__ = ["declare_theta_parameters", "theta_from_node"]
