"""Mission presets and the run's node graph: which nodes a run starts, in which order, and
the parameters each node declares.

- ``NODES`` / ``start_order``: the recorder, the live view's bridge, the per-worker simulator
  and controller (managed: brought up by ``asv_bringup.managed``) and the learner;
- ``MissionConfig``: the runner's own settings (the ``asv_mission`` section);
- ``NODE_PARAMETERS``: per node its config dataclass (names, defaults, validation: the node's
  own), the parameters declared beside it (theta) and the files it loads;
- ``preset_names`` / ``preset_path``: the shipped presets (``config/presets/<name>.yaml``).

A preset and a run's ``config.yaml`` are ROS ``--params-file`` YAML
(``asv_bringup.params_file``); ``asv_bringup.resolution.resolve`` turns one into the exact,
validated parameters of a run.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from asv_common.config_io import (
    ConfigError,
    params_file_section_keys,
    require,
)

PACKAGE_DIR = Path(__file__).resolve().parent
PRESETS_DIR = PACKAGE_DIR / "config" / "presets"
MISSION_NODE = "asv_mission"
LEARNER, CONTROLLER = "asv_learner", "asv_mpc_controller"
# the managed nodes' ``autostart`` (asv_common.lifecycle.AUTOSTART; not imported: this module
# stays free of rclpy). The runner and the launch file set it false for their nodes, never
# config.yaml: a worker started by hand with a run's config.yaml configures itself
AUTOSTART_PARAMETER = "autostart"
ROS_PARAMETERS = "ros__parameters"


@dataclass(frozen=True)
class NodeSpec:
    """One node of the mission: its ROS name, and how it is started."""

    role: str
    name: str  # ROS node name = section of the params file
    package: str
    executable: str  # console script (ros2 run / launch)
    module: str  # python -m <module>
    per_worker: bool = False  # one per worker, in the worker's namespace
    # the MissionConfig flag that starts this node (None: always started), e.g. "live"
    switch: str | None = None
    # a lifecycle node (asv_common.lifecycle): the runner and the launch file start it with
    # autostart false and configure, then activate it (asv_bringup.managed)
    managed: bool = False

    def started(self, mission: MissionConfig) -> bool:
        """Whether a run with ``mission`` starts this node."""
        return self.switch is None or bool(getattr(mission, self.switch))

    def command(self, python: str, params_file: Path, namespace: str = "/") -> list[str]:
        """``python -m <module> --ros-args --params-file FILE`` (in ``namespace``; a managed
        node with ``-p autostart:=false``: it waits for its configure)."""
        argv = [python, "-m", self.module, "--ros-args", "--params-file", str(params_file)]
        if self.managed:
            argv += ["-p", f"{AUTOSTART_PARAMETER}:=false"]
        return argv if namespace in ("", "/") else [*argv, "-r", f"__ns:={namespace}"]

    @property
    def section(self) -> str:
        """The node's section key in a written params file (see the module docstring)."""
        return params_file_section_keys(self.name)[2] if self.per_worker else self.name


#: The mission's nodes in start order (the recorder first, so it sees episode 1 from step 0;
#: the live view's bridge, only with ``live``; the learner last, it starts the episodes, once
#: the managed nodes are configured and active). They are stopped in the reverse order.
NODES: tuple[NodeSpec, ...] = (
    NodeSpec(
        "recorder", "asv_recorder", "asv_recording", "recorder_node", "asv_recording.recorder_node"
    ),
    NodeSpec(
        "bridge",
        "asv_foxglove_bridge",
        "asv_live",
        "foxglove_bridge",
        "asv_live.bridge_node",
        switch="live",
    ),
    NodeSpec(
        "simulator",
        "asv_simulator",
        "asv_sim",
        "simulator_node",
        "asv_sim.simulator_node",
        per_worker=True,
        managed=True,
    ),
    NodeSpec(
        "controller",
        "asv_mpc_controller",
        "asv_mpc_controller",
        "mpc_controller_node",
        "asv_mpc_controller.controller_node",
        per_worker=True,
        managed=True,
    ),
    NodeSpec("learner", "asv_learner", "asv_learner", "learner_node", "asv_learner.learner_node"),
)
#: A worker's simulator and controller in one process (``MissionConfig.compose_workers``):
#: the same two nodes, composed on one context and executor (``asv_bringup.worker_process``).
COMPOSED_WORKER = NodeSpec(
    "worker",
    "asv_worker",
    "asv_bringup",
    "worker",
    "asv_bringup.worker_process",
    per_worker=True,
    managed=True,
)
NODE_BY_ROLE = {n.role: n for n in NODES}
WORKER_NODES = tuple(n for n in NODES if n.per_worker)
MANAGED_NODES = tuple(n for n in NODES if n.managed)


