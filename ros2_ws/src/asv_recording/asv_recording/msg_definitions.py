"""Full ros2msg definition text of a message type, as rosbag2 stores it in an MCAP schema.

The text is the type's installed ``.msg`` file, then for every dependency (depth-first,
each once) a line of 80 ``=``, a line ``MSG: pkg/Type`` and that type's ``.msg`` text. The
``.msg`` files are read from ``share/<pkg>/msg/`` of the ament index (AMENT_PREFIX_PATH) or,
without one, of the running interpreter's prefix (the venv). ROS-free (no rclpy import).
"""

from __future__ import annotations

import functools
import importlib
import os
import re
import sys
from pathlib import Path
from typing import Any

SEPARATOR = "=" * 80
PRIMITIVES = frozenset(
    "bool byte char float32 float64 int8 uint8 int16 uint16 int32 uint32 int64 uint64 "
    "string wstring".split()
)
_NAME = re.compile(r"^([A-Za-z][A-Za-z0-9_]*)/(?:msg/)?([A-Za-z][A-Za-z0-9_]*)$")


class MessageDefinitionError(LookupError):
    """A type name is malformed or its .msg file cannot be found."""


def split_type(name: str) -> tuple[str, str]:
    """``pkg/msg/Type`` or ``pkg/Type`` -> (pkg, Type)."""
    match = _NAME.match(name.strip())
    if match is None:
        raise MessageDefinitionError(f"not a message type name (pkg/msg/Type): {name!r}")
    return match.group(1), match.group(2)


def type_name(msg_type: Any) -> str:
    """``pkg/msg/Type`` of a generated message class (or of an instance)."""
    cls = msg_type if isinstance(msg_type, type) else type(msg_type)
    return f"{cls.__module__.split('.')[0]}/msg/{cls.__name__}"


def import_type(name: str) -> type:
    """The generated Python class of ``pkg/msg/Type``."""
    pkg, msg = split_type(name)
    try:
        return getattr(importlib.import_module(f"{pkg}.msg"), msg)
    except (ImportError, AttributeError) as exc:
        raise MessageDefinitionError(f"cannot import message type {name!r}: {exc}") from exc


def _share_dirs(pkg: str) -> list[Path]:
    dirs: list[Path] = []
    if os.environ.get("AMENT_PREFIX_PATH"):
        try:
            from ament_index_python.packages import get_package_share_directory

            dirs.append(Path(get_package_share_directory(pkg)))
        except (ImportError, LookupError, OSError, ValueError):
            pass
        prefixes = os.environ["AMENT_PREFIX_PATH"].split(os.pathsep)
        dirs += [Path(p) / "share" / pkg for p in prefixes if p]
    dirs.append(Path(sys.prefix) / "share" / pkg)
    return dirs


@functools.cache
def msg_text(name: str) -> str:
    """The installed ``.msg`` text of ``name``."""
    pkg, msg = split_type(name)
    tried = []
    for share in _share_dirs(pkg):
        path = share / "msg" / f"{msg}.msg"
        if path.is_file():
            return path.read_text(encoding="utf-8")
        tried.append(str(path))
    raise MessageDefinitionError(f"no .msg file for {pkg}/{msg}; looked at {tried}")


def field_types(text: str, pkg: str) -> list[str]:
    """Non-primitive field types (``pkg/Type``) of a .msg text, in order, with repeats."""
    out = []
    for line in text.splitlines():
        line = line.split("#", 1)[0].strip()
        if not line:
            continue
        base = line.split()[0]
        base = re.sub(r"\[[^\]]*\]$", "", base)  # arrays: T[], T[3], T[<=3]
        base = base.split("<=", 1)[0]  # bounded strings: string<=10
        if base in PRIMITIVES:
            continue
        if "/" not in base:
            base = f"{pkg}/{base}"  # a type of the same package
        dep_pkg, dep = split_type(base)
        out.append(f"{dep_pkg}/{dep}")
    return out


@functools.cache
def full_definition(name: str) -> str:
    """The rosbag2 ``ros2msg`` schema text of ``pkg/msg/Type`` (or ``pkg/Type``)."""
    pkg, msg = split_type(name)
    parts = [msg_text(f"{pkg}/{msg}").rstrip("\n")]
    seen = {f"{pkg}/{msg}"}

    def visit(text: str, owner: str) -> None:
        for dep in field_types(text, owner):
            if dep in seen:
                continue
            seen.add(dep)
            dep_text = msg_text(dep)
            parts.append(f"{SEPARATOR}\nMSG: {dep}\n{dep_text.rstrip(chr(10))}")
            visit(dep_text, split_type(dep)[0])

    visit(parts[0], pkg)
    return "\n".join(parts) + "\n"


__all__ = [
    "SEPARATOR",
    "MessageDefinitionError",
    "field_types",
    "full_definition",
    "import_type",
    "msg_text",
    "split_type",
    "type_name",
]


def carries_episodes(msg_type: type) -> bool:
    """Whether messages of ``msg_type`` belong to an episode (a ``uint32 episode`` field):
    the recorder records such a topic per worker and files it by episode."""
    return msg_type.get_fields_and_field_types().get("episode") == "uint32"
