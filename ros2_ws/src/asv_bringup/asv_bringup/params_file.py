"""ROS ``--params-file`` YAML: reading, writing and the ``--set`` overrides of a run.

A preset (``config/presets/<name>.yaml``) and a run's ``config.yaml`` have one format, the
one ``--params-file`` reads: ``node_name: {ros__parameters: {...}}`` with one section per node
of ``asv_bringup.presets.NODES`` plus ``asv_mission`` (the runner's own settings). The worker
nodes (simulator, controller) are written as ``/**/asv_simulator``: rcl applies a plain
``asv_simulator`` key to the root namespace's node only, ``/**/`` to the node in every
namespace (``/worker_3/asv_simulator``, also one started by hand on another host with the
run's config.yaml); reading accepts either. In memory a file is ``{node: {dotted name:
value}}``.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from asv_bringup.presets import MISSION_NODE, NODES, ROS_PARAMETERS
from asv_common.config_io import ConfigError, params_file_node, read_yaml_mapping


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


def given_values(
    config_file: Path, overrides: list[tuple[str, str, Any]]
) -> dict[str, dict[str, Any]]:
    """The file's values with ``--set`` overrides applied (not yet validated)."""
    given = read_params_file(config_file)
    for node, param, value in overrides:
        given.setdefault(node, {})[param] = value
    return given


__all__ = [
    "flatten",
    "given_values",
    "nest",
    "parse_override",
    "read_params_file",
    "write_params_file",
]