def start_order(mission: MissionConfig) -> list[tuple[NodeSpec, str]]:
    """(node, namespace) of every node a run with ``mission`` starts, in start order: the
    nodes ``NODES`` lists, those switched off left out, each worker's nodes together at the
    first per-worker node (worker 0's simulator and controller, then worker 1's, ...). The
    runner, its in-process mode and the launch file start them in this order (the learner,
    the last, once the others are up)."""
    out: list[tuple[NodeSpec, str]] = []
    for spec in NODES:
        if not spec.started(mission):
            continue
        if not spec.per_worker:
            out.append((spec, "/"))
        elif spec is WORKER_NODES[0]:
            out += [(w, ns) for ns in mission.local_namespaces for w in WORKER_NODES]
    return out


@dataclass(frozen=True)
class MissionConfig:
    """The runner's own settings (section ``asv_mission`` of the params file)."""

    preset: str = "custom"  # name used in the run folder
    # W: simulator + controller pairs (workers); 0 = the machine's core count (a run's
    # config.yaml holds the resolved number). 1: the single stack in the root namespace
    workers: int = 0
    startup_timeout: float = 120.0  # s until every node is up and the first state arrived
    stall_timeout: float = 60.0  # s without any state or learner status: stop, report a stall
    stop_timeout: float = 5.0  # s to wait after each of SIGINT, SIGTERM, SIGKILL
    figures: bool = True  # write the PNG figures after the run
    live: bool = False  # the live view: also start the Foxglove bridge (asv_foxglove_bridge)
    # each worker's simulator and controller in one process (asv_bringup.worker_process): the
    # state and the command stay in the process, ~2 ms less per step (docs/scaling.md); a
    # node that dies then takes its partner with it, and CPU and logs are per worker
    compose_workers: bool = False
    # of the W workers, the last R run on other hosts: started there by hand (python -m
    # asv_bringup.worker_process with this run's config.yaml, domain and namespace; the runner
    # prints the command), not by the runner, which waits for them like for its own
    # (startup_timeout) and never stops them (docs/scaling.md, "Workers on other hosts")
    remote_workers: int = 0

    def __post_init__(self) -> None:
        require(bool(self.preset.strip()), "preset", "must not be empty")
        require("/" not in self.preset, "preset", "must be a plain name (no /)")
        require(self.startup_timeout > 0.0, "startup_timeout", "must be > 0")
        require(self.stall_timeout > 0.0, "stall_timeout", "must be > 0")
        require(self.stop_timeout > 0.0, "stop_timeout", "must be > 0")
        require(0 <= self.workers <= 1024, "workers", "must be in [0, 1024] (0: core count)")
        require(self.remote_workers >= 0, "remote_workers", "must be >= 0")
        require(
            self.workers == 0 or self.remote_workers <= self.workers,
            "remote_workers",
            f"must be <= workers ({self.workers}): the remote ones are among the W workers",
        )

    def resolved(self) -> MissionConfig:
        """With ``workers`` 0 replaced by the machine's core count."""
        if self.workers:
            return self
        cores = max(1, os.cpu_count() or 1)
        return dataclasses.replace(self, workers=max(cores, self.remote_workers))

    @property
    def namespaces(self) -> tuple[str, ...]:
        """The workers' namespaces (``asv_common.workers.mission_namespaces``)."""
        from asv_common.workers import mission_namespaces

        return mission_namespaces(self.resolved().workers)

    @property
    def local_namespaces(self) -> tuple[str, ...]:
        """The namespaces of the workers the runner starts (all but the last
        ``remote_workers``)."""
        namespaces = self.namespaces
        return namespaces[: len(namespaces) - self.remote_workers]

    @property
    def remote_namespaces(self) -> tuple[str, ...]:
        """The namespaces of the workers started on other hosts (the last
        ``remote_workers``)."""
        namespaces = self.namespaces
        return namespaces[len(namespaces) - self.remote_workers :]


# --- the parameters each node declares -----------------------------------------------------
def _simulator_config() -> type[Any]:
    from asv_sim.sim_config import SimulatorConfig

    return SimulatorConfig


def _controller_config() -> type[Any]:
    from asv_mpc_controller.controller_config import ControllerConfig

    return ControllerConfig


def _recorder_config() -> type[Any]:
    from asv_recording.recorder_config import RecorderConfig

    return RecorderConfig


def _bridge_config() -> type[Any]:
    from asv_live.bridge_config import BridgeConfig

    return BridgeConfig


