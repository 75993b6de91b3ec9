"""Frozen-dataclass configuration loading with validation (one source of truth for defaults).

Every config of the project is a frozen dataclass whose defaults are the project's defaults.
``from_mapping`` builds one from a (YAML-loaded) mapping, type-checking every field and naming
the offending field in the error; nested dataclasses and tuples of floats are supported.
"""

from __future__ import annotations

import dataclasses
import math
import types
import typing
from collections.abc import Mapping
from enum import Enum
from pathlib import Path
from typing import Any, TypeVar

import yaml

T = TypeVar("T")


class ConfigError(ValueError):
    """A configuration file or mapping is malformed; the message names the field."""


def _convert(value: Any, annotation: Any, where: str) -> Any:
    origin = typing.get_origin(annotation)
    args = typing.get_args(annotation)
    if annotation is Any:
        return value
    if origin in (typing.Union, types.UnionType):
        if value is None and type(None) in args:
            return None
        errors = []
        for arg in args:
            if arg is type(None):
                continue
            try:
                return _convert(value, arg, where)
            except ConfigError as exc:
                errors.append(str(exc))
        raise ConfigError("; ".join(errors) or f"{where}: invalid value {value!r}")
    if origin is typing.Literal:
        if value not in args:
            raise ConfigError(f"{where}: must be one of {list(args)}, got {value!r}")
        return value
    if isinstance(annotation, type) and issubclass(annotation, Enum):
        try:
            return annotation(value)
        except ValueError:
            choices = [m.value for m in annotation]
            raise ConfigError(f"{where}: must be one of {choices}, got {value!r}") from None
    if dataclasses.is_dataclass(annotation):
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping, got {type(value).__name__}")
        return from_mapping(annotation, value, where)
    if origin is tuple:
        if not isinstance(value, list | tuple):
            raise ConfigError(f"{where}: expected a list, got {type(value).__name__}")
        if len(args) == 2 and args[1] is Ellipsis:
            return tuple(_convert(v, args[0], f"{where}[{i}]") for i, v in enumerate(value))
        if len(value) != len(args):
            raise ConfigError(f"{where}: expected {len(args)} elements, got {len(value)}")
        pairs = enumerate(zip(value, args, strict=True))
        return tuple(_convert(v, a, f"{where}[{i}]") for i, (v, a) in pairs)
    if annotation is float:
        if isinstance(value, bool) or not isinstance(value, int | float):
            raise ConfigError(f"{where}: expected a number, got {value!r}")
        if not math.isfinite(float(value)):
            raise ConfigError(f"{where}: must be finite, got {value!r}")
        return float(value)
    if annotation is int:
        if isinstance(value, bool) or not isinstance(value, int):
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if annotation is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true/false, got {value!r}")
        return value
    if annotation is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    raise ConfigError(f"{where}: unsupported field type {annotation!r}")


def from_mapping(cls: type[T], data: Mapping[str, Any], where: str = "") -> T:
    """Build the frozen dataclass ``cls`` from ``data``; unknown or ill-typed fields raise."""
    if not isinstance(data, Mapping):
        raise ConfigError(f"{where or cls.__name__}: expected a mapping")
    hints = typing.get_type_hints(cls)
    fields = {f.name: f for f in dataclasses.fields(cls) if f.init}
    unknown = sorted(set(data) - set(fields))
    if unknown:
        raise ConfigError(f"{where or cls.__name__}: unknown field(s) {unknown}")
    missing = [
        name
        for name, f in fields.items()
        if name not in data
        and f.default is dataclasses.MISSING
        and f.default_factory is dataclasses.MISSING
    ]
    if missing:  # named here: the constructor's TypeError counts positional arguments
        raise ConfigError(f"{where or cls.__name__}: missing required field(s) {missing}")
    kwargs = {}
    for name, value in data.items():
        kwargs[name] = _convert(value, hints[name], f"{where}.{name}" if where else name)
    try:
        return cls(**kwargs)
    except ConfigError as exc:
        # a nested config's own validation names its field; say where it sits (learning: ...)
        if where and not str(exc).startswith(where):
            raise ConfigError(f"{where}: {exc}") from exc
        raise
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{where or cls.__name__}: {exc}") from exc


def read_yaml_mapping(path: str | Path, what: str = "a mapping") -> Mapping[str, Any]:
    """The top-level mapping of a YAML file (an empty file is ``{}``); unreadable, invalid or
    non-mapping content raises ConfigError naming the file."""
    path = Path(path)
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read: {exc}") from exc
    except yaml.YAMLError as exc:
        raise ConfigError(f"{path}: not valid YAML: {exc}") from exc
    data = {} if data is None else data
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path}: expected {what} at the top level")
    return data


def load_yaml(cls: type[T], path: str | Path) -> T:
    """Load ``cls`` from a YAML file; errors name the file and the field."""
    path = Path(path)
    data = read_yaml_mapping(path)
    try:
        return from_mapping(cls, data)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from exc


def params_file_section_keys(node: str) -> tuple[str, str, str]:
    """The keys of a ``--params-file`` section that rcl applies to node ``node``: ``node`` and
    ``/node`` (the node in the root namespace only) and ``/**/node`` (in any namespace, e.g. a
    worker's ``/worker_3/node``; measured with rclpy: ``node`` does not match
    ``/worker_3/node``)."""
    return node, "/" + node, "/**/" + node


def params_file_node(key: str) -> str:
    """The node name a section key of a params file addresses (``/**/asv_simulator``,
    ``/asv_simulator`` and ``asv_simulator`` are all ``asv_simulator``; ``/**`` stays)."""
    if key == "/**":
        return key
    for prefix in ("/**/", "/"):
        if key.startswith(prefix):
            return key[len(prefix) :]
    return key


def params_file_section(data: Mapping[str, Any], node: str) -> Mapping[str, Any] | None:
    """The ``ros__parameters`` of node ``node`` in a loaded params file (under any key of
    ``params_file_section_keys``), or None."""
    for key in params_file_section_keys(node):
        entry = data.get(key)
        if isinstance(entry, Mapping) and isinstance(entry.get("ros__parameters"), Mapping):
            return entry["ros__parameters"]
    return None


def to_mapping(obj: Any) -> Any:
    """Inverse of ``from_mapping``: plain dicts/lists suitable for YAML/JSON."""
    if dataclasses.is_dataclass(obj):
        return {f.name: to_mapping(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple | list):
        return [to_mapping(v) for v in obj]
    if isinstance(obj, Enum):
        return obj.value
    return obj


def parameter_meta(description: str, read_only: bool = True, **extra: Any) -> dict[str, Any]:
    """Metadata of a config field for its ROS parameter (`ros_params.ConfigParameters`):
    description, read-only (the default), and extras such as ``range=(lo, hi)``."""
    return {"description": description, "read_only": read_only, **extra}


def require(condition: bool, field: str, message: str) -> None:
    """Validation helper for ``__post_init__``: raise ConfigError naming ``field``."""
    if not condition:
        raise ConfigError(f"{field}: {message}")


def config_path(package_dir: Path, name: str) -> Path:
    """Path of a YAML file shipped in a package's ``config`` folder."""
    path = package_dir / "config" / name
    if not path.exists():
        raise ConfigError(f"no shipped config {name!r} in {package_dir / 'config'}")
    return path
