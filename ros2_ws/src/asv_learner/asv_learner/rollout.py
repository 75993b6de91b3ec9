"""Closed-loop episodes as a function of (theta, disturbance seed, exploration), ROS-free.

An :class:`EpisodeSpec` names an episode completely: the same spec gives the same
:class:`EpisodeOutcome` whichever process runs it and whatever ran before (the MPC is reset
and cold-started per episode). :class:`ClosedLoopRunner` runs specs in this process on the
simulator core and the MPC policy; :class:`ParallelRunner` runs them in worker processes
(one MPC each), results in the order of the specs. This is what the finite-difference truth
(:mod:`asv_learner.gradient_truth`) and the estimator experiments run; the nodes run the same
episodes over ROS.
"""

from __future__ import annotations

import ctypes
import dataclasses
import os
import signal
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field
from multiprocessing import get_context
from typing import Any

import numpy as np

from asv_common.config_io import from_mapping, to_mapping
from asv_learner.assembler import TransitionAssembler
from asv_learner.performance import discounted_return
from asv_learner.transitions import Episode
from asv_model.scenario import Scenario, ScenarioConfig, load_scenario_config
from asv_model.stage_cost import Mode, StageCostBreakdown
from asv_model.vessel import load_vessel
from asv_mpc_controller.closed_loop import run_episode
from asv_mpc_controller.exploration import Exploration, ExplorationConfig
from asv_mpc_controller.mpc_config import MpcConfig, load_mpc_config
from asv_mpc_controller.policy import MpcPolicy, PolicyOutput, SolveStatus
from asv_mpc_controller.theta import ThetaCoordinates, coordinates_for_vessel
from asv_sim.simulator import SimState, Simulator, StepResult

NO_EXPLORATION = ExplorationConfig()
_TERMS = tuple(f.name for f in dataclasses.fields(StageCostBreakdown) if f.name != "mode")


@dataclass(frozen=True)
class EpisodeSpec:
    """One closed-loop episode: theta, the disturbance seed and the exploration (off unless
    ``exploration.enabled``; ``exploration_seed`` seeds its noise)."""

    theta: tuple[float, ...]
    seed: int
    exploration: ExplorationConfig = NO_EXPLORATION
    exploration_seed: int | None = None
    transitions: bool = False  # also return the transitions with sensitivities (LSTD-DPG)
    tag: str = ""  # free text for logs (e.g. "u3 pair 2 +")


@dataclass(frozen=True, eq=False)
class EpisodeOutcome:
    """What an episode gave: J and the safety figures; the transitions if asked for."""

    spec: EpisodeSpec
    cost: float  # J: sum of L, truncation cost included
    steps: int  # K
    docked: bool
    truncated: bool
    min_clearance: float  # min over steps and obstacles of ||p - o_n|| / (r_n + r0)
    docking_steps_outside_s: int
    solver_failures: int
    cost_terms: dict[str, float]  # J split by the terms of L (path_error, obstacle, docking, ...)
    docking_steps: int  # steps in docking mode
    wall_time: float
    episode: Episode | None = field(default=None, repr=False)
    compute_time: float = 0.0  # s the policy spent solving + sensitivities (ROS-free runs)
    cpu_time: float = 0.0  # CPU s of the process that ran the episode (ROS-free runs)
    # Exploration.stats of the episode: steps explored, noise clipped/angle reduced/projected
    exploration_stats: dict[str, int] = field(default_factory=dict)

    @property
    def collided(self) -> bool:
        """A state inside an obstacle's r_n + r0."""
        return self.min_clearance < 1.0

    @property
    def singularity_cost(self) -> float:
        """Sum of xi over the episode (NaN where the terms are unknown, e.g. over ROS)."""
        return self.cost_terms.get("singularity", float("nan"))

    @property
    def safe(self) -> bool:
        """Docked, every state outside every r_n + r0, every docking state inside S."""
        return self.docked and not self.collided and self.docking_steps_outside_s == 0

    def summary(self) -> dict[str, Any]:
        return {
            "seed": self.spec.seed,
            "tag": self.spec.tag,
            "J": self.cost,
            "K": self.steps,
            "docked": self.docked,
            "min_clearance": self.min_clearance,
            "docking_steps_outside_S": self.docking_steps_outside_s,
            "solver_failures": self.solver_failures,
            "terms": self.cost_terms,
            "docking_steps": self.docking_steps,
            "safe": self.safe,
        }


