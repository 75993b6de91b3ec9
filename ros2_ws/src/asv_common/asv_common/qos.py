"""The stack's QoS (docs/design.md §6): one definition for every node, the runner and the tests.

State, commands, sensitivities: reliable, keep-last, volatile, deep enough that lockstep never
drops. The learner's outputs (learning_update, learner_status): the same, transient local, so
a late subscriber still gets the last ones.
"""

from __future__ import annotations

from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy


def reliable_qos(depth: int, latched: bool = False) -> QoSProfile:
    """Reliable, keep-last ``depth``; volatile, or transient local when ``latched``."""
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )
