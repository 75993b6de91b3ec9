"""Mission presets: ROS ``--params-file`` YAML, resolved to the exact parameters of a run.

A preset (``config/presets/<name>.yaml``) and a run's ``config.yaml`` have one format, the
one ``--params-file`` reads: ``node_name: {ros__parameters: {...}}`` with one section per node
of ``NODES`` plus ``asv_mission`` (the runner's own settings, ``MissionConfig``). The worker
nodes (simulator, controller) are written as ``/**/asv_simulator``: rcl applies a plain
``asv_simulator`` key to the root namespace's node only, ``/**/`` to the node in every
namespace (``/worker_3/asv_simulator``, also one started by hand on another host with the
run's config.yaml); reading accepts either. A preset only states what differs from the
nodes' defaults; ``resolve`` turns it into the complete parameter set of a run:

- every declared parameter of every node, defaults filled in from the node's config
  dataclass (the single source of the defaults) and validated by it, so a typo or a bad
  value fails before any process starts, naming node and parameter;
- the files the nodes load (scenario, vessel, MPC YAML; "" = the shipped default) copied
  into ``<run>/inputs/`` and the parameters pointed at the copies;
- the run-specific values (recorder run folder, learner checkpoint, exit when done);
- the workers: ``asv_mission.workers`` (W; 0 = the machine's core count, written resolved) is
  the one place W is stated; the learner's, the recorder's and the bridge's ``workers``
  (namespaces) are derived from it (``asv_common.workers.mission_namespaces``);
- theta: the learner owns it. theta_0 is stated on ``asv_learner`` (``theta_l`` ...
  ``theta_g``), the controllers' theta is derived from it, and the learner's ``vessel_file``
  (theta's normalised coordinates) is the controller's unless stated (then they must match).

Every node of ``NODES`` has its section, also one that this run does not start (the live
view's bridge without ``asv_mission.live``), so a run's ``config.yaml`` reruns with the live
view switched on as it is.

``<run>/config.yaml`` is the result; ``--config <run>/config.yaml`` reruns it exactly.
"""

from __future__ import annotations

import dataclasses
import os
import shutil
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from asv_common.config_io import (
    ConfigError,
    from_mapping,
    params_file_node,
    params_file_section_keys,
    read_yaml_mapping,
    require,
    to_mapping,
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


def _theta_parameters() -> dict[str, Any]:
    """theta's parameters, declared outside the config dataclass: the learner's theta_0 (the
    run's start: the learner owns theta) and the controller's standalone theta."""
    from asv_mpc_controller.theta import THETA, THETA_0

    return THETA.to_parameters(THETA_0)


def _check_theta(values: Mapping[str, Any]) -> None:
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
        _theta_parameters,
        _check_theta,
        files={**_MODEL_FILES, "mpc_file": _shipped_mpc},
    ),
    "asv_learner": NodeParameters(
        _learner_config,
        _theta_parameters,
        _check_theta,
        files={"vessel_file": _shipped_vessel},
        check_names=_check_learner_names,
    ),
}


