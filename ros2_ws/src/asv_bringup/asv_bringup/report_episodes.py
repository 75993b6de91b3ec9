"""The report's episodes: a run's inputs (scenario, vessel, parameters) and each recorded
episode as arrays with its metrics (J, docking, clearance, steps outside S, integrity).
Part of ``asv_bringup.report``."""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from asv_bringup.params_file import read_params_file
from asv_bringup.run_folder import RunFolder
from asv_common import names

# relative names: they match the recorded topic in whichever worker's namespace it is
# (``/vessel_state``, ``/worker_3/vessel_state``; ``bag_reader.messages_of``)
STATE, COMMAND, SENSITIVITY, UPDATE = (
    names.VESSEL_STATE,
    names.THRUSTER_COMMAND,
    names.POLICY_SENSITIVITY,
    names.LEARNING_UPDATE,
)


# --- the run's inputs ------------------------------------------------------------------------
@dataclass(frozen=True)
class RunInputs:
    params: dict[str, dict[str, Any]]
    scenario: Any  # asv_model.scenario.Scenario; None when the run's files cannot be loaded
    vessel: Any  # asv_model.vessel.VesselConfig; None likewise
    problem: str | None = None  # why they cannot be loaded (e.g. a malformed vessel file)

    @property
    def loaded(self) -> bool:
        return self.problem is None


def load_inputs(folder: RunFolder) -> RunInputs:
    """The run's parameters and the simulator's scenario and vessel. A malformed scenario or
    vessel file (the reason a bring-up stopped, say) is no exception here: ``problem`` names
    it and the report says so instead of measuring the episodes against it."""
    from asv_common.config_io import ConfigError
    from asv_model.scenario import Scenario, load_scenario_config
    from asv_model.vessel import load_vessel

    params = read_params_file(folder.config) if folder.config.exists() else {}
    sim = params.get("asv_simulator", {})
    try:
        vessel = load_vessel(sim.get("vessel_file") or None)
        scenario = Scenario(load_scenario_config(sim.get("scenario_file") or None), vessel.radius)
    except ConfigError as exc:
        return RunInputs(params, None, None, f"the simulator's inputs cannot be loaded: {exc}")
    return RunInputs(params, scenario, vessel)


# --- episodes --------------------------------------------------------------------------------
@dataclass
class Episode:
    """One recorded episode, as arrays (index = position in the recording)."""

    episode: int
    file: str  # relative to the episodes folder (worker_3/episode_0004.mcap)
    complete: bool
    problem: str | None
    start_ns: int
    counts: dict[str, int]
    steps: np.ndarray  # (n,) step of each state
    eta: np.ndarray  # (n, 3)
    nu: np.ndarray  # (n, 3)
    mode: np.ndarray  # (n,)
    stage_cost: np.ndarray  # (n,)
    done: bool
    terminated: bool
    truncated: bool
    applied_force: np.ndarray  # (n, 3): applied in the transition that produced the state
    applied_azimuth: np.ndarray
    command_steps: np.ndarray
    solver_status: np.ndarray
    sensitivity_valid: np.ndarray
    theta_versions: list[int]
    theta: list[float] | None
    explored: bool
    worker: str = "/"  # namespace of the worker that ran it ("/": the single stack)
    duration_ns: int = 0  # first to last recorded state


def _arr(values: list[Any], width: int | None = None) -> np.ndarray:
    if width is None:
        return np.asarray(values, dtype=float)
    return np.asarray(values, dtype=float).reshape(-1, width)


