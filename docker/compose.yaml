# The three nodes of the stack, one container each, talking over DDS on one host.
# UNVERIFIED: written without a Docker engine at hand; checked by reading only (see README).
#   docker compose -f docker/compose.yaml up --build
# network_mode host + ipc host: the containers share the host's loopback (LOCALHOST discovery)
# and /dev/shm (Fast DDS shared-memory transport).
name: asv

x-node: &node
  build:
    context: ..
    dockerfile: docker/Dockerfile
  image: asv-stack:latest
  network_mode: host
  ipc: host
  working_dir: /ws
  volumes:
    - ../runs:/ws/runs
  environment:
    ROS_AUTOMATIC_DISCOVERY_RANGE: LOCALHOST
    ROS_DOMAIN_ID: ${ROS_DOMAIN_ID:-42}
    ROS_LOG_DIR: /tmp/ros_log

services:
  simulator:
    <<: *node
    command: ["ros2", "run", "asv_sim", "simulator_node"]
  controller:
    <<: *node
    command: ["ros2", "run", "asv_mpc_controller", "mpc_controller_node"]
    depends_on: [simulator]
  learner:
    <<: *node
    command: ["ros2", "run", "asv_learner", "learner_node"]
    depends_on: [simulator, controller]
