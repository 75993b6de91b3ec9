"""The phases of a learning run, as the learner publishes them (``LearnerStatus.phase``).

One enum for the learner node that sets them, the ROS-free driver that announces them
(``experiment.run_experiment``'s ``on_begin``) and the consumers that compare them (the
status message, the diagnostics, the mission's monitor and outcome). A ``StrEnum``: the
message field and JSON carry the value, and ``phase == "done"`` still holds for a received
string. No rclpy here.
"""

from __future__ import annotations

from enum import StrEnum


class LearnerPhase(StrEnum):
    """In the order a run passes through them (ERROR / STOPPED end it early)."""

    STARTING = "starting"  # the node is up, its workers not yet found
    WAITING = "waiting"  # waiting for the workers' services and topics
    COLLECTING = "collecting"  # running an update's batch of episodes
    EVALUATING = "evaluating"  # exploration-free evaluation episodes (θ₀, a candidate)
    UPDATING = "updating"  # the estimator and the safe step
    DONE = "done"  # all updates made, the final θ pushed
    ERROR = "error"  # the run failed (the status's ``error`` says why)
    STOPPED = "stopped"  # shut down before the end (signal, node destroyed)


#: the phases' values, in order
PHASES: tuple[str, ...] = tuple(p.value for p in LearnerPhase)

__all__ = ["PHASES", "LearnerPhase"]