def _learner_config() -> type[Any]:
    from asv_learner.learner_node_config import LearnerNodeConfig

    return LearnerNodeConfig


def _check_learner_names(names: Iterable[str]) -> None:
    from asv_learner.learner_node_config import check_renamed

    check_renamed(names)


def theta_parameters() -> dict[str, Any]:
    """theta's parameters, declared outside the config dataclass: the learner's theta_0 (the
    run's start: the learner owns theta) and the controller's standalone theta."""
    from asv_mpc_controller.theta import THETA, THETA_0

    return THETA.to_parameters(THETA_0)


def check_theta(values: Mapping[str, Any]) -> None:
    from asv_mpc_controller.theta import THETA, validate_theta

    try:
        validate_theta(THETA.from_parameters(values))
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"theta: {exc}") from exc


def _shipped_scenario() -> Path:
    from asv_model.scenario import PACKAGE_DIR as MODEL_DIR

    return MODEL_DIR / "config" / "scenario_default.yaml"


def _shipped_vessel() -> Path:
    from asv_model.vessel import PACKAGE_DIR as MODEL_DIR

    return MODEL_DIR / "config" / "vessel_default.yaml"


def _shipped_mpc() -> Path:
    from asv_mpc_controller.mpc_config import PACKAGE_DIR as MPC_DIR

    return MPC_DIR / "config" / "mpc_default.yaml"


@dataclass(frozen=True)
class NodeParameters:
    """A node's declared parameters: its config dataclass (names, defaults, validation, the
    same ``asv_common.ros_params`` mapping the node uses) plus parameters declared beside it."""

    config_class: Callable[[], type[Any]]
    extra: Callable[[], dict[str, Any]] = dict
    check_extra: Callable[[Mapping[str, Any]], None] = lambda values: None
    # parameters naming a YAML the node loads, with the file that "" stands for
    files: Mapping[str, Callable[[], Path]] = field(default_factory=dict)
    # raises ConfigError for a parameter name of an earlier version, naming its new name
    check_names: Callable[[Iterable[str]], None] = lambda names: None

    def declared(self) -> dict[str, Any]:
        from asv_common.ros_params import parameter_fields

        out = {p.name: p.default for p in parameter_fields(self.config_class())}
        out.update(self.extra())
        return out

    def check(self, values: Mapping[str, Any]) -> Any:
        """The node's config dataclass built from ``values`` (validated), as the node builds
        it from its parameters; raises on a bad value."""
        from asv_common.ros_params import config_from_values, parameter_fields

        cls = self.config_class()
        config = config_from_values(cls, parameter_fields(cls), values)
        self.check_extra(values)
        return config


_MODEL_FILES = {"scenario_file": _shipped_scenario, "vessel_file": _shipped_vessel}
NODE_PARAMETERS: dict[str, NodeParameters] = {
    "asv_recorder": NodeParameters(_recorder_config),
    "asv_foxglove_bridge": NodeParameters(_bridge_config),
    "asv_simulator": NodeParameters(_simulator_config, files=_MODEL_FILES),
    "asv_mpc_controller": NodeParameters(
        _controller_config,
        theta_parameters,
        check_theta,
        files={**_MODEL_FILES, "mpc_file": _shipped_mpc},
    ),
    "asv_learner": NodeParameters(
        _learner_config,
        theta_parameters,
        check_theta,
        files={"vessel_file": _shipped_vessel},
        check_names=_check_learner_names,
    ),
}


def preset_names() -> list[str]:
    """The shipped presets (``config/presets/<name>.yaml``), sorted: the runner's ``--preset``
    and the launch file's ``preset`` argument take one of them."""
    return sorted(p.stem for p in PRESETS_DIR.glob("*.yaml"))


def preset_path(name: str) -> Path:
    path = PRESETS_DIR / f"{name}.yaml"
    if not path.is_file():
        raise ConfigError(f"unknown preset {name!r} (known: {', '.join(preset_names())})")
    return path


__all__ = [
    "AUTOSTART_PARAMETER",
    "COMPOSED_WORKER",
    "CONTROLLER",
    "LEARNER",
    "MANAGED_NODES",
    "MISSION_NODE",
    "NODES",
    "NODE_BY_ROLE",
    "NODE_PARAMETERS",
    "PRESETS_DIR",
    "ROS_PARAMETERS",
    "WORKER_NODES",
    "MissionConfig",
    "NodeParameters",
    "NodeSpec",
    "preset_names",
    "preset_path",
    "check_theta",
    "start_order",
    "theta_parameters",
]
