# ASV stack on a regular ROS 2 Jazzy install (Ubuntu 24.04 "noble"): the workspace built with
# colcon and the MPC's C code compiled into the image (what `./asv setup` does in a venv), so
# the first run does not spend ~45 s compiling. docker/compose.yaml runs the main job in it.
# UNVERIFIED: written without a Docker engine at hand; checked by reading only (docs/usage.md).
# Build from the repository root:  docker build -f docker/Dockerfile -t asv-stack .
FROM ros:jazzy

SHELL ["/bin/bash", "-o", "pipefail", "-c"]
ENV DEBIAN_FRONTEND=noninteractive \
    ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST \
    ROS_LOG_DIR=/tmp/ros_log \
    OMP_NUM_THREADS=1 \
    OPENBLAS_NUM_THREADS=1 \
    PIP_NO_CACHE_DIR=1 \
    ASV_MPC_CODEGEN_CACHE=/ws/.cache/mpc_codegen

# Python headers for the generated interface extensions; numpy/yaml/pytest from apt (rclpy and
# the generated interfaces are built against apt's numpy); a C compiler for the MPC's C code
# (asv_mpc_controller.codegen: gcc, the compiler whose path is part of the cache key).
RUN apt-get update \
 && apt-get install -y --no-install-recommends \
      build-essential python3-dev python3-pip python3-numpy python3-yaml python3-pytest \
 && rm -rf /var/lib/apt/lists/*

# What apt lacks, at requirements.txt's versions; numpy is held at apt's version so pip does not
# shadow it with another one in /usr/local.
COPY requirements.txt /tmp/requirements.txt
RUN echo "numpy==$(python3 -c 'import numpy; print(numpy.__version__)')" > /tmp/constraints.txt \
 && grep -E '^(casadi|scipy|qdldl|mcap|rosbags|foxglove-sdk|websockets|matplotlib|tqdm|gymnasium|cma)==' /tmp/requirements.txt \
      > /tmp/requirements-pip.txt \
 && pip install --break-system-packages -c /tmp/constraints.txt -r /tmp/requirements-pip.txt

# rosdep skips the keys of what pip installed above (the package.xml files name them: casadi,
# qdldl, mcap, rosbags, foxglove-sdk, websockets, gymnasium, cma have no apt package; scipy,
# matplotlib, tqdm stay at pip's versions). tf2_msgs is ros:jazzy's own (the vendored copy in
# ros2_ws/vendor is for the PyPI-wheel setup only and is not copied).
WORKDIR /ws
COPY ros2_ws/src /ws/src
RUN apt-get update \
 && rosdep update --rosdistro "$ROS_DISTRO" \
 && rosdep install --from-paths src --ignore-src -y --rosdistro "$ROS_DISTRO" \
      --skip-keys "casadi qdldl mcap rosbags foxglove-sdk websockets gymnasium cma python3-scipy python3-matplotlib python3-tqdm" \
 && rm -rf /var/lib/apt/lists/*
RUN source "/opt/ros/$ROS_DISTRO/setup.bash" \
 && colcon build --cmake-args -DBUILD_TESTING=OFF \
 && rm -rf build log

# The MPC's C code for the shipped vessel, scenario and MPC config, compiled once here (the
# step `./asv setup` calls setup_mpc_codegen): nodes load it from ASV_MPC_CODEGEN_CACHE at
# once. Another vessel/scenario/MPC file compiles its own on first use, into the same cache.
RUN source "/opt/ros/$ROS_DISTRO/setup.bash" \
 && source /ws/install/setup.bash \
 && python3 -m asv_mpc_controller.prebuild \
 && ls "$ASV_MPC_CODEGEN_CACHE"/mpc_nlp_*.so

COPY docker/entrypoint.sh /asv_entrypoint.sh
RUN chmod +x /asv_entrypoint.sh
ENTRYPOINT ["/asv_entrypoint.sh"]
CMD ["bash"]
