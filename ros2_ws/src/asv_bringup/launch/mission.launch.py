"""The mission with a full ROS 2 install (launch is not available from the PyPI wheels):

    ros2 launch asv_bringup mission.launch.py [preset:=quick|paper] [config:=FILE]
        [runs_dir:=runs] [workers:=W] [live:=true] [learner_delay:=3.0]

Starts the executables ``./asv mission`` starts, with the same parameter file: the run
folder and its ``config.yaml`` come from ``asv_bringup.mission.prepare_run`` (the runner's
own resolution of the preset), and every node gets ``--params-file <run>/config.yaml``.
``workers`` (default: the config's ``asv_mission.workers``, 0 = the machine's core count) is
W: one simulator and one controller per worker, in namespace ``/worker_i`` (the root
namespace when W = 1), as the runner starts them: the nodes, their packages, executables and
order are the runner's own list, ``asv_bringup.presets.NODES`` (``start_order``). ``live``
(default: the config's ``asv_mission.live``) also starts the live view's Foxglove bridge
(``asv_foxglove_bridge``, ws://127.0.0.1:8765 by default). The learner starts
``learner_delay`` s after the others (the runner instead waits until the recorder and
controller are subscribed); when it exits, the launch shuts down. There is no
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
    from asv_bringup.mission import live_url, prepare_run, write_live_layout
    from asv_bringup.presets import start_order

    conf = context.launch_configurations
    config = conf.get("config") or None
    workers = int(conf.get("workers") or 0)
    overrides: list[tuple[str, str, Any]] = []
    if workers:
        overrides.append(("asv_mission", "workers", workers))
    live = (conf.get("live") or "").lower()  # "": the config's asv_mission.live
    if live in ("true", "false"):
        overrides.append(("asv_mission", "live", live == "true"))
    folder, resolved = prepare_run(
        preset=None if config else conf.get("preset") or None,
        config=config,
        runs_dir=conf.get("runs_dir") or "runs",
        overrides=overrides,
    )
    params = [str(folder.config)]
    namespaces = resolved.mission.namespaces
    print(f"[mission.launch.py] run folder {folder.path}, workers {list(namespaces)}")

    def node(spec: Any, namespace: str | None = None, **extra: Any) -> Any:
        where = {} if namespace is None else {"namespace": namespace}
        return Node(
            package=spec.package,
            executable=spec.executable,
            name=spec.name,
            parameters=params,
            output="screen",
            **where,
            **extra,
        )

    # the runner's node list (asv_bringup.presets.NODES) in its start order: per-worker nodes
    # once per worker in its namespace, switched-off ones left out, the learner last and after
    # a delay
    started: list[Any] = []
    for spec, namespace in start_order(resolved.mission):
        if spec.per_worker:
            started.append(node(spec, namespace))
        elif spec.role == "learner":
            learner = node(spec, on_exit=Shutdown(reason="the learner finished"))
            delay = float(conf.get("learner_delay") or 3.0)
            started.append(TimerAction(period=delay, actions=[learner]))
        else:
            started.append(node(spec))
    if resolved.mission.live:
        layout = write_live_layout(folder, resolved)
        print(
            f"[mission.launch.py] live view: open {live_url(resolved)} in Foxglove, layout {layout}"
        )
    return started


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
                "live",
                default_value="",
                description="true/false: the live view's Foxglove bridge (default: the config's)",
            ),
            DeclareLaunchArgument(
                "learner_delay", default_value="3.0", description="s before the learner starts"
            ),
            OpaqueFunction(function=_nodes),
        ]
    )
