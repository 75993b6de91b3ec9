"""Learner checkpoint: theta, update index and learning history in one JSON file.

Saving is atomic: the JSON goes to a temporary file in the same directory, is fsync'ed and
renamed over the target (then the directory is fsync'ed), so a crash leaves either the old
or the new checkpoint, never a torn one. The file is strict JSON: non-finite floats in the
history (e.g. an infinite condition number) are stored as the strings "inf", "-inf", "nan".
Loading validates everything and raises :class:`CheckpointError` naming the problem.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from enum import Enum
from pathlib import Path
from typing import Any

import numpy as np

FORMAT = "asv_learner.checkpoint"
VERSION = 1


class CheckpointError(ValueError):
    """A checkpoint file is missing, corrupt or inconsistent."""


@dataclass(frozen=True)
class Checkpoint:
    """theta after ``update_index`` updates, and one history entry per update (or any)."""

    theta: tuple[float, ...]
    update_index: int
    history: tuple[dict[str, Any], ...] = ()
    metadata: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        theta = tuple(float(v) for v in self.theta)
        if not theta or not all(math.isfinite(v) for v in theta):
            raise CheckpointError("theta: must be a non-empty list of finite numbers")
        if (
            isinstance(self.update_index, bool)
            or not isinstance(self.update_index, int)
            or (self.update_index < 0)
        ):
            raise CheckpointError(
                f"update_index: must be an integer >= 0, got {self.update_index!r}"
            )
        history = tuple(self.history)
        for i, entry in enumerate(history):
            if not isinstance(entry, Mapping):
                raise CheckpointError(f"history[{i}]: must be a mapping")
        if not isinstance(self.metadata, Mapping):
            raise CheckpointError("metadata: must be a mapping")
        object.__setattr__(self, "theta", theta)
        object.__setattr__(self, "history", tuple(dict(e) for e in history))


def _jsonable(value: Any, where: str) -> Any:
    """Plain JSON value of ``value`` (numpy, tuples, enums); non-finite floats as strings."""
    if isinstance(value, Enum):
        value = value.value
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, np.generic):
        value = value.item()
    if value is None or isinstance(value, bool | str):
        return value
    if isinstance(value, int):
        return value
    if isinstance(value, float):
        if math.isfinite(value):
            return value
        return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
    if isinstance(value, Mapping):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise CheckpointError(f"{where}: key {k!r} is not a string")
            out[k] = _jsonable(v, f"{where}.{k}")
        return out
    if isinstance(value, Sequence):
        return [_jsonable(v, f"{where}[{i}]") for i, v in enumerate(value)]
    raise CheckpointError(f"{where}: cannot store a {type(value).__name__} in a checkpoint")


def save_checkpoint(path: str | Path, checkpoint: Checkpoint) -> Path:
    """Write ``checkpoint`` to ``path`` atomically (parent directories are created)."""
    target = Path(path)
    document = {
        "format": FORMAT,
        "version": VERSION,
        "theta": list(checkpoint.theta),
        "update_index": checkpoint.update_index,
        "history": _jsonable(list(checkpoint.history), "history"),
        "metadata": _jsonable(checkpoint.metadata, "metadata"),
    }
    text = json.dumps(document, indent=1, allow_nan=False) + "\n"
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=target.parent)
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as handle:
            handle.write(text)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(tmp, target)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    try:
        dir_fd = os.open(target.parent, os.O_RDONLY)
    except OSError:  # pragma: no cover - platforms without directory fds
        return target
    try:
        os.fsync(dir_fd)
    finally:
        os.close(dir_fd)
    return target


def load_checkpoint(path: str | Path, *, expected_theta_size: int | None = None) -> Checkpoint:
    """Read and validate a checkpoint; CheckpointError on anything wrong."""
    source = Path(path)
    try:
        text = source.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise CheckpointError(f"{source}: no checkpoint file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise CheckpointError(f"{source}: cannot read checkpoint ({exc})") from None
    try:
        document = json.loads(text)
    except json.JSONDecodeError as exc:
        raise CheckpointError(f"{source}: corrupt checkpoint, invalid JSON ({exc})") from None
    if not isinstance(document, dict):
        raise CheckpointError(f"{source}: corrupt checkpoint, not a JSON object")
    if document.get("format") != FORMAT:
        raise CheckpointError(f"{source}: not an asv_learner checkpoint (format field)")
    if document.get("version") != VERSION:
        raise CheckpointError(
            f"{source}: unsupported checkpoint version {document.get('version')!r}"
        )
    missing = [k for k in ("theta", "update_index", "history") if k not in document]
    if missing:
        raise CheckpointError(f"{source}: corrupt checkpoint, missing {missing}")
    theta = document["theta"]
    if not isinstance(theta, list) or not all(
        isinstance(v, int | float) and not isinstance(v, bool) for v in theta
    ):
        raise CheckpointError(f"{source}: theta must be a list of numbers")
    if expected_theta_size is not None and len(theta) != expected_theta_size:
        raise CheckpointError(
            f"{source}: theta has {len(theta)} entries, expected {expected_theta_size}"
        )
    if not isinstance(document["history"], list):
        raise CheckpointError(f"{source}: history must be a list")
    try:
        return Checkpoint(
            theta=tuple(theta),
            update_index=document["update_index"],
            history=tuple(document["history"]),
            metadata=document.get("metadata", {}),
        )
    except CheckpointError as exc:
        raise CheckpointError(f"{source}: {exc}") from None
