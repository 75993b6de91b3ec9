"""An update's history record (``experiment.history_record`` plus the node's counts) as its
typed message ``asv_msgs/LearningUpdate`` (topic ``learning_update``; reliable, latched): what
the recorder writes to ``learning.mcap`` and the mission's monitor shows. An update without an
evaluation has NaN evaluation figures and no evaluation costs. No rclpy here."""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from asv_msgs.msg import LearningUpdate


def _floats(values: Any) -> list[float]:
    return [float(v) for v in values]


def learning_update_message(record: Mapping[str, Any], stamp: Any = None) -> LearningUpdate:
    """The message of one update's record; ``stamp`` (builtin_interfaces/Time) in the header."""
    msg = LearningUpdate()
    if stamp is not None:
        msg.header.stamp = stamp
    msg.update_index = int(record["update_index"])
    msg.estimator = str(record["estimator"])
    msg.episodes = int(record["episodes_used"])
    msg.episode_costs = _floats(record["J"])
    msg.j_estimate = float(record["J_mean"])
    msg.gradient = _floats(record["gradient"])
    msg.gradient_norm = float(record["gradient_norm"])
    msg.gradient_normalized = _floats(record["gradient_z"])
    msg.theta_before = _floats(record["theta_before"])
    msg.theta_after = _floats(record["theta_after"])
    msg.learning_rate = float(record["learning_rate"])
    msg.step_scale = float(record["step_scale"])
    msg.safety = str(record["safety"])
    evaluation = record["evaluation"] or {}
    msg.evaluation_costs = _floats(evaluation.get("J", []))
    msg.evaluation_j = float(evaluation.get("J_mean", math.nan))
    msg.evaluation_min_clearance = float(evaluation.get("min_clearance", math.nan))
    msg.evaluation_docking_steps_outside_s = int(evaluation.get("docking_steps_outside_S", 0))
    msg.transitions_used = int(record["transitions_used"])
    msg.transitions_excluded = int(record["transitions_excluded"])
    msg.critic_v_condition = float(record["critic_condition"])
    msg.critic_w_condition = float(record["advantage_condition"])
    return msg


__all__ = ["learning_update_message"]
