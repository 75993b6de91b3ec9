"""The mission with a full ROS 2 install (launch is not available from the PyPI wheels):

    ros2 launch asv_bringup mission.launch.py [preset:=quick|parameter_space|paper|paper_whitened]
        [config:=FILE] [runs_dir:=runs] [workers:=W] [live:=true]

Starts the executables ``./asv mission`` starts, with the same parameter file: the run
folder and its ``config.yaml`` come from ``asv_bringup.mission_prepare.prepare_run`` (the runner's
own resolution of the preset), and every node gets ``--params-file <run>/config.yaml``.
``workers`` (default: the config's ``asv_mission.workers``, 0 = the machine's core count) is
W: one simulator and one controller per worker, in namespace ``/worker_i`` (the root
namespace when W = 1), as the runner starts them: the nodes, their packages, executables and
order are the runner's own list, ``asv_bringup.presets.NODES`` (``start_order``). ``live``
(default: the config's ``asv_mission.live``) also starts the live view's Foxglove bridge
(``asv_foxglove_bridge``, ws://127.0.0.1:8765 by default).

Managed bring-up, on events only (no timer), by the runner's own code: the simulators and
controllers are started with ``autostart: false`` (they wait unconfigured) and beside them
the bring-up executable ``bring_up`` of this package (``asv_bringup.bring_up``: the runner's
``asv_bringup.managed.BringUp``, with its recovery of a lost lifecycle answer or event),
given their names and ``asv_mission.startup_timeout``. It configures every one, then
activates every one, and exits. Its exit is the event: 0, every one is ``active``, and the
ROS graph is watched (``asv_bringup.mission_graph.graph_missing``, the runner's own condition,
through launch_ros's node: the recorder subscribed to every topic it records, each controller
to its state, each simulator's reset service offered) and the learner starts once nothing is
missing -- no log line is waited for, so any ``RCUTILS_CONSOLE_OUTPUT_FORMAT`` works. Still
missing after ``asv_mission.startup_timeout`` s: the launch shuts down naming what. Non-zero,
the launch shuts down with the reason the executable printed, as the runner words it: a node
whose configure (or activate) failed, with its name and the ``configure failed: <reason>`` it
logged (``bring-up stopped: /asv_mpc_controller failed to configure: ...``; the executable
reads it from ``/rosout``, whatever the console format; without one, "no reason given (see
its log)"), or what it still waited for after the timeout (``startup: still waiting for
...``). A node that exits before the learner started shuts the launch down with its name and
exit code (the runner's "a node died"); later, the recorder or a node of the single stack
(W = 1) shuts it down too, a worker's node with W > 1 only loses that worker (the learner runs
its episodes elsewhere), the bridge only the live view. When the learner exits, the launch
shuts down. There is no progress bar, stall watch or report here: afterwards,
``python -m asv_bringup.report <run>`` writes summary.json and the figures.
"""

from __future__ import annotations

import asyncio
import time
from collections.abc import Callable
from typing import Any

from launch import LaunchDescription
from launch.actions import (
    DeclareLaunchArgument,
    LogInfo,
    OpaqueCoroutine,
    OpaqueFunction,
    RegisterEventHandler,
    SetEnvironmentVariable,
    Shutdown,
)
from launch.event_handlers import OnExecutionComplete, OnProcessExit, OnProcessIO
from launch_ros.actions import Node
from launch_ros.ros_adapters import get_ros_node

from asv_bringup.mission_graph import graph_missing
from asv_bringup.mission_prepare import DEFAULT_PRESET
from asv_bringup.presets import preset_names

#: s between two looks at the ROS graph while waiting for the nodes' endpoints
GRAPH_POLL = 0.2
#: the bring-up executable of this package (console script of ``asv_bringup.bring_up``)
BRING_UP_EXECUTABLE = "bring_up"


def _nodes(context: Any) -> list[Any]:
    from asv_bringup.mission_prepare import live_url, prepare_run, write_live_layout
    from asv_bringup.presets import AUTOSTART_PARAMETER, start_order
    from asv_common.workers import join_name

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
    if resolved.mission.compose_workers:  # the Node action's name would rename both nodes
        raise RuntimeError(
            "asv_mission.compose_workers: the launch file starts each node as its own process; "
            "compose the workers with ./asv mission --compose-workers"
        )
    params = [str(folder.config)]
    namespaces = resolved.mission.namespaces
    print(f"[mission.launch.py] run folder {folder.path}, workers {list(namespaces)}")

    def node(spec: Any, namespace: str = "/", **extra: Any) -> Any:
        where = {} if namespace == "/" else {"namespace": namespace}
        # a managed node waits unconfigured for the bring-up executable's transitions
        waits = [{AUTOSTART_PARAMETER: False}] if spec.managed else []
        return Node(
            package=spec.package,
            executable=spec.executable,
            name=spec.name,
            output="screen",
            parameters=[*params, *waits],
            **where,
            **extra,
        )

    # the runner's node list (asv_bringup.presets.NODES) in its start order: per-worker nodes
    # once per worker in its namespace, switched-off ones left out, the learner last (started
    # once the bring-up below is done)
    started: list[Any] = []
    managed: dict[str, Any] = {}  # fully qualified name -> Node action
    unmanaged: dict[str, tuple[str, Any]] = {}  # name -> (role, Node action): recorder, bridge
    learner = None
    for spec, namespace in start_order(resolved.mission):
        if spec.role == "learner":
            learner = node(spec, on_exit=Shutdown(reason="the learner finished"))
            continue
        action = node(spec, namespace)
        started.append(action)
        if spec.managed:
            managed[join_name(namespace, spec.name)] = action
        else:
            unmanaged[join_name(namespace, spec.name)] = (spec.role, action)
    if resolved.mission.live:
        layout = write_live_layout(folder, resolved)
        print(
            f"[mission.launch.py] live view: open {live_url(resolved)} in Foxglove, layout {layout}"
        )
    timeout = resolved.mission.startup_timeout
    bring_up = Node(
        package="asv_bringup",
        executable=BRING_UP_EXECUTABLE,
        arguments=[*managed, "--timeout", str(timeout)],
        output="screen",
    )

    def missing(node: Any) -> list[str]:
        return graph_missing(node, resolved, namespaces, live=resolved.mission.live)

    # the handlers first: registered before any process can start or print
    run = Run()
    handlers = _bring_up(bring_up, learner, missing, timeout, run)
    handlers += _on_exits(managed, unmanaged, len(namespaces), run)
    return [*handlers, *started, bring_up]


