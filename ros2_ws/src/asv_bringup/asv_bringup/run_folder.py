"""The run folder of one mission: its layout and its status file.

    runs/<UTC timestamp>-<preset>/
      config.yaml       every node's parameters (--params-file format); rerun with --config
      inputs/           copies of the scenario / vessel / MPC files the nodes loaded
      run.json          status (running, completed, failed, interrupted), reason, nodes, times
      logs/             one log per node (stdout + stderr), logs/ros/ = ROS_LOG_DIR
      episodes/         episode_NNNN.mcap (one per episode; worker_i/episode_NNNN.mcap with
                        W > 1 workers), learning.mcap, recording.json
      checkpoint.json   the learner's theta and learning history
      summary.json      built from the above by asv_bringup.report
      figures/          PNG figures (asv_bringup.figures)
      foxglove_layout.json  with --live: the Foxglove layout for the run's workers

``run.json`` is rewritten atomically at every status change, so the folder always says what
state it is in: "running" left behind means the runner itself was killed.
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass
from datetime import datetime, timezone
from pathlib import Path
from typing import Any

STATUSES = ("running", "completed", "failed", "interrupted")


class NotARunFolder(ValueError):
    """A folder that is no mission run folder (no config.yaml of the stack's nodes)."""


@dataclass(frozen=True)
class RunFolder:
    path: Path

    @property
    def config(self) -> Path:
        return self.path / "config.yaml"

    @property
    def inputs(self) -> Path:
        return self.path / "inputs"

    @property
    def status_file(self) -> Path:
        return self.path / "run.json"

    @property
    def logs(self) -> Path:
        return self.path / "logs"

    @property
    def ros_logs(self) -> Path:
        return self.logs / "ros"

    @property
    def episodes(self) -> Path:
        return self.path / "episodes"

    @property
    def recording(self) -> Path:
        return self.episodes / "recording.json"

    @property
    def checkpoint(self) -> Path:
        return self.path / "checkpoint.json"

    @property
    def summary(self) -> Path:
        return self.path / "summary.json"

    @property
    def figures(self) -> Path:
        return self.path / "figures"

    def check(self) -> None:
        """Raise NotARunFolder unless this is a run folder: it exists and holds the
        ``config.yaml`` the runner (and the launch file) write before any node starts."""
        from asv_bringup.params_file import read_params_file
        from asv_common.config_io import ConfigError

        if not self.path.is_dir():
            raise NotARunFolder(f"{self.path}: no such run folder")
        if not self.config.is_file():
            raise NotARunFolder(
                f"{self.path}: not a run folder (no config.yaml; run folders are made by "
                "./asv mission, see docs/mission.md)"
            )
        try:
            read_params_file(self.config)
        except ConfigError as exc:
            raise NotARunFolder(f"{self.path}: not a run folder: {exc}") from None

    def episode_files(self) -> list[Path]:
        """The episode MCAPs: the single stack's in ``episodes/``, a worker's in
        ``episodes/<worker>/`` (``worker_3/episode_0004.mcap``)."""
        return sorted(self.episodes.rglob("episode_*.mcap"))

    def learning_files(self) -> list[Path]:
        return sorted(self.episodes.glob("learning*.mcap"))

    # --- status ----------------------------------------------------------------------------
    def read_status(self) -> dict[str, Any]:
        try:
            return json.loads(self.status_file.read_text())
        except (OSError, ValueError):
            return {}

    def write_status(self, status: str, **fields: Any) -> dict[str, Any]:
        """Merge ``fields`` into run.json with ``status`` (atomic replace)."""
        if status not in STATUSES:
            raise ValueError(f"status must be one of {STATUSES}, got {status!r}")
        doc = {**self.read_status(), **fields, "status": status}
        doc["updated_utc"] = utc_now()
        write_json(self.status_file, doc)
        return doc


def utc_now() -> str:
    return datetime.now(timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%fZ")


def write_json(path: Path, doc: Any) -> Path:
    """Write JSON atomically (temp file + rename in the same folder)."""
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(doc, indent=2, allow_nan=False) + "\n")
    os.replace(tmp, path)
    return path


def create_run_folder(runs_dir: Path, preset: str, now: float | None = None) -> RunFolder:
    """A new, empty ``<runs_dir>/<UTC timestamp>-<preset>/`` (a suffix if the name is taken)."""
    stamp = time.strftime("%Y%m%dT%H%M%SZ", time.gmtime(time.time() if now is None else now))
    runs_dir.mkdir(parents=True, exist_ok=True)
    base = f"{stamp}-{preset}"
    for n in range(1000):
        path = runs_dir / (base if n == 0 else f"{base}-{n}")
        try:
            path.mkdir()
        except FileExistsError:
            continue
        folder = RunFolder(path.resolve())
        folder.logs.mkdir()
        folder.ros_logs.mkdir()
        return folder
    raise RuntimeError(f"cannot create a run folder {base}-N in {runs_dir}")


__all__ = ["STATUSES", "NotARunFolder", "RunFolder", "create_run_folder", "utc_now", "write_json"]