# --- params-file I/O -----------------------------------------------------------------------
def flatten(tree: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested parameter maps to dotted names (``exploration: {seed: 1}``: ``exploration.seed``)."""
    out: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            out.update(flatten(value, name + "."))
        else:
            out[name] = value
    return out


def nest(flat: Mapping[str, Any]) -> dict[str, Any]:
    """Inverse of ``flatten`` (the params-file form rcl reads for dotted names)."""
    out: dict[str, Any] = {}
    for name, value in flat.items():
        *parents, leaf = name.split(".")
        target = out
        for key in parents:
            target = target.setdefault(key, {})
        target[leaf] = value
    return out


def read_params_file(path: str | Path) -> dict[str, dict[str, Any]]:
    """``{node: {dotted parameter: value}}`` of a ``--params-file`` YAML (sections checked)."""
    path = Path(path)
    data = read_yaml_mapping(path, "node sections")
    known = [MISSION_NODE, *(n.name for n in NODES)]
    out: dict[str, dict[str, Any]] = {}
    for key, section in data.items():
        node = params_file_node(str(key))
        if node not in known:
            raise ConfigError(f"{path}: unknown node section {key!r} (known: {known})")
        if node in out:
            raise ConfigError(f"{path}: two sections for node {node!r}")
        if not isinstance(section, Mapping) or set(section) - {ROS_PARAMETERS}:
            raise ConfigError(f"{path}: {node}: expected only a '{ROS_PARAMETERS}' mapping")
        params = section.get(ROS_PARAMETERS) or {}
        if not isinstance(params, Mapping):
            raise ConfigError(f"{path}: {node}.{ROS_PARAMETERS}: expected a mapping")
        out[node] = flatten(params)
    return out


def write_params_file(path: Path, params: Mapping[str, Mapping[str, Any]], header: str) -> Path:
    """Write ``{node: {dotted: value}}`` as a ``--params-file`` YAML (nested names; the
    worker nodes' sections as ``/**/<node>``, see the module docstring)."""
    keys = {n.name: n.section for n in NODES}
    doc = {keys.get(node, node): {ROS_PARAMETERS: nest(values)} for node, values in params.items()}
    comment = "".join(f"# {line}\n" for line in header.splitlines())
    path.write_text(comment + yaml.dump(doc, Dumper=_ParamsDumper, sort_keys=False, width=100))
    return path


class _ParamsDumper(yaml.SafeDumper):
    """Block mappings (one parameter a line), flow sequences (an array on its line), no
    anchors or aliases (rcl's parser refuses them: "Will not support aliasing")."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


_ParamsDumper.add_representer(
    list, lambda dumper, data: dumper.represent_sequence("tag:yaml.org,2002:seq", data, True)
)


def preset_names() -> list[str]:
    """The shipped presets (``config/presets/<name>.yaml``), sorted: the runner's ``--preset``
    and the launch file's ``preset`` argument take one of them."""
    return sorted(p.stem for p in PRESETS_DIR.glob("*.yaml"))


def preset_path(name: str) -> Path:
    path = PRESETS_DIR / f"{name}.yaml"
    if not path.is_file():
        raise ConfigError(f"unknown preset {name!r} (known: {', '.join(preset_names())})")
    return path


def parse_override(text: str) -> tuple[str, str, Any]:
    """``NODE.PARAM=VALUE`` (VALUE parsed as YAML) -> (node, dotted param, value)."""
    target, sep, raw = text.partition("=")
    node, dot, param = target.partition(".")
    if not sep or not dot or not node or not param:
        raise ConfigError(f"--set {text!r}: expected NODE.PARAM=VALUE")
    try:
        value = yaml.safe_load(raw)
    except yaml.YAMLError as exc:
        raise ConfigError(f"--set {text!r}: value is not valid YAML: {exc}") from exc
    return node, param, value


# --- resolution ----------------------------------------------------------------------------
@dataclass(frozen=True)
class ResolvedConfig:
    mission: MissionConfig
    params: dict[str, dict[str, Any]]  # every node's complete parameters (dotted names)
    inputs: dict[str, str]  # copied file (in the run folder) -> where it came from
    # every node's config dataclass, built and validated from ``params`` as the node builds
    # it: what the runner reads (the typed views below); ``params`` is what it writes
    configs: dict[str, Any] = field(default_factory=dict)

    @property
    def simulator(self) -> Any:  # asv_sim.sim_config.SimulatorConfig
        return self.configs["asv_simulator"]

    @property
    def controller(self) -> Any:  # asv_mpc_controller.controller_config.ControllerConfig
        return self.configs["asv_mpc_controller"]

    @property
    def recorder(self) -> Any:  # asv_recording.recorder_config.RecorderConfig
        return self.configs["asv_recorder"]

    @property
    def bridge(self) -> Any:  # asv_live.bridge_config.BridgeConfig
        return self.configs["asv_foxglove_bridge"]

    @property
    def learner(self) -> Any:  # asv_learner.learner_node_config.LearnerNodeConfig
        return self.configs["asv_learner"]


def mission_config(values: Mapping[str, Any]) -> MissionConfig:
    try:
        return from_mapping(MissionConfig, dict(values))
    except ConfigError as exc:
        raise ConfigError(f"{MISSION_NODE}: {exc}") from exc


def _resolve_file(value: Any, shipped: Path, base: Path) -> Path:
    if not isinstance(value, str):
        raise ConfigError(f"expected a file name, got {value!r}")
    if not value:
        return shipped
    path = Path(value).expanduser()
    for candidate in [path] if path.is_absolute() else [base / path, Path.cwd() / path]:
        if candidate.is_file():
            return candidate.resolve()
    raise ConfigError(f"file {value!r} not found (relative names: to {base} or the cwd)")


class _InputCopies:
    """Copies of the nodes' input files in ``<run>/inputs`` (one per distinct source)."""

    def __init__(self, folder: Path) -> None:
        self.folder = folder
        self.by_source: dict[Path, Path] = {}

    def copy(self, source: Path) -> Path:
        if source in self.by_source:
            return self.by_source[source]
        self.folder.mkdir(parents=True, exist_ok=True)
        target, n = self.folder / source.name, 0
        while target.exists():
            n += 1
            target = self.folder / f"{source.stem}-{n}{source.suffix}"
        shutil.copyfile(source, target)
        self.by_source[source] = target
        return target


def resolve(
    given: Mapping[str, Mapping[str, Any]],
    *,
    base: Path,
    run_specific: Mapping[str, Mapping[str, Any]],
    inputs_dir: Path | None,
) -> ResolvedConfig:
    """The complete, validated parameters of a run (see the module docstring).

    ``given``: the preset/config file's values with the command-line overrides applied;
    ``base``: folder relative file names resolve against (the config file's);
    ``run_specific``: values the runner sets for this run (win over ``given``);
    ``inputs_dir``: where the loaded files are copied (None: no copies, paths resolved only).
    """
    unknown = sorted(set(given) - {MISSION_NODE, *NODE_PARAMETERS})
    if unknown:
        raise ConfigError(f"unknown node(s) {unknown} (known: {[n.name for n in NODES]})")
    mission = mission_config(given.get(MISSION_NODE, {})).resolved()
    copies = _InputCopies(inputs_dir) if inputs_dir is not None else None
    params: dict[str, dict[str, Any]] = {MISSION_NODE: to_mapping(mission)}
    configs: dict[str, Any] = {}
    inputs: dict[str, str] = {}
    given = _learner_vessel(given)
    derived = _derived_from_mission(mission)
    from_learner = _derived_from_learner(
        {**given.get(LEARNER, {}), **run_specific.get(LEARNER, {})}
    )
    for name, value in from_learner.items():
        derived.setdefault(CONTROLLER, {})[name] = (
            value,
            f"{LEARNER}.{name} (theta_0: the learner owns theta)",
        )
    for spec in NODES:
        node = NODE_PARAMETERS[spec.name]
        declared = node.declared()
        values = {**declared}
        stated = {**given.get(spec.name, {}), **run_specific.get(spec.name, {})}
        try:
            node.check_names(stated)
        except ConfigError as exc:
            raise ConfigError(f"{spec.name}: {exc}") from exc
        typos = sorted(set(stated) - set(declared))
        if typos:
            raise ConfigError(
                f"{spec.name}: unknown parameter(s) {typos} (declared: {sorted(declared)})"
            )
        fixed = derived.get(spec.name, {})
        for name, (value, source) in fixed.items():
            if name in stated and _differ(stated[name], value):
                raise ConfigError(
                    f"{spec.name}.{name}: derived from {source}: {list(value)}, got "
                    f"{stated[name]!r}; set {source.split(' ')[0]} instead"
                )
        values.update(stated)
        values.update({name: value for name, (value, _) in fixed.items()})
        for name, shipped in node.files.items():
            try:
                source = _resolve_file(values[name], shipped(), base)
            except ConfigError as exc:
                raise ConfigError(f"{spec.name}.{name}: {exc}") from exc
            target = copies.copy(source) if copies is not None else source
            inputs[str(target)] = str(source)
            values[name] = str(target)
        try:
            configs[spec.name] = node.check(values)
        except ValueError as exc:  # ConfigError, or a node's own validation error
            raise ConfigError(f"{spec.name}: {exc}") from exc
        # rcl cannot infer a type from [] in a params file: leave those at their default
        params[spec.name] = {
            k: _as_declared_type(v, declared.get(k)) for k, v in values.items() if v != []
        }
    if params[LEARNER]["vessel_file"] != params[CONTROLLER]["vessel_file"]:
        raise ConfigError(
            f"{LEARNER}.vessel_file {params[LEARNER]['vessel_file']} is not "
            f"{CONTROLLER}.vessel_file {params[CONTROLLER]['vessel_file']}: theta's normalised "
            "coordinates are the vessel's; state the vessel on the controller (the learner "
            "takes it) or the same file on both"
        )
    return ResolvedConfig(mission, params, inputs, configs)


def _differ(stated: Any, value: Any) -> bool:
    """A stated list differs from a derived one (numbers compared as numbers: 1 is 1.0)."""
    try:
        return [float(v) for v in stated] != [float(v) for v in value]
    except (TypeError, ValueError):
        return list(stated) != list(value) if isinstance(stated, list | tuple) else True


def _learner_vessel(given: Mapping[str, Mapping[str, Any]]) -> dict[str, dict[str, Any]]:
    """``given`` with the learner's vessel_file taken from the controller's when only the
    controller states one: theta's coordinates are the run's vessel's."""
    out = {node: dict(values) for node, values in given.items()}
    controller, learner = out.get(CONTROLLER, {}), out.setdefault(LEARNER, {})
    if "vessel_file" in controller and "vessel_file" not in learner:
        learner["vessel_file"] = controller["vessel_file"]
    return out


def _derived_from_learner(learner: Mapping[str, Any]) -> dict[str, Any]:
    """The controllers' theta in a run: the learner's theta_0 (its stated parts, THETA_0 for
    the rest), so every controller starts with the theta the learner starts from."""
    theta_0 = {name: learner.get(name, default) for name, default in _theta_parameters().items()}
    try:
        _check_theta(theta_0)
    except ConfigError as exc:
        raise ConfigError(f"{LEARNER}: {exc}") from exc
    return {name: list(value) for name, value in theta_0.items()}


def _as_declared_type(value: Any, default: Any) -> Any:
    """A whole number where the parameter is a double (YAML ``0`` for ``0.0``; a double
    array given as integers) written as the double the node declares: rcl refuses an
    INTEGER for a DOUBLE parameter and the node would exit at start."""

    def is_int(v: Any) -> bool:
        return isinstance(v, int) and not isinstance(v, bool)

    if isinstance(default, float) and is_int(value):
        return float(value)
    if (
        isinstance(default, list | tuple)
        and default
        and all(isinstance(d, float) for d in default)
        and isinstance(value, list | tuple)
        and all(is_int(v) or isinstance(v, float) for v in value)
    ):
        return [float(v) for v in value]
    return value


def _derived_from_mission(mission: MissionConfig) -> dict[str, dict[str, tuple[Any, str]]]:
    """What the runner's settings fix in the nodes' parameters, with where it comes from: the
    workers' namespaces the learner dispatches to, the recorder records and the bridge
    forwards."""
    namespaces = list(mission.namespaces)
    source = f"{MISSION_NODE}.workers (--workers; W = {mission.workers})"
    return {
        node: {"workers": (namespaces, source)}
        for node in (LEARNER, "asv_recorder", "asv_foxglove_bridge")
    }


def given_values(
    config_file: Path, overrides: list[tuple[str, str, Any]]
) -> dict[str, dict[str, Any]]:
    """The file's values with ``--set`` overrides applied (not yet validated)."""
    given = read_params_file(config_file)
    for node, param, value in overrides:
        given.setdefault(node, {})[param] = value
    return given


__all__ = [
    "COMPOSED_WORKER",
    "WORKER_NODES",
    "MANAGED_NODES",
    "AUTOSTART_PARAMETER",
    "MISSION_NODE",
    "NODES",
    "NODE_BY_ROLE",
    "NODE_PARAMETERS",
    "PRESETS_DIR",
    "preset_names",
    "MissionConfig",
    "NodeSpec",
    "ResolvedConfig",
    "flatten",
    "given_values",
    "mission_config",
    "nest",
    "parse_override",
    "preset_path",
    "read_params_file",
    "resolve",
    "start_order",
    "write_params_file",
]
