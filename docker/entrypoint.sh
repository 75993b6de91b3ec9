#!/bin/bash
# Sources ROS 2 Jazzy and the workspace, then runs the command (e.g. ros2 run asv_sim simulator_node).
set -e
# shellcheck disable=SC1091
source "/opt/ros/${ROS_DISTRO:-jazzy}/setup.bash"
# shellcheck disable=SC1091
source /ws/install/setup.bash
export ROS_AUTOMATIC_DISCOVERY_RANGE="${ROS_AUTOMATIC_DISCOVERY_RANGE:-LOCALHOST}"
mkdir -p "${ROS_LOG_DIR:-/tmp/ros_log}"
exec "$@"