@dataclass(frozen=True)
class RolloutSetup:
    """Which vessel, scenario and MPC the episodes use (None: the shipped defaults);
    ``mpc_overrides``: MpcConfig fields replaced (nested ``solver`` mappings merge);
    ``scenario_overrides``: ScenarioConfig fields replaced (e.g. a short ``step_cap``)."""

    vessel_file: str | None = None
    scenario_file: str | None = None
    mpc_file: str | None = None
    mpc_overrides: tuple[tuple[str, Any], ...] = ()
    scenario_overrides: tuple[tuple[str, Any], ...] = ()

    def coordinates(self) -> ThetaCoordinates:
        """theta's normalised coordinates for this setup's vessel."""
        return coordinates_for_vessel(load_vessel(self.vessel_file))

    def scenario_config(self) -> ScenarioConfig:
        cfg = load_scenario_config(self.scenario_file)
        return dataclasses.replace(cfg, **dict(self.scenario_overrides))

    def mpc_config(self) -> MpcConfig:
        cfg = load_mpc_config(self.mpc_file)
        if not self.mpc_overrides:
            return cfg
        data = to_mapping(cfg)
        for key, value in self.mpc_overrides:
            if isinstance(value, dict):
                data[key] = {**data[key], **value}
            else:
                data[key] = value
        return from_mapping(MpcConfig, data)


class _Recorder:
    """Step observer that keeps what the transitions need."""

    def __init__(self) -> None:
        self.steps: list[tuple[SimState, PolicyOutput, StepResult]] = []
        self.terms = dict.fromkeys(_TERMS, 0.0)
        self.docking_steps = 0
        self.compute_time = 0.0

    def __call__(self, state: SimState, out: PolicyOutput, result: StepResult) -> None:
        self.steps.append((state, out, result))
        self.compute_time += out.solve_time + out.sensitivity_time
        for name in _TERMS:
            self.terms[name] += float(getattr(result.breakdown, name))
        self.docking_steps += int(result.breakdown.mode == Mode.DOCKING)

    def episode(self, bootstrap_truncated: bool = False) -> Episode:
        """The steps joined into an Episode by the same assembler the learner node uses."""
        asm = TransitionAssembler(bootstrap_truncated=bootstrap_truncated, max_pending=1)
        first = self.steps[0][0]
        asm.add_state(1, 0, first.s, 0.0, False, False)
        for state, out, result in self.steps:
            ok = out.status == SolveStatus.SUCCESS and out.sensitivity_valid
            asm.add_policy(
                1,
                state.step,
                out.policy_action,
                out.applied_action,
                out.sensitivity,
                ok,
                out.theta_version,
            )
            asm.add_state(
                1,
                result.state.step,
                result.state.s,
                result.stage_cost,
                result.done,
                result.terminated,
            )
        done = asm.pop_episodes()
        return done[0] if done else asm.finalize(1)