def read_episode_file(path: Path, episodes_dir: Path | None = None) -> Episode:
    from asv_recording.bag_reader import (
        BagReadError,
        episode_worker,
        messages_of,
        read_episode,
        read_raw,
    )

    problem = None
    record = (STATE, COMMAND, SENSITIVITY)  # the episode's record (its view topics left out)
    try:
        topics = read_episode(path, matching=record)
    except BagReadError as exc:
        topics = read_episode(path, allow_truncated=True, matching=record)
        problem = read_raw(path, allow_truncated=True).problem or str(exc)
    timed_states = messages_of(topics, STATE)
    states = [m for _, m in timed_states]
    sens = [m for _, m in messages_of(topics, SENSITIVITY)]
    commands = [m for _, m in messages_of(topics, COMMAND)]
    times = [t for msgs in topics.values() for t, _ in msgs]
    state_times = [t for t, _ in timed_states]
    last = states[-1] if states else None
    explored = any(
        np.max(np.abs(np.subtract(s.applied_action, s.policy_action)), initial=0.0) > 1e-9
        for s in sens
    )
    episode_ids = {m.episode for m in states + sens + commands}
    return Episode(
        episode=min(episode_ids) if episode_ids else -1,
        file=str(path.relative_to(episodes_dir)) if episodes_dir is not None else path.name,
        worker=episode_worker(topics, STATE),
        complete=problem is None,
        problem=problem,
        start_ns=min(times) if times else 0,
        duration_ns=max(state_times) - min(state_times) if state_times else 0,
        counts={topic: len(msgs) for topic, msgs in topics.items()},
        steps=np.array([m.step for m in states], dtype=int),
        eta=_arr([list(m.eta) for m in states], 3),
        nu=_arr([list(m.nu) for m in states], 3),
        mode=np.array([m.mode for m in states], dtype=int),
        stage_cost=_arr([m.stage_cost for m in states]),
        done=bool(last is not None and last.done),
        terminated=bool(last is not None and last.terminated),
        truncated=bool(last is not None and last.truncated),
        applied_force=_arr([list(m.applied_force) for m in states], 3),
        applied_azimuth=_arr([list(m.applied_azimuth) for m in states], 3),
        command_steps=np.array([m.step for m in commands], dtype=int),
        solver_status=np.array([m.solver_status for m in sens], dtype=int),
        sensitivity_valid=np.array([m.sensitivity_valid for m in sens], dtype=bool),
        theta_versions=sorted({int(m.theta_version) for m in sens}),
        theta=[float(v) for v in sens[0].theta] if sens else None,
        explored=explored,
    )


def _step_integrity(steps: np.ndarray, expected: int) -> dict[str, int]:
    """Missing and repeated steps of a topic that should carry steps 0..expected-1 once."""
    seen = Counter(int(s) for s in steps)
    return {
        "missing": sum(1 for k in range(expected) if k not in seen),
        "duplicated": sum(n - 1 for n in seen.values() if n > 1),
    }


def episode_metrics(ep: Episode, inputs: RunInputs) -> dict[str, Any]:
    scenario = inputs.scenario
    k = int(ep.steps.max()) if ep.steps.size else 0
    positions = ep.eta[:, :2]
    ratios = np.array([scenario.clearance_ratios(p).min() for p in positions])
    docking = ep.mode == 1
    outside = np.array([not scenario.in_safe_region(p) for p in positions], dtype=bool)
    return {
        "episode": ep.episode,
        "worker": ep.worker,
        "file": ep.file,
        "complete_file": ep.complete,
        "file_problem": ep.problem,
        "steps": k,
        "done": ep.done,
        "terminated": ep.terminated,
        "truncated": ep.truncated,
        "success": ep.terminated,
        "J": float(ep.stage_cost[ep.steps > 0].sum()) if ep.steps.size else 0.0,
        "min_clearance_ratio": float(ratios.min()) if ratios.size else None,
        "collision_steps": int((ratios < 1.0).sum()),
        "collision": bool((ratios < 1.0).any()),
        "docking_steps": int(docking.sum()),
        "docking_steps_outside_S": int((docking & outside).sum()),
        "terminal_speed": float(np.linalg.norm(ep.nu[-1])) if ep.nu.size else None,
        "terminal_dock_distance_sq": scenario.dock_distance_sq(ep.eta[-1]) if ep.eta.size else None,
        "solver_failures": int((ep.solver_status != 0).sum()),
        "sensitivity_invalid": int((~ep.sensitivity_valid).sum()),
        "theta_versions": ep.theta_versions,
        "exploration": ep.explored,
        "messages": ep.counts,
        "wall_s": ep.duration_ns * 1e-9,
        "state_steps": _step_integrity(ep.steps, k + 1),
        "command_steps": _step_integrity(ep.command_steps, k if ep.done else k + 1),
    }


# --- learning --------------------------------------------------------------------------------
