"""learning_loop on real closed-loop transitions (ROS-free MPC + simulator, short episodes)."""

from __future__ import annotations

import copy
import dataclasses
import os
from types import SimpleNamespace

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import pytest  # noqa: E402

from asv_learner.config import LearnerConfig  # noqa: E402
from asv_learner.dpg import dpg_update  # noqa: E402
from asv_learner.learner_node_config import LearnerNodeConfig  # noqa: E402
from asv_learner.learning_loop import (  # noqa: E402
    EpisodeCollector,
    compute_update,
    episode_seed,
    exploration_parameters,
    update_from_messages,
)
from asv_learner.transitions import EpisodeBuilder, Transition  # noqa: E402
from asv_mpc_controller.exploration import ExplorationConfig  # noqa: E402
from asv_mpc_controller.mpc_config import load_mpc_config  # noqa: E402
from asv_mpc_controller.policy import MpcPolicy  # noqa: E402
from asv_mpc_controller.theta import THETA, THETA_0, THETA_LOWER, THETA_UPPER  # noqa: E402
from asv_sim.scenario import Scenario, load_scenario_config  # noqa: E402
from asv_sim.simulator import Simulator  # noqa: E402
from asv_sim.vessel import load_vessel  # noqa: E402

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
        policy.reset_episode(i)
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


def plain_config(**overrides) -> LearnerConfig:
    """The node's core config with no step limits (the plain projected step)."""
    node = LearnerNodeConfig(
        episodes_per_update=EPISODES, updates=1, trust_region=0.0, max_relative_change=0.0
    )
    return dataclasses.replace(node.learner_config(), **overrides)


def test_update__moves_theta_by_minus_alpha_gradient_and_records_the_batch(loop) -> None:
    cfg = plain_config(learning_rate=1e-3)
    out = update_from_messages(loop["states"], loop["policies"], cfg, update_index=1)
    rec = out.record
    assert not out.skipped and rec["skip_reason"] == ""
    assert np.array_equal(rec["theta_before"], THETA_0)  # theta of the first message
    gradient = np.array(rec["gradient"])
    assert gradient.shape == (THETA.size,) and np.all(np.isfinite(gradient))
    assert rec["gradient_norm"] == pytest.approx(np.linalg.norm(gradient), rel=1e-12)
    assert rec["gradient_norm"] > 0.0
    expected = np.clip(THETA_0 - 1e-3 * gradient, THETA_LOWER, THETA_UPPER)  # eq. update theta
    np.testing.assert_allclose(out.theta_after, expected, rtol=1e-15, atol=0.0)
    assert rec["theta_after"] == out.theta_after.tolist()
    assert not np.array_equal(out.theta_after, THETA_0)
    # the same update straight from the core on episodes built independently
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
    episodes = [b.build(terminated=False, truncated=True) for _, b in sorted(builders.items())]
    core = dpg_update(episodes, THETA_0, cfg)
    np.testing.assert_array_equal(core.gradient, gradient)
    # what the record says about the batch
    assert rec["update_index"] == 1 and rec["learning_rate"] == 1e-3
    assert rec["episodes_used"] == EPISODES and rec["episodes_excluded"] == []
    np.testing.assert_allclose(rec["J"], loop["J"], rtol=1e-12)
    assert rec["J_mean"] == pytest.approx(np.mean(loop["J"]), rel=1e-12)
    for e in rec["episodes"]:
        assert e["length"] == STEP_CAP and e["truncated"] and not e["terminated"]
        assert e["theta_versions"] == [0] and e["used"]
    n_ok = sum(p.solver_status == 0 and p.sensitivity_valid for p in loop["policies"])
    assert rec["transitions_used"] == n_ok
    assert rec["transitions_used"] + rec["transitions_excluded"] == EPISODES * STEP_CAP
    assert rec["critic_condition"] >= 1.0 and np.isfinite(rec["critic_condition"])
    assert rec["advantage_condition"] >= 1.0
    assert rec["theta_versions"] == [0]
    assert rec["messages"]["gaps"] == 0 and rec["messages"]["duplicates"] == 0