class ClosedLoopRunner:
    """Runs episode specs in this process (one MPC, built on first use)."""

    def __init__(self, setup: RolloutSetup | None = None) -> None:
        self.setup = setup or RolloutSetup()
        #: called with each finished episode's outcome (a progress bar: asv_learner.progress)
        self.on_episode: Callable[[EpisodeOutcome], None] | None = None
        self._policy: MpcPolicy | None = None
        self._sim: Simulator | None = None
        self._sensitivity: Any = None

    def _build(self) -> tuple[MpcPolicy, Simulator]:
        if self._policy is None or self._sim is None:
            vessel = load_vessel(self.setup.vessel_file)
            scenario_cfg = self.setup.scenario_config()
            self._policy = MpcPolicy(
                vessel, Scenario(scenario_cfg, vessel.radius), self.setup.mpc_config()
            )
            self._sensitivity = self._policy.sensitivity
            self._sim = Simulator(vessel, scenario_cfg)
        return self._policy, self._sim

    def run(self, spec: EpisodeSpec) -> EpisodeOutcome:
        policy, sim = self._build()
        policy.set_theta(np.asarray(spec.theta, dtype=float))
        policy.exploration = Exploration(
            policy.vessel, policy.config.action_coordinates, spec.exploration
        )
        # the sensitivity is only needed for transitions (~10 % of a step's time otherwise)
        policy.sensitivity = self._sensitivity if spec.transitions else None
        recorder = _Recorder()
        started = time.perf_counter()
        cpu_started = time.process_time()
        report = run_episode(
            policy, sim, spec.seed, exploration_seed=spec.exploration_seed, observer=recorder
        )
        return EpisodeOutcome(
            spec=spec,
            # J summed as the learner sums an episode joined from messages (same rounding:
            # J(theta) is chaotic enough that 1e-13 in the gradient moves later episodes)
            cost=discounted_return([r.stage_cost for _, _, r in recorder.steps], 1.0),
            steps=int(report.steps),
            docked=bool(report.docked),
            truncated=bool(report.truncated),
            min_clearance=float(np.min(report.min_clearance)),
            docking_steps_outside_s=int(report.docking_steps_outside_s),
            solver_failures=int(report.solver_failures),
            cost_terms=recorder.terms,
            docking_steps=recorder.docking_steps,
            wall_time=time.perf_counter() - started,
            episode=recorder.episode() if spec.transitions else None,
            compute_time=recorder.compute_time,
            cpu_time=time.process_time() - cpu_started,
            exploration_stats=dict(policy.exploration.stats),
        )

    def run_many(self, specs: Sequence[EpisodeSpec]) -> list[EpisodeOutcome]:
        out = []
        for spec in specs:
            out.append(self.run(spec))
            if self.on_episode is not None:
                self.on_episode(out[-1])
        return out

    def close(self) -> None:
        pass


_WORKER: ClosedLoopRunner | None = None


def _die_with_parent() -> None:
    """Linux: the worker gets SIGTERM when the process that spawned it dies (no orphans)."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


def _init_worker(setup: RolloutSetup) -> None:
    _die_with_parent()
    global _WORKER
    _WORKER = ClosedLoopRunner(setup)


def _run_in_worker(spec: EpisodeSpec) -> EpisodeOutcome:
    assert _WORKER is not None
    return _WORKER.run(spec)


class ParallelRunner:
    """Runs episode specs in ``workers`` processes (spawned; each builds its MPC once).
    ``workers`` 1 runs in this process."""

    def __init__(self, setup: RolloutSetup | None = None, workers: int | None = None) -> None:
        self.setup = setup or RolloutSetup()
        self.workers = max(1, int(workers or os.cpu_count() or 1))
        self._local = ClosedLoopRunner(self.setup) if self.workers == 1 else None
        self._pool: ProcessPoolExecutor | None = None
        #: called with each finished episode's outcome, in the order they finish
        self.on_episode: Callable[[EpisodeOutcome], None] | None = None

    def run_many(self, specs: Sequence[EpisodeSpec]) -> list[EpisodeOutcome]:
        if self._local is not None:
            self._local.on_episode = self.on_episode
            return self._local.run_many(specs)
        if self._pool is None:
            self._pool = ProcessPoolExecutor(
                self.workers,
                mp_context=get_context("spawn"),
                initializer=_init_worker,
                initargs=(self.setup,),
            )
        futures = [self._pool.submit(_run_in_worker, spec) for spec in specs]
        if self.on_episode is not None:
            for done in as_completed(futures):
                self.on_episode(done.result())
        return [f.result() for f in futures]  # in the order of the specs

    def run(self, spec: EpisodeSpec) -> EpisodeOutcome:
        return self.run_many([spec])[0]

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown()
            self._pool = None

    def __enter__(self) -> ParallelRunner:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
