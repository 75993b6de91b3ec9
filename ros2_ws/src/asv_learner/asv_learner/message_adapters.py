"""VesselState / PolicySensitivity messages to the core's :class:`TransitionAssembler`
(duck-typed: no ROS import), shared by the online learner and the offline update."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from asv_learner.assembler import TransitionAssembler
from asv_mpc_controller.policy import SolveStatus

FloatArray = NDArray[np.float64]


def state_vector(msg: Any) -> FloatArray:
    """s = [eta, nu] of a VesselState."""
    return np.concatenate([np.asarray(msg.eta, dtype=float), np.asarray(msg.nu, dtype=float)])


def sensitivity_matrix(msg: Any) -> FloatArray:
    """grad_theta pi (rows x cols) of a PolicySensitivity; a malformed one stays 1-D (the
    assembler then rejects it as invalid)."""
    flat = np.asarray(msg.policy_sensitivity, dtype=float)
    rows, cols = int(msg.rows), int(msg.cols)
    if rows * cols == flat.size and flat.size > 0:
        return flat.reshape(rows, cols)
    return flat


def policy_ok(msg: Any) -> bool:
    """The solve and its sensitivity succeeded (else the transition is a FAILED_SOLVE)."""
    return int(msg.solver_status) == SolveStatus.SUCCESS and bool(msg.sensitivity_valid)


def feed_state(assembler: TransitionAssembler, msg: Any) -> None:
    assembler.add_state(
        int(msg.episode),
        int(msg.step),
        state_vector(msg),
        float(msg.stage_cost),
        bool(msg.done),
        bool(msg.terminated),
    )


def feed_sensitivity(assembler: TransitionAssembler, msg: Any) -> None:
    assembler.add_policy(
        int(msg.episode),
        int(msg.step),
        np.asarray(msg.policy_action, dtype=float),
        np.asarray(msg.applied_action, dtype=float),
        sensitivity_matrix(msg),
        policy_ok(msg),
        int(msg.theta_version),
    )


__all__ = ["feed_sensitivity", "feed_state", "policy_ok", "sensitivity_matrix", "state_vector"]