class Run:
    """What one launch's handlers share: whether the learner was started."""

    def __init__(self) -> None:
        self.learner_started = False


def _wait_for_graph(
    missing: Callable[[Any], list[str]], timeout: float, outcome: dict[str, list[str]]
) -> Any:
    """A coroutine action: poll the ROS graph (launch_ros's node) until nothing is missing or
    ``timeout`` s passed; ``outcome["missing"]`` is then what still was (empty: ready)."""

    async def wait(context: Any) -> None:
        node = get_ros_node(context)
        deadline = time.monotonic() + timeout
        while True:
            now_missing = missing(node)
            if not now_missing or time.monotonic() > deadline:
                outcome["missing"] = now_missing
                return
            await asyncio.sleep(GRAPH_POLL)

    return OpaqueCoroutine(coroutine=wait)


def _bring_up(
    bring_up: Any,
    learner: Any,
    missing: Callable[[Any], list[str]],
    timeout: float,
    run: Run,
) -> list[Any]:
    """The event handlers of the managed bring-up (module docstring): the bring-up
    executable's exit, then the graph wait's completion."""
    from asv_bringup.bring_up import NAME, failure_in_output

    outcome: dict[str, list[str]] = {}
    graph = _wait_for_graph(missing, timeout, outcome)
    errors: list[bytes] = []  # the bring-up's stderr: its failure line is read at its exit

    def on_stderr(event: Any) -> None:
        errors.append(event.text)

    def exited(event: Any, context: Any) -> list[Any] | None:
        if getattr(context, "is_shutdown", False):  # stopped by the shutdown itself
            return None
        code = getattr(event, "returncode", None)
        if code == 0:
            return [LogInfo(msg="[mission.launch.py] every managed node active: the graph"), graph]
        why = failure_in_output(b"".join(errors))
        return [Shutdown(reason=why or f"bring-up stopped: {NAME} exited with code {code}")]

    def graph_checked(event: Any, context: Any) -> list[Any] | None:
        if "missing" not in outcome:  # cancelled (the launch is shutting down)
            return None
        if outcome["missing"]:
            waiting = ", ".join(outcome["missing"])
            return [Shutdown(reason=f"startup: still waiting for {waiting}")]
        run.learner_started = True
        return [LogInfo(msg="[mission.launch.py] every node up: the learner starts"), learner]

    handlers = [
        OnProcessIO(target_action=bring_up, on_stderr=on_stderr),
        OnProcessExit(target_action=bring_up, on_exit=exited),
        OnExecutionComplete(target_action=graph, on_completion=graph_checked),
    ]
    return [RegisterEventHandler(h) for h in handlers]


def _on_exits(
    managed: dict[str, Any], others: dict[str, tuple[str, Any]], workers: int, run: Run
) -> list[Any]:
    """A node's process that exits: before the learner started, the launch shuts down with
    its name and exit code; later, see the module docstring."""

    def exited(name: str, role: str) -> Callable[[Any, Any], list[Any] | None]:
        def on_exit(event: Any, context: Any) -> list[Any] | None:
            if getattr(context, "is_shutdown", False):  # stopped by the shutdown itself
                return None
            how = f"exited with code {getattr(event, 'returncode', None)}"
            if not run.learner_started:
                return [Shutdown(reason=f"bring-up stopped: {name} {how}")]
            if role == "bridge":
                return [LogInfo(msg=f"[mission.launch.py] {name} {how}: live view lost")]
            if role == "worker" and workers > 1:
                return [
                    LogInfo(
                        msg=f"[mission.launch.py] {name} {how}: its worker is lost, the learner "
                        "runs its episodes on the others"
                    )
                ]
            return [Shutdown(reason=f"{name} {how}")]

        return on_exit

    roles = {**{n: "worker" for n in managed}, **{n: r for n, (r, _) in others.items()}}
    actions = {**managed, **{n: a for n, (_, a) in others.items()}}
    return [
        RegisterEventHandler(OnProcessExit(target_action=action, on_exit=exited(name, roles[name])))
        for name, action in actions.items()
    ]


def generate_launch_description() -> LaunchDescription:
    return LaunchDescription(
        [
            # default DDS discovery multicasts off the machine; keep it on this host
            SetEnvironmentVariable("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"),
            DeclareLaunchArgument(
                "preset",
                default_value=DEFAULT_PRESET,
                choices=preset_names(),
                description="a shipped preset (asv_bringup/config/presets)",
            ),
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
            OpaqueFunction(function=_nodes),
        ]
    )
