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
#: the controller's read-only parameter: theta's normalised-coordinate scale for its vessel
THETA_SCALE_PARAMETER = "theta_scale"

VESSEL_STATE_TYPE = "asv_msgs/msg/VesselState"
THRUSTER_COMMAND_TYPE = "asv_msgs/msg/ThrusterCommand"
POLICY_SENSITIVITY_TYPE = "asv_msgs/msg/PolicySensitivity"
LEARNING_UPDATE_TYPE = "asv_msgs/msg/LearningUpdate"
RESET_EPISODE_TYPE = "asv_msgs/srv/ResetEpisode"

# Standard topics (issue 15): REP 103/105 frames (asv_common.frames), mirrors of the custom
# messages above for standard tools (RViz, Foxglove). Each node can switch them off.
ODOMETRY = "odom"  # simulator: the vessel's pose and twist
TRAVELLED_PATH = "travelled_path"  # simulator: the episode's poses so far
REFERENCE_PATH = "reference_path"  # simulator, latched: the scenario's path and docking pose
SCENARIO_MARKERS = "scenario_markers"  # simulator, latched: obstacles, S, the dock
THRUSTER_MARKERS = "thruster_markers"  # simulator: thrusters and their applied forces
MPC_HORIZON = "mpc_horizon"  # controller: the predicted positions of the last solve
MPC_MARKERS = "mpc_markers"  # controller, latched: the tightened obstacle circles of theta_g
DIAGNOSTICS = "/diagnostics"  # every node; absolute, as diagnostic aggregators expect
# simulator (issue 26): the REP 105 tree map -> odom -> base_link (+ map -> ned), relative like
# the others (a worker's own tree: /worker_3/tf; the single stack's is /tf, /tf_static)
TF = "tf"  # odom -> base_link of every state
TF_STATIC = "tf_static"  # latched: map -> odom (identity), map -> ned

ODOMETRY_TYPE = "nav_msgs/msg/Odometry"
PATH_TYPE = "nav_msgs/msg/Path"
MARKER_ARRAY_TYPE = "visualization_msgs/msg/MarkerArray"
DIAGNOSTIC_ARRAY_TYPE = "diagnostic_msgs/msg/DiagnosticArray"
TF_MESSAGE_TYPE = "tf2_msgs/msg/TFMessage"

# topic -> type of every standard topic a worker's nodes publish (recorder, bridge, docs)
STANDARD_TOPICS = {
    ODOMETRY: ODOMETRY_TYPE,
    TRAVELLED_PATH: PATH_TYPE,
    REFERENCE_PATH: PATH_TYPE,
    SCENARIO_MARKERS: MARKER_ARRAY_TYPE,
    THRUSTER_MARKERS: MARKER_ARRAY_TYPE,
    MPC_HORIZON: PATH_TYPE,
    MPC_MARKERS: MARKER_ARRAY_TYPE,
    TF: TF_MESSAGE_TYPE,
    TF_STATIC: TF_MESSAGE_TYPE,
}
# the latched ones (transient local): a late subscriber gets the last message
LATCHED_STANDARD_TOPICS = (REFERENCE_PATH, SCENARIO_MARKERS, MPC_MARKERS, TF_STATIC)

__all__ = [
    "DIAGNOSTICS",
    "DIAGNOSTIC_ARRAY_TYPE",
    "LATCHED_STANDARD_TOPICS",
    "MARKER_ARRAY_TYPE",
    "MPC_HORIZON",
    "MPC_MARKERS",
    "ODOMETRY",
    "ODOMETRY_TYPE",
    "PATH_TYPE",
    "REFERENCE_PATH",
    "SCENARIO_MARKERS",
    "STANDARD_TOPICS",
    "THRUSTER_MARKERS",
    "TF",
    "TF_MESSAGE_TYPE",
    "TF_STATIC",
    "TRAVELLED_PATH",
    "LEARNER_STATUS",
    "LEARNING_UPDATE",
    "LEARNING_UPDATE_TYPE",
    "POLICY_SENSITIVITY",
    "POLICY_SENSITIVITY_TYPE",
    "RESET_EPISODE",
    "RESET_EPISODE_TYPE",
    "THETA_SCALE_PARAMETER",
    "THRUSTER_COMMAND",
    "THRUSTER_COMMAND_TYPE",
    "VESSEL_STATE",
    "VESSEL_STATE_TYPE",
]
