"""Closed-loop episodes of the MPC policy on the simulator core (ROS-free): the figures the
acceptance check and the benchmark report (docs/design.md §4, "Acceptance at theta_0")."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from asv_mpc_controller.policy import CommandSource, MpcPolicy, PolicyOutput, SolveStatus
from asv_sim.simulator import SimState, Simulator, StepResult

#: Called with (state s_k, the policy output at s_k, the step's result) after every step.
StepObserver = Callable[[SimState, PolicyOutput, StepResult], None]


@dataclass
class EpisodeReport:
    seed: int
    steps: int  # K
    docked: bool
    truncated: bool
    cost: float  # J = sum of L (truncation cost included)
    min_clearance: np.ndarray  # per obstacle: min ||p - o_n|| / (r_n + r0) over the episode
    docking_steps_outside_s: int
    solver_failures: int
    fallback_commands: int
    terminal_speed: float
    solve_times: np.ndarray
    sensitivity_times: np.ndarray
    iterations: np.ndarray
    trajectory: np.ndarray = field(repr=False)  # (K+1, 6)

    @property
    def collided(self) -> bool:
        return bool(np.any(self.min_clearance < 1.0))

    @property
    def accepted(self) -> bool:
        """Acceptance (docs/design.md §4): docked, no collision, 0 docking steps outside S, no
        solver failure."""
        return (
            self.docked
            and not self.collided
            and self.docking_steps_outside_s == 0
            and self.solver_failures == 0
        )


def run_episode(
    policy: MpcPolicy,
    sim: Simulator,
    seed: int,
    max_steps: int | None = None,
    eta0: np.ndarray | None = None,
    nu0: np.ndarray | None = None,
    *,
    exploration_seed: int | None = None,
    observer: StepObserver | None = None,
) -> EpisodeReport:
    """One episode from ``sim.reset(seed)``; ``exploration_seed`` reseeds the policy's
    exploration noise (when enabled), ``observer`` sees every step."""
    state = sim.reset(seed=seed, eta0=eta0, nu0=nu0)
    policy.reset_episode(seed=exploration_seed)
    scenario = sim.scenario
    traj = [state.s.copy()]
    clearance = scenario.clearance_ratios(state.s)
    outside = failures = fallbacks = 0
    cost = 0.0
    solve_t, sens_t, iters = [], [], []
    result = None
    limit = max_steps if max_steps is not None else scenario.config.step_cap
    for _ in range(limit):
        out = policy.act(state.s)
        solve_t.append(out.solve_time)
        sens_t.append(out.sensitivity_time)
        iters.append(out.iterations)
        failures += int(out.status != SolveStatus.SUCCESS)
        fallbacks += int(out.source != CommandSource.MPC)
        result = sim.step(out.force, out.alpha)
        if observer is not None:
            observer(state, out, result)
        state = result.state
        cost += result.stage_cost
        traj.append(state.s.copy())
        clearance = np.minimum(clearance, scenario.clearance_ratios(state.s))
        if scenario.is_docking(state.s[:3]) and not scenario.in_safe_region(state.s):
            outside += 1
        if result.done:
            break
    return EpisodeReport(
        seed=seed,
        steps=state.step,
        docked=bool(result is not None and result.terminated),
        truncated=bool(result is not None and result.truncated),
        cost=cost,
        min_clearance=clearance,
        docking_steps_outside_s=outside,
        solver_failures=failures,
        fallback_commands=fallbacks,
        terminal_speed=float(np.linalg.norm(state.s[3:])),
        solve_times=np.array(solve_t),
        sensitivity_times=np.array(sens_t),
        iterations=np.array(iters),
        trajectory=np.array(traj),
    )
