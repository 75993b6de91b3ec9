"""The stack's topic, service and interface names: one definition for every node, the runner,
the recorder, the report and the tests.

Topic and service names are relative: in a worker's namespace (``asv_common.workers``) they
resolve to ``/worker_3/vessel_state``, ..., in the root namespace to ``/vessel_state``. The
nodes' configs take them as defaults of their topic parameters, so a run may rename them.
Interface names are the type strings the ROS graph reports (``package/msg/Name``).
"""

from __future__ import annotations

VESSEL_STATE = "vessel_state"
THRUSTER_COMMAND = "thruster_command"
POLICY_SENSITIVITY = "policy_sensitivity"
LEARNING_UPDATE = "learning_update"
LEARNER_STATUS = "learner_status"
RESET_EPISODE = "reset_episode"

VESSEL_STATE_TYPE = "asv_msgs/msg/VesselState"
THRUSTER_COMMAND_TYPE = "asv_msgs/msg/ThrusterCommand"
POLICY_SENSITIVITY_TYPE = "asv_msgs/msg/PolicySensitivity"
LEARNING_UPDATE_TYPE = "asv_msgs/msg/LearningUpdate"
RESET_EPISODE_TYPE = "asv_msgs/srv/ResetEpisode"

__all__ = [
    "LEARNER_STATUS",
    "LEARNING_UPDATE",
    "LEARNING_UPDATE_TYPE",
    "POLICY_SENSITIVITY",
    "POLICY_SENSITIVITY_TYPE",
    "RESET_EPISODE",
    "RESET_EPISODE_TYPE",
    "THRUSTER_COMMAND",
    "THRUSTER_COMMAND_TYPE",
    "VESSEL_STATE",
    "VESSEL_STATE_TYPE",
]
