"""The episode collector, message adapters and records on real closed-loop transitions
(ROS-free MPC + simulator, short episodes):
the collector's joins, screening and safety figures, and the LSTD-DPG estimate from them."""

from __future__ import annotations

import copy
import dataclasses
import json
from types import SimpleNamespace

import numpy as np
import pytest

from asv_learner.config import LearnerConfig
from asv_learner.dpg import compatible_dpg_gradient, feature_map_from_config
from asv_learner.episode_collector import EpisodeCollector, outcome_from_episode
from asv_learner.episode_record import EpisodeRecord
from asv_learner.estimators import LstdDpgEstimator
from asv_learner.lstd import lstd_advantage, lstd_critic
from asv_learner.rollout import EpisodeSpec
from asv_learner.screening import USABLE, EpisodeExclusion, screen_episode
from asv_learner.seeds import episode_seed
from asv_learner.transitions import EpisodeBuilder, Transition
from asv_model.scenario import Scenario, load_scenario_config
from asv_model.vessel import load_vessel
from asv_mpc_controller.exploration import ExplorationConfig
from asv_mpc_controller.mpc_config import load_mpc_config
from asv_mpc_controller.policy import MpcPolicy
from asv_mpc_controller.theta import THETA_0, THETA_SCALE
from asv_sim.simulator import Simulator

STEP_CAP = 12
EPISODES = 2


def run_closed_loop(n_episodes: int, step_cap: int) -> dict:
    """Message-like records (the fields the nodes publish) of exploring closed-loop episodes,
    plus each episode's J summed independently from the simulator's stage costs."""
    vessel = load_vessel()
    scenario_cfg = dataclasses.replace(load_scenario_config(), step_cap=step_cap)
    policy = MpcPolicy(
        vessel,
        Scenario(scenario_cfg, vessel.radius),
        load_mpc_config(),
        exploration=ExplorationConfig(enabled=True, std_fraction=0.05, seed=3),
    )
    sim = Simulator(vessel, scenario_cfg)
    states, policies, costs = [], [], []
    for i in range(n_episodes):
        st = sim.reset(seed=episode_seed(0, 1, i))
        policy.reset_episode()
        states.append(_state(st, 0.0, done=False, terminated=False))
        total = 0.0
        while True:
            out = policy.act(st.s)
            policies.append(_policy(st, out))
            r = sim.step(out.force, out.alpha)
            st = r.state
            total += r.stage_cost
            states.append(_state(st, r.stage_cost, r.done, r.terminated))
            if r.done:
                break
        costs.append(total)
    return {"states": states, "policies": policies, "J": costs, "theta": policy.theta}


def _state(st, cost: float, done: bool, terminated: bool) -> SimpleNamespace:
    return SimpleNamespace(
        episode=st.episode,
        step=st.step,
        eta=list(st.eta),
        nu=list(st.nu),
        stage_cost=cost,
        done=done,
        terminated=terminated,
        truncated=done and not terminated,
        mode=int(st.mode),
        clearance=1.5 - 0.01 * st.step,
        in_safe_region=True,
    )


def _policy(st, out) -> SimpleNamespace:
    rows, cols = out.sensitivity.shape
    return SimpleNamespace(
        episode=st.episode,
        step=st.step,
        policy_action=list(out.policy_action),
        applied_action=list(out.applied_action),
        policy_sensitivity=list(out.sensitivity.ravel()),
        rows=rows,
        cols=cols,
        sensitivity_valid=bool(out.sensitivity_valid),
        solver_status=int(out.status),
        theta=list(out.theta),
        theta_version=int(out.theta_version),
    )


@pytest.fixture(scope="module")
def loop() -> dict:
    return run_closed_loop(EPISODES, STEP_CAP)


def collect(states, policies) -> tuple[EpisodeCollector, list]:
    collector = EpisodeCollector(max_pending=10**6)
    for msg in states:
        collector.on_state(msg)
    for msg in policies:
        collector.on_sensitivity(msg)
    return collector, collector.finalize_all()


