"""Exact repeats (same episode, step and content) told from new and conflicting messages."""

from __future__ import annotations

import math

from asv_common.repeats import RepeatFilter, same_message
from asv_msgs.msg import PolicySensitivity, VesselState


def state(step: int, x: float = 0.0, frame: str = "ned") -> VesselState:
    msg = VesselState(episode=2, step=step, stage_cost=0.5)
    msg.header.frame_id = frame
    msg.header.stamp.sec = step
    msg.eta = [x, 1.0, 0.5]
    return msg


def test_same_message__every_field_nested_and_nan_equal_to_nan():
    assert same_message(state(1), state(1))
    assert not same_message(state(1), state(1, x=1e-12))  # an array element
    assert not same_message(state(1), state(1, frame="body"))  # a nested header field
    other_stamp = state(1)
    other_stamp.header.stamp.nanosec = 1
    assert not same_message(state(1), other_stamp)
    failed = PolicySensitivity(episode=1, step=3, solver_status=1)
    failed.policy_sensitivity = [math.nan] * 4  # a failed solve's sensitivity
    again = PolicySensitivity(episode=1, step=3, solver_status=1)
    again.policy_sensitivity = [math.nan] * 4
    assert failed != again and same_message(failed, again)  # == says NaN != NaN
    assert not same_message(failed, PolicySensitivity(episode=1, step=3, solver_status=1))
    assert not same_message(state(1), PolicySensitivity(episode=2, step=1))


def test_repeat_filter__only_an_unchanged_last_message_is_a_repeat():
    seen = RepeatFilter()
    assert not seen.is_repeat("state", 2, 0, state(0))
    assert seen.is_repeat("state", 2, 0, state(0))  # resent
    assert seen.is_repeat("state", 2, 0, state(0))
    assert not seen.is_repeat("state", 2, 0, state(0, x=3.0))  # same step, other content
    assert seen.is_repeat("state", 2, 0, state(0, x=3.0))  # ... which is now the last one
    assert not seen.is_repeat("state", 2, 1, state(1))
    assert not seen.is_repeat("state", 2, 0, state(0))  # not the last message: no repeat
    assert not seen.is_repeat("other", 2, 0, state(0))  # streams are separate
    assert not seen.is_repeat("state", 3, 0, state(0))  # another episode
    assert seen.repeats == {"state": 3}
    seen.forget("state")
    assert not seen.is_repeat("state", 3, 0, state(0))