def test_update__projection_and_limits_keep_theta_in_the_controller_box(loop) -> None:
    g = THETA.slices()["theta_g"]
    theta = THETA_0.copy()
    theta[g] = THETA_UPPER[g]  # at theta_g's upper bound
    policies = [SimpleNamespace(**{**vars(p), "theta": list(theta)}) for p in loop["policies"]]
    big = update_from_messages(loop["states"], policies, plain_config(learning_rate=10.0))
    after = big.theta_after
    assert np.all(after >= THETA_LOWER) and np.all(after <= THETA_UPPER)
    assert big.record["projected"], "a step of alpha = 10 must hit a bound"
    proposed = theta - 10.0 * np.array(big.record["gradient"])
    np.testing.assert_array_equal(after, np.clip(proposed, THETA_LOWER, THETA_UPPER))
    capped = update_from_messages(
        loop["states"], policies, plain_config(learning_rate=10.0, trust_region=0.05)
    )
    assert capped.record["trust_region_active"]
    assert np.linalg.norm(capped.theta_after - theta) <= 0.05 + 1e-12


def test_update__failed_solve_gap_and_foreign_theta_are_excluded_and_reported(loop) -> None:
    cfg = plain_config()
    policies = list(loop["policies"])
    states = list(loop["states"])
    failed = policies[3]  # episode 1: a failed solve excludes only its transition
    policies[3] = SimpleNamespace(**{**vars(failed), "solver_status": 1})
    ep2 = [s for s in states if s.episode == states[-1].episode]
    states.remove(ep2[5])  # episode 2: a lost state -> the episode is incomplete
    out = update_from_messages(states, policies, cfg)
    rec = out.record
    first, second = rec["episodes"]
    assert first["used"] and first["slots_excluded"] == {"failed_solve": 1}
    assert not second["used"] and "incomplete" in second["excluded_reason"]
    assert rec["episodes_excluded"] == [{"episode": second["episode"], "reason": ANY_REASON}]
    assert rec["transitions_used"] == STEP_CAP - 1
    by_reason = rec["transitions_excluded_by_reason"]
    assert by_reason["failed_solve"] == 1 and by_reason["gap"] == 2  # slots 4 and 5 lost s_5
    assert rec["messages"]["gaps"] == 1
    assert rec["J"] == [first["J"]]
    # a batch collected with another theta is refused episode by episode: update skipped
    foreign = [SimpleNamespace(**{**vars(p), "theta": list(THETA_0 * 1.01)}) for p in policies]
    skipped = update_from_messages(states, foreign, cfg, theta=THETA_0)
    assert skipped.skipped and "no usable episode" in skipped.record["skip_reason"]
    assert all("theta other" in e["reason"] for e in skipped.record["episodes_excluded"][:1])
    np.testing.assert_array_equal(skipped.theta_after, THETA_0)


class _AnyReason:
    def __eq__(self, other: object) -> bool:
        return isinstance(other, str) and other.startswith("incomplete")


ANY_REASON = _AnyReason()


def test_collector__duplicates_and_out_of_order_are_counted_not_used(loop) -> None:
    collector = EpisodeCollector()
    states = loop["states"][: STEP_CAP + 1]
    policies = [p for p in loop["policies"] if p.episode == states[0].episode]
    for msg in reversed(states):  # out of order
        collector.on_state(msg)
    for msg in policies[:2] + policies:  # two duplicates (before the episode completes)
        collector.on_sensitivity(msg)
    collector.on_sensitivity(policies[0])  # after it completed: late
    (episode,) = collector.finalize_all()
    counts = collector.counters
    assert counts["duplicates"] == 2 and counts["out_of_order"] == STEP_CAP
    assert counts["late"] == 1 and counts["gaps"] == 0 and episode.finished
    same = compute_update([episode], THETA_0, plain_config(), 1)
    assert same.record["episodes"][0]["duplicates"] == 2
    assert same.record["transitions_used"] == len(episode.transitions)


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


def test_seeds_and_exploration_schedule() -> None:
    seeds = {episode_seed(7, u, i) for u in range(1, 4) for i in range(5)}
    assert len(seeds) == 15 and all(0 <= s < 2**31 for s in seeds)
    assert episode_seed(7, 1, 0) == episode_seed(7, 1, 0)
    assert episode_seed(7, 1, 0, "evaluation") != episode_seed(7, 1, 0)
    cfg = dataclasses.replace(plain_config(), exploration_std_fraction=0.1, exploration_decay=0.5)
    first, third = exploration_parameters(cfg, 1, 0), exploration_parameters(cfg, 3, 0)
    assert first["exploration.enabled"] and first["exploration.decay"] == 1.0
    assert first["exploration.std_fraction"] == pytest.approx(0.1)
    assert third["exploration.std_fraction"] == pytest.approx(0.025)
    assert first["exploration.seed"] != third["exploration.seed"]
