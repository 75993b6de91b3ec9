"""A run's preparation: the preset or params file resolved with the command line's overrides
into every node's parameters, the run folder created with its ``config.yaml`` and copied inputs
(``prepare_run``, for the runner and the launch file), and the live view's URL and layout."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from asv_bringup.params_file import given_values, write_params_file
from asv_bringup.presets import MISSION_NODE, preset_path
from asv_bringup.resolution import ResolvedConfig, resolve
from asv_bringup.run_folder import RunFolder, create_run_folder
from asv_common.config_io import ConfigError

DEFAULT_PRESET = "quick"


def live_url(resolved: ResolvedConfig) -> str:
    """The WebSocket URL of the run's live view (its bridge's host and port)."""
    from asv_live.bridge_config import ws_url

    return ws_url(resolved.bridge.host, resolved.bridge.port)


def write_live_layout(folder: RunFolder, resolved: ResolvedConfig) -> Path:
    """``<run>/foxglove_layout.json``: the shipped layout for the run's workers."""
    from asv_live.layout import LAYOUT_NAME, write_layout

    worker_topics = list(resolved.bridge.worker_topics)
    return write_layout(folder.path / LAYOUT_NAME, resolved.mission.namespaces, worker_topics)


def run_specific(folder: RunFolder) -> dict[str, dict[str, Any]]:
    """What every run sets for itself: where the recorder and the learner write."""
    return {
        # the recorder expands strftime codes in run_dir: a literal % must be doubled
        "asv_recorder": {"run_dir": str(folder.episodes).replace("%", "%%")},
        "asv_learner": {"checkpoint_path": str(folder.checkpoint), "exit_when_done": True},
    }


def prepare_run(
    *,
    preset: str | None = None,
    config: str | Path | None = None,
    runs_dir: str | Path = "runs",
    overrides: list[tuple[str, str, Any]] | None = None,
) -> tuple[RunFolder, ResolvedConfig]:
    """Resolve a preset (default quick) or a params file with ``overrides``, then create the
    run folder with its config.yaml and copied inputs. A bad configuration raises
    ConfigError before anything is created. Used by the runner and the launch file."""
    if preset is not None and config is not None:
        raise ConfigError("give a preset or a config file, not both")
    name = preset or DEFAULT_PRESET
    config_file = Path(config if config is not None else preset_path(name)).expanduser().resolve()
    given = given_values(config_file, list(overrides or []))
    if config is None:
        given.setdefault(MISSION_NODE, {}).setdefault("preset", name)
    probe = RunFolder(Path("/nonexistent-run-folder"))
    checked = resolve(
        given, base=config_file.parent, run_specific=run_specific(probe), inputs_dir=None
    )
    folder = create_run_folder(Path(runs_dir), checked.mission.preset)
    resolved = resolve(
        given, base=config_file.parent, run_specific=run_specific(folder), inputs_dir=folder.inputs
    )
    write_params_file(
        folder.config,
        resolved.params,
        f"Exact parameters of run {folder.path.name} (from {config_file}).\n"
        "Every node reads its section (--ros-args --params-file this file); rerun with\n"
        "  ./asv mission --config <this file>",
    )
    return folder, resolved


__all__ = ["DEFAULT_PRESET", "live_url", "prepare_run", "run_specific", "write_live_layout"]
