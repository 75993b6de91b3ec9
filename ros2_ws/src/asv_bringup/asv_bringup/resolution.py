"""A run's exact parameters: a preset or ``config.yaml`` (``asv_bringup.params_file``) with
the command line's overrides, resolved and validated before any process starts.

A preset only states what differs from the nodes' defaults; ``resolve`` turns it into the
complete parameter set of a run:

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

import shutil
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from asv_bringup.presets import (
    CONTROLLER,
    LEARNER,
    MISSION_NODE,
    NODE_PARAMETERS,
    NODES,
    MissionConfig,
    check_theta,
    theta_parameters,
)
from asv_common.config_io import ConfigError, from_mapping, to_mapping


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
    theta_0 = {name: learner.get(name, default) for name, default in theta_parameters().items()}
    try:
        check_theta(theta_0)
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


__all__ = ["ResolvedConfig", "mission_config", "resolve"]