def test_lstd_dpg__estimate_from_messages_equals_the_core_on_independent_episodes(loop) -> None:
    collector, episodes = collect(loop["states"], loop["policies"])
    screenings = [screen_episode(e, collector.first_theta(e.episode), THETA_0) for e in episodes]
    assert screenings == [USABLE, USABLE] and [str(s) for s in screenings] == ["", ""]
    specs = [EpisodeSpec(tuple(THETA_0), 0, transitions=True) for _ in episodes]
    outcomes = [
        outcome_from_episode(s, e, collector.safety(e.episode))
        for s, e in zip(specs, episodes, strict=True)
    ]
    np.testing.assert_allclose([o.cost for o in outcomes], loop["J"], rtol=1e-12)
    for o in outcomes:
        assert o.steps == STEP_CAP and o.truncated and not o.docked and not o.safe
        assert o.min_clearance == pytest.approx(1.5 - 0.01 * STEP_CAP)  # the states' minimum
    cfg = LearnerConfig()  # m is the estimator's (episodes=EPISODES)
    est = LstdDpgEstimator(episodes=EPISODES, config=cfg).estimate(THETA_0, specs, outcomes)
    # the same gradient straight from the core on episodes built independently
    builders = {}
    for p in loop["policies"]:
        nxt = next(s for s in loop["states"] if (s.episode, s.step) == (p.episode, p.step + 1))
        cur = next(s for s in loop["states"] if (s.episode, s.step) == (p.episode, p.step))
        b = builders.setdefault(p.episode, EpisodeBuilder(p.episode))
        b.add(
            Transition(
                episode=p.episode,
                step=p.step,
                state=[*cur.eta, *cur.nu],
                policy_action=p.policy_action,
                action=p.applied_action,
                stage_cost=nxt.stage_cost,
                next_state=[*nxt.eta, *nxt.nu],
                policy_sensitivity=np.reshape(p.policy_sensitivity, (p.rows, p.cols)),
                terminal=nxt.done,
                solver_ok=p.solver_status == 0 and p.sensitivity_valid,
                theta_version=p.theta_version,
            )
        )
    built = [b.build(terminated=False, truncated=True) for _, b in sorted(builders.items())]
    phi = feature_map_from_config(cfg)
    kw = {"gamma": cfg.gamma, "ridge": cfg.ridge, "averaging": cfg.averaging}
    critic = lstd_critic(built, phi, **kw)
    w = lstd_advantage(built, critic, phi, **kw).solution
    core = compatible_dpg_gradient(built, w)  # eq. new_theta (Algorithm 1: v, w, gradient)
    np.testing.assert_allclose(est.gradient, core * THETA_SCALE, rtol=1e-12, atol=0)
    assert np.linalg.norm(est.gradient) > 0
    assert est.details["critic_condition"] >= 1.0 and est.details["advantage_condition"] >= 1.0
    # w solved in normalised coordinates is the same gradient (a change of variables) when
    # neither ridge matters (to 2e-3: the 12-step systems are ill-conditioned; a wrong change
    # of variables would be off by the scales' ratios, up to 60)
    tiny = LearnerConfig(ridge=1e-14)
    plain = LstdDpgEstimator(config=tiny).estimate(THETA_0, specs, outcomes).gradient
    normalised = LstdDpgEstimator(config=tiny, relative_ridge=1e-14)
    np.testing.assert_allclose(
        normalised.estimate(THETA_0, specs, outcomes).gradient, plain, rtol=2e-3
    )
    rec = EpisodeRecord.of(episodes[0], 1.0)
    assert rec.used and rec.theta_versions == (0,) and rec.length == STEP_CAP
    n_ok = sum(
        p.solver_status == 0 and p.sensitivity_valid
        for p in loop["policies"]
        if p.episode == episodes[0].episode
    )
    assert rec.transitions == n_ok
    assert collector.counters["gaps"] == 0 and collector.counters["duplicates"] == 0


