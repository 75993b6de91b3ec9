# The main job (`./asv mission`) in the image of docker/Dockerfile: the mission runner starts
# the recorder, W simulator + controller workers and the learner as processes inside the
# container, brings the managed nodes up, shows its progress (plain lines: no terminal), stops
# everything at the end and writes the run folder (summary.json, figures) to ../runs.
# UNVERIFIED: written without a Docker engine at hand; checked by reading only (docs/usage.md).
#   docker compose -f docker/compose.yaml up --build                  # the quick preset
#   ASV_PRESET=paper docker compose -f docker/compose.yaml up --build # the paper's LSTD-DPG
#   docker compose -f docker/compose.yaml run --rm mission \
#     python3 -m asv_bringup.report /ws/runs/<run>                    # any other tool
# network_mode host + ipc host: the host's loopback (LOCALHOST discovery, e.g. Foxglove or a
# node of yours on the same ROS_DOMAIN_ID) and /dev/shm (Fast DDS shared-memory transport).
name: asv

services:
  mission:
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
      ROS_LOG_DIR: /tmp/ros_log
    # the runner itself (not `ros2 run`, which need not pass SIGTERM on): `docker compose
    # stop` / Ctrl-C reach it, it stops its nodes (recorder last) and writes the report
    command:
      - python3
      - -m
      - asv_bringup.mission
      - --preset
      - ${ASV_PRESET:-quick}
      - --runs-dir
      - /ws/runs
      - --domain-id
      - ${ROS_DOMAIN_ID:-42}
    stop_signal: SIGTERM
    stop_grace_period: 90s
