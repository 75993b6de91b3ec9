"""``asv_learner.learning_update_msg``: an update's history record as ``asv_msgs/LearningUpdate``,
each field from its own key (distinct values, so a swapped field fails), an update without an
evaluation as NaN figures."""

from __future__ import annotations

import math

from builtin_interfaces.msg import Time

from asv_learner.learning_update_msg import learning_update_message

RECORD = {
    "update_index": 3,
    "estimator": "parameter_space",
    "episodes_used": 12,
    "J": [801.0, 802.0],
    "J_mean": 801.5,
    "gradient": [0.1, -0.2],
    "gradient_norm": 0.2236,
    "gradient_z": [1.1, -2.2],
    "theta_before": [10.0, 20.0],
    "theta_after": [10.5, 19.5],
    "learning_rate": 0.01,
    "step_scale": 0.5,
    "safety": "safe",
    "evaluation": {
        "J": [790.0, 791.0, 792.0],
        "J_mean": 791.0,
        "min_clearance": 1.25,
        "docking_steps_outside_S": 4,
    },
    "transitions_used": 3600,
    "transitions_excluded": 7,
    "critic_condition": 1e3,
    "advantage_condition": 2e4,
}


def test_learning_update_message__every_field_from_its_key():
    msg = learning_update_message(RECORD, Time(sec=5, nanosec=7))
    assert (msg.header.stamp.sec, msg.header.stamp.nanosec) == (5, 7)
    assert msg.update_index == 3 and msg.estimator == "parameter_space" and msg.episodes == 12
    assert list(msg.episode_costs) == [801.0, 802.0] and msg.j_estimate == 801.5
    assert list(msg.gradient) == [0.1, -0.2] and msg.gradient_norm == 0.2236
    assert list(msg.gradient_normalized) == [1.1, -2.2]
    assert list(msg.theta_before) == [10.0, 20.0] and list(msg.theta_after) == [10.5, 19.5]
    assert msg.learning_rate == 0.01 and msg.step_scale == 0.5 and msg.safety == "safe"
    assert list(msg.evaluation_costs) == [790.0, 791.0, 792.0] and msg.evaluation_j == 791.0
    assert msg.evaluation_min_clearance == 1.25 and msg.evaluation_docking_steps_outside_s == 4
    assert msg.transitions_used == 3600 and msg.transitions_excluded == 7
    assert msg.critic_v_condition == 1e3 and msg.critic_w_condition == 2e4


def test_learning_update_message__no_evaluation__nan_figures_no_costs():
    msg = learning_update_message({**RECORD, "evaluation": None})
    assert list(msg.evaluation_costs) == [] and math.isnan(msg.evaluation_j)
    assert math.isnan(msg.evaluation_min_clearance)
    assert msg.evaluation_docking_steps_outside_s == 0
    assert msg.header.stamp.sec == 0  # no stamp given
