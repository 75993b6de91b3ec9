"""The mission with a full ROS 2 install (launch is not available from the PyPI wheels):

    ros2 launch asv_bringup mission.launch.py [preset:=quick|paper] [config:=FILE]
        [runs_dir:=runs] [workers:=W] [learner_delay:=3.0]

Starts the executables ``./asv mission`` starts, with the same parameter file: the run
folder and its ``config.yaml`` come from ``asv_bringup.mission.prepare_run`` (the runner's
own resolution of the preset), and every node gets ``--params-file <run>/config.yaml``.
``workers`` (default: the config's ``asv_mission.workers``, 0 = the machine's core count) is
W: one simulator and one controller per worker, in namespace ``/worker_i`` (the root
namespace when W = 1), as the runner starts them. The learner starts ``learner_delay`` s
after the others (the runner instead waits until the
recorder and controller are subscribed); when it exits, the launch shuts down. There is no
progress bar, stall watch or report here: afterwards, ``python -m asv_bringup.report <run>``
writes summary.json and the figures.
"""

from __future__ import annotations

from typing import Any

from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    OpaqueFunction,
    SetEnvironmentVariable,
    Shutdown,
    TimerAction,
)
from launch_ros.actions import Node


def _nodes(context: Any) -> list[Any]:
    from asv_bringup.mission import prepare_run

    conf = context.launch_configurations
    config = conf.get("config") or None
    workers = int(conf.get("workers") or 0)
    folder, resolved = prepare_run(
        preset=None if config else conf.get("preset") or None,
        config=config,
        runs_dir=conf.get("runs_dir") or "runs",
        overrides=[("asv_mission", "workers", workers)] if workers else [],
    )
    params = [str(folder.config)]
    namespaces = resolved.mission.namespaces
    print(f"[mission.launch.py] run folder {folder.path}, workers {list(namespaces)}")
    recorder = Node(
        package="asv_recording",
        executable="recorder_node",
        name="asv_recorder",
        parameters=params,
        output="screen",
    )
    pairs = []
    for namespace in namespaces:  # one simulator + controller per worker, in its namespace
        simulator = Node(
            package="asv_sim",
            executable="simulator_node",
            name="asv_simulator",
            namespace=namespace,
            parameters=params,
            output="screen",
        )
        controller = Node(
            package="asv_mpc_controller",
            executable="mpc_controller_node",
            name="asv_mpc_controller",
            namespace=namespace,
            parameters=params,
            output="screen",
        )
        pairs += [simulator, controller]
    learner = Node(
        package="asv_learner",
        executable="learner_node",
        name="asv_learner",
        parameters=params,
        output="screen",
        on_exit=Shutdown(reason="the learner finished"),
    )
    delay = float(conf.get("learner_delay") or 3.0)
    return [recorder, *pairs, TimerAction(period=delay, actions=[learner])]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription(
        [
            # default DDS discovery multicasts off the machine; keep it on this host
            SetEnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"),
            DeclareLaunchArgument("preset", default_value="quick", description="quick or paper"),
            DeclareLaunchArgument(
                "config", default_value="", description="params file (a run's config.yaml)"
            ),
            DeclareLaunchArgument("runs_dir", default_value="runs", description="run folders"),
            DeclareLaunchArgument(
                "workers",
                default_value="0",
                description="W simulator + controller pairs (0: the config's, else core count)",
            ),
            DeclareLaunchArgument(
                "learner_delay", default_value="3.0", description="s before the learner starts"
            ),
            OpaqueFunction(function=_nodes),
        ]
    )