def test_screening__failed_solve_gap_and_foreign_theta(loop) -> None:
    policies = list(loop["policies"])
    states = list(loop["states"])
    failed = policies[3]  # episode 1: a failed solve excludes only its transition
    policies[3] = SimpleNamespace(**{**vars(failed), "solver_status": 1})
    ep2 = [s for s in states if s.episode == states[-1].episode]
    states.remove(ep2[5])  # episode 2: a lost state -> the episode is incomplete
    collector, (first, second) = collect(states, policies)
    r1 = EpisodeRecord.of(first, 1.0, screen_episode(first, collector.first_theta(1), THETA_0))
    assert r1.used and r1.slots_excluded == {"failed_solve": 1}
    assert r1.transitions == STEP_CAP - 1
    reason = screen_episode(second, collector.first_theta(second.episode), THETA_0)
    assert reason.reason is EpisodeExclusion.INCOMPLETE and str(reason).startswith("incomplete")
    r2 = EpisodeRecord.of(second, 1.0, reason)
    assert not r2.used and r2.exclusion is EpisodeExclusion.INCOMPLETE
    assert r2.excluded_reason == str(reason)
    assert json.loads(json.dumps(r2.to_dict()))["exclusion"] == "incomplete"
    assert collector.counters["gaps"] == 1
    assert outcome_from_episode(EpisodeSpec((), 0), first, collector.safety(1)).solver_failures == 1
    # an episode collected with another theta than the one asked for is not used
    other = screen_episode(first, THETA_0 * 1.01, THETA_0)
    assert other.reason is EpisodeExclusion.OTHER_THETA and "theta other" in str(other)


def test_collector__duplicates_and_out_of_order_are_counted_not_used(loop) -> None:
    collector = EpisodeCollector()
    states = loop["states"][: STEP_CAP + 1]
    policies = [p for p in loop["policies"] if p.episode == states[0].episode]
    for msg in reversed(states):  # out of order
        collector.on_state(msg)
    collector.on_state(states[4])  # a repeated state counts once in the safety figures
    for msg in policies[:2] + policies:  # two duplicates (before the episode completes)
        collector.on_sensitivity(msg)
    collector.on_sensitivity(policies[0])  # after it completed: late
    (episode,) = collector.finalize_all()
    counts = collector.counters
    assert counts["duplicates"] == 3 and counts["out_of_order"] == STEP_CAP
    assert counts["late"] == 1 and counts["gaps"] == 0 and episode.finished
    rec = EpisodeRecord.of(episode, 1.0)
    assert rec.duplicates == 3 and rec.transitions == len(episode.transitions)
    assert len(collector.safety(episode.episode).steps) == STEP_CAP + 1


def test_collector__exact_repeats_are_one_message_not_duplicates(loop) -> None:
    states = loop["states"][: STEP_CAP + 1]
    policies = [p for p in loop["policies"] if p.episode == states[0].episode]
    once = EpisodeCollector()
    for msg in states:
        once.on_state(msg)
    for msg in policies:
        once.on_sensitivity(msg)
    (reference,) = once.finalize_all()
    collector = EpisodeCollector()
    for state, policy in zip(states, [*policies, None], strict=True):
        collector.on_state(state)
        collector.on_state(copy.deepcopy(state))  # the simulator resent it, unchanged
        if policy is not None:
            collector.on_sensitivity(policy)
            collector.on_sensitivity(copy.deepcopy(policy))  # ... and the controller its answer
    (episode,) = collector.finalize_all()
    counts = collector.counters
    assert counts["repeats"] == len(states) + len(policies)
    assert counts["duplicates"] == counts["gaps"] == counts["late"] == counts["invalid"] == 0
    assert counts["states"] == len(states) and counts["policy_outputs"] == len(policies)
    assert [t.step for t in episode.transitions] == [t.step for t in reference.transitions]
    assert episode.J == reference.J and episode.finished
    # the same step with another content is no repeat: a duplicate, the first one kept
    other = SimpleNamespace(**{**vars(states[3]), "stage_cost": states[3].stage_cost + 1.0})
    conflict = EpisodeCollector()
    for msg in [*states[:4], other]:
        conflict.on_state(msg)
    assert conflict.counters["duplicates"] == 1 and conflict.counters["repeats"] == 0


def test_seeds__streams_are_distinct_and_reproducible() -> None:
    seeds = {episode_seed(7, u, i) for u in range(1, 4) for i in range(5)}
    assert len(seeds) == 15 and all(0 <= s < 2**31 for s in seeds)
    assert episode_seed(7, 1, 0) == episode_seed(7, 1, 0)
    streams = {
        episode_seed(7, 1, 0, s) for s in ("training", "evaluation", "exploration", "heldout")
    }
    assert len(streams) == 4
