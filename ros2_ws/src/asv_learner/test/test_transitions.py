"""Transition validation, Episode/EpisodeBuilder and the TransitionAssembler's joining rules."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from asv_learner.assembler import TransitionAssembler
from asv_learner.transitions import (
    Episode,
    EpisodeBuilder,
    ExclusionReason,
    Transition,
    TransitionError,
)

N_S, N_A, N_THETA = 3, 2, 4


# ---- a scripted episode: every value encodes (episode, step) so mix-ups are visible ---------


def state_of(e: int, k: int) -> np.ndarray:
    return np.array([100.0 * e + k, -k, 0.5 * k])


def cost_of(e: int, k: int) -> float:
    """Stage cost carried by state k (= L of transition k-1)."""
    return 0.0 if k == 0 else 10.0 * e + k + 0.25


def policy_of(e: int, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    pi = np.array([e + k, -(e + k)], dtype=float)
    a = pi + np.array([0.1, -0.2])
    sens = np.full((N_THETA, N_A), float(k)) + np.arange(N_THETA)[:, None]
    return pi, a, sens


def state_msg(e: int, k: int, length: int, terminated: bool = True) -> tuple:
    done = k == length
    return ("state", e, k, state_of(e, k), cost_of(e, k), done, done and terminated)


def policy_msg(e: int, k: int, ok: bool = True) -> tuple:
    pi, a, sens = policy_of(e, k)
    if not ok:
        sens = np.full_like(sens, np.nan)
    return ("policy", e, k, pi, a, sens, ok)


def messages(e: int, length: int, terminated: bool = True) -> list[tuple]:
    """In order: state 0, policy 0, state 1, ..., state K (done); no policy at the end."""
    out = []
    for k in range(length + 1):
        out.append(state_msg(e, k, length, terminated))
        if k < length:
            out.append(policy_msg(e, k))
    return out


def key(msg: tuple) -> tuple[str, int, int]:
    return msg[0], msg[1], msg[2]


def index_of(msgs: list[tuple], kind: str, e: int, k: int) -> int:
    return [key(m) for m in msgs].index((kind, e, k))


def feed(asm: TransitionAssembler, msgs: list[tuple]) -> list[Transition]:
    out: list[Transition] = []
    for kind, *args in msgs:
        if kind == "state":
            out += asm.add_state(*args)
        else:
            out += asm.add_policy(*args)
    return out


def check_transition(t: Transition, e: int, k: int, length: int, terminated: bool = True) -> None:
    pi, a, sens = policy_of(e, k)
    assert (t.episode, t.step) == (e, k)
    np.testing.assert_array_equal(t.state, state_of(e, k))
    np.testing.assert_array_equal(t.next_state, state_of(e, k + 1))
    np.testing.assert_array_equal(t.policy_action, pi)
    np.testing.assert_array_equal(t.action, a)
    np.testing.assert_array_equal(t.policy_sensitivity, sens)
    assert t.stage_cost == cost_of(e, k + 1)  # L of k -> k+1 arrives with state k+1
    assert t.terminal == (k == length - 1)
    assert t.solver_ok


def no_anomalies(asm: TransitionAssembler) -> None:
    c = asm.counters
    assert (c.gaps, c.duplicates, c.out_of_order, c.failed_solves, c.excluded) == (0, 0, 0, 0, 0)
    assert (c.invalid, c.late) == (0, 0)


# ---- TransitionAssembler ------------------------------------------------------------------


def test_assembler__in_order__emits_every_transition_and_finalises() -> None:
    asm = TransitionAssembler()
    length = 5
    emitted = feed(asm, messages(0, length))
    assert [t.step for t in emitted] == list(range(length))
    for t in emitted:
        check_transition(t, 0, t.step, length)
    (episode,) = asm.pop_episodes()
    assert asm.pop_episodes() == []
    assert asm.pending_episodes == ()
    assert episode.length == length and episode.success and episode.complete
    assert episode.J == pytest.approx(sum(cost_of(0, k) for k in range(1, length + 1)))
    assert [t.step for t in episode.transitions] == list(range(length))
    no_anomalies(asm)
    assert (asm.counters.transitions, asm.counters.episodes) == (length, 1)


def test_assembler__policies_arrive_after_next_state__same_transitions() -> None:
    length = 4
    msgs = messages(0, length)
    states = [m for m in msgs if m[0] == "state"]
    policies = [m for m in msgs if m[0] == "policy"]
    # sensitivity k published after the simulator already answered with state k+1
    delayed = [states[0]]
    for k in range(length):
        delayed += [states[k + 1], policies[k]]
    asm = TransitionAssembler()
    emitted = feed(asm, delayed)
    assert sorted(t.step for t in emitted) == list(range(length))
    for t in emitted:
        check_transition(t, 0, t.step, length)
    assert len(asm.pop_episodes()) == 1
    no_anomalies(asm)


@pytest.mark.parametrize("seed", range(5))
def test_assembler__random_interleaving_of_in_order_streams__same_transitions(seed: int) -> None:
    rng = np.random.default_rng(seed)
    length = 6
    msgs = messages(0, length)
    states = [m for m in msgs if m[0] == "state"]
    policies = [m for m in msgs if m[0] == "policy"]
    merged, i, j = [], 0, 0
    while i < len(states) or j < len(policies):
        if j == len(policies) or (i < len(states) and rng.random() < 0.5):
            merged.append(states[i])
            i += 1
        else:
            merged.append(policies[j])
            j += 1
    asm = TransitionAssembler()
    emitted = feed(asm, merged)
    assert sorted(t.step for t in emitted) == list(range(length))
    for t in emitted:
        check_transition(t, 0, t.step, length)
    (episode,) = asm.pop_episodes()
    assert [t.step for t in episode.transitions] == list(range(length))
    no_anomalies(asm)


def expected_out_of_order(msgs: list[tuple]) -> int:
    """Messages whose step is below one already seen on the same stream (independent count)."""
    seen: dict[str, int] = {}
    count = 0
    for kind, _e, k, *_ in msgs:
        if k < seen.get(kind, -1):
            count += 1
        seen[kind] = max(seen.get(kind, -1), k)
    return count


@pytest.mark.parametrize("seed", range(5))
def test_assembler__shuffled_streams__counts_out_of_order_and_still_assembles(seed: int) -> None:
    rng = np.random.default_rng(100 + seed)
    length = 6
    msgs = messages(0, length)
    order = rng.permutation(len(msgs))
    # keep the done state last so the episode cannot close before everything arrived
    shuffled = [msgs[i] for i in order if msgs[i][0] != "state" or msgs[i][2] != length]
    shuffled.append(state_msg(0, length, length))
    asm = TransitionAssembler()
    emitted = feed(asm, shuffled)
    assert sorted(t.step for t in emitted) == list(range(length))
    for t in emitted:
        check_transition(t, 0, t.step, length)
    assert asm.counters.out_of_order == expected_out_of_order(shuffled)
    assert asm.counters.out_of_order > 0
    c = asm.counters
    assert (c.gaps, c.duplicates, c.failed_solves, c.excluded) == (0, 0, 0, 0)


def test_assembler__out_of_order_state__counted_and_used() -> None:
    length = 5
    msgs = messages(0, length)
    i3 = index_of(msgs, "state", 0, 3)
    i4 = index_of(msgs, "state", 0, 4)
    msgs[i3], msgs[i4] = msgs[i4], msgs[i3]
    asm = TransitionAssembler()
    emitted = feed(asm, msgs)
    assert asm.counters.out_of_order == 1
    assert sorted(t.step for t in emitted) == list(range(length))
    (episode,) = asm.pop_episodes()
    assert episode.n_excluded == 0


def test_assembler__duplicates__dropped_and_first_message_wins() -> None:
    length = 4
    msgs = messages(0, length)
    bogus_state = ("state", 0, 2, np.full(N_S, -999.0), 777.0, False, False)
    pi, a, sens = policy_of(0, 1)
    bogus_policy = ("policy", 0, 1, pi * 0, a * 0, sens * 0, True)
    msgs.insert(index_of(msgs, "state", 0, 2) + 1, bogus_state)
    msgs.insert(index_of(msgs, "policy", 0, 1) + 1, bogus_policy)
    msgs.insert(index_of(msgs, "policy", 0, 1) + 1, policy_msg(0, 1))  # an identical repeat
    asm = TransitionAssembler()
    emitted = feed(asm, msgs)
    assert asm.counters.duplicates == 3
    assert sorted(t.step for t in emitted) == list(range(length))
    for t in emitted:
        check_transition(t, 0, t.step, length)
    (episode,) = asm.pop_episodes()
    assert episode.count(ExclusionReason.DUPLICATE) == 3
    assert episode.n_excluded == 0 and episode.complete
    c = asm.counters
    assert (c.gaps, c.out_of_order, c.failed_solves, c.excluded) == (0, 0, 0, 0)


def test_assembler__missing_state__two_slots_lost_and_j_incomplete() -> None:
    length = 6
    msgs = [m for m in messages(0, length) if key(m) != ("state", 0, 3)]
    asm = TransitionAssembler()
    emitted = feed(asm, msgs)
    assert sorted(t.step for t in emitted) == [0, 1, 4, 5]
    assert asm.pop_episodes() == []  # cannot know the state will never come
    assert asm.pending_episodes == (0,)
    episode = asm.finalize(0)
    assert asm.counters.gaps == 1
    assert asm.counters.excluded == 2
    assert episode.excluded_steps == (2, 3)
    assert episode.count(ExclusionReason.GAP) == 2
    assert not episode.complete and np.isnan(episode.J)
    assert np.isnan(episode.stage_costs[2])  # L(s_2, a_2) was carried by the lost state 3
    assert episode.stage_costs[3] == cost_of(0, 4)
    assert episode.success  # it did dock; only the data is incomplete
    assert asm.pop_episodes() == []  # finalize returns, it does not queue


def test_assembler__missing_policy__one_slot_lost_and_j_still_exact() -> None:
    length = 5
    msgs = [m for m in messages(0, length) if key(m) != ("policy", 0, 2)]
    asm = TransitionAssembler()
    feed(asm, msgs)
    episode = asm.finalize(0)
    assert (asm.counters.gaps, asm.counters.excluded) == (1, 1)
    assert episode.excluded_steps == (2,)
    assert episode.complete
    assert episode.J == pytest.approx(sum(cost_of(0, k) for k in range(1, length + 1)))


def test_assembler__failed_solve__excluded_with_reason_and_cost_kept() -> None:
    length = 5
    msgs = [policy_msg(0, 2, ok=False) if key(m) == ("policy", 0, 2) else m for m in messages(0, 5)]
    asm = TransitionAssembler()
    emitted = feed(asm, msgs)
    assert sorted(t.step for t in emitted) == [0, 1, 3, 4]
    (episode,) = asm.pop_episodes()  # complete: every message arrived
    assert asm.counters.failed_solves == 1
    assert asm.counters.excluded == 1
    assert asm.counters.gaps == 0
    assert episode.excluded_steps == (2,)
    assert episode.count(ExclusionReason.FAILED_SOLVE) == 1
    assert all(t.solver_ok for t in episode.transitions)
    assert episode.complete
    assert episode.J == pytest.approx(sum(cost_of(0, k) for k in range(1, length + 1)))
    reasons = [x.reason for x in asm.log]
    assert reasons == [ExclusionReason.FAILED_SOLVE]


@pytest.mark.parametrize("bootstrap", [False, True])
def test_assembler__truncated_episode__terminal_flag_follows_option(bootstrap: bool) -> None:
    length = 3
    asm = TransitionAssembler(bootstrap_truncated=bootstrap)
    emitted = feed(asm, messages(0, length, terminated=False))
    (episode,) = asm.pop_episodes()
    assert episode.truncated and not episode.terminated and not episode.success
    assert emitted[-1].terminal is (not bootstrap)
    assert not any(t.terminal for t in emitted[:-1])


def test_assembler__late_invalid_and_terminal_policy_messages() -> None:
    length = 3
    asm = TransitionAssembler()
    feed(asm, messages(0, length))
    assert asm.pop_episodes()
    # a policy output for the final state is expected traffic, not an anomaly, even late
    assert asm.add_policy(*policy_msg(0, length)[1:]) == []
    no_anomalies(asm)
    assert asm.add_state(*state_msg(0, 1, length)[1:]) == []
    assert asm.add_policy(*policy_msg(0, 1)[1:]) == []
    assert asm.counters.late == 2  # they arrived after the episode closed

    asm2 = TransitionAssembler()
    msgs = messages(1, length)
    nan_state = ("state", 1, 2, np.array([np.nan, 0.0, 0.0]), 1.0, False, False)
    msgs = [nan_state if key(m) == ("state", 1, 2) else m for m in msgs]
    msgs.append(("state", 1, length + 1, state_of(1, 9), 1.0, False, False))  # after done
    msgs.append(("policy", 1, 0, np.zeros(N_A), np.zeros(N_A + 1), np.zeros((N_THETA, N_A)), True))
    feed(asm2, msgs)
    assert asm2.counters.invalid == 3
    episode = asm2.finalize(1)
    assert episode.excluded_steps == (1, 2)
    # three rejected messages plus slots 1 and 2, lost to the NaN state
    assert episode.count(ExclusionReason.INVALID) == 5
    assert asm2.counters.gaps == 0  # the message came, it was malformed: invalid, not a gap
    # the terminal-state policy before finalisation is ignored quietly
    asm3 = TransitionAssembler()
    msgs = messages(2, length)
    msgs.insert(-1, policy_msg(2, length))
    feed(asm3, msgs)
    no_anomalies(asm3)


def test_assembler__two_episodes_interleaved__kept_apart() -> None:
    a, b = messages(0, 4), messages(1, 3)
    merged = [m for pair in itertools.zip_longest(a, b) for m in pair if m is not None]
    asm = TransitionAssembler()
    emitted = feed(asm, merged)
    assert sorted((t.episode, t.step) for t in emitted) == [(0, k) for k in range(4)] + [
        (1, k) for k in range(3)
    ]
    for t in emitted:
        check_transition(t, t.episode, t.step, 4 if t.episode == 0 else 3)
    assert sorted(e.episode for e in asm.pop_episodes()) == [0, 1]
    no_anomalies(asm)


def test_assembler__unfinished_episode_finalised__cut_off_not_success() -> None:
    asm = TransitionAssembler()
    feed(asm, messages(0, 6)[:7])  # states 0..3, policies 0..2
    episode = asm.finalize(0)
    assert not episode.finished and not episode.success
    assert episode.length == 3 and len(episode.transitions) == 3
    assert asm.counters.gaps == 0


def test_assembler__max_pending__evicts_oldest_episode() -> None:
    asm = TransitionAssembler(max_pending=2)
    for e in range(3):
        feed(asm, messages(e, 4)[:3])
    assert asm.pending_episodes == (1, 2)
    (evicted,) = asm.pop_episodes()
    assert evicted.episode == 0 and not evicted.finished


def test_assembler__vessel_shapes__six_states_fourteen_by_five_sensitivity() -> None:
    asm = TransitionAssembler()
    rng = np.random.default_rng(0)
    s = rng.normal(size=(3, 6))
    asm.add_state(0, 0, s[0], 0.0, False, False)
    asm.add_policy(0, 0, np.zeros(5), np.ones(5), rng.normal(size=(14, 5)), True)
    (t,) = asm.add_state(0, 1, s[1], 2.5, True, True)
    assert t.policy_sensitivity.shape == (14, 5) and t.n_theta == 14 and t.n_action == 5
    assert t.terminal


# ---- Transition, Episode, EpisodeBuilder --------------------------------------------------


def make_transition(k: int = 0, e: int = 0, **overrides: object) -> Transition:
    pi, a, sens = policy_of(e, k)
    fields = dict(
        episode=e,
        step=k,
        state=state_of(e, k),
        policy_action=pi,
        action=a,
        stage_cost=cost_of(e, k + 1),
        next_state=state_of(e, k + 1),
        policy_sensitivity=sens,
        terminal=False,
    )
    fields.update(overrides)
    return Transition(**fields)  # type: ignore[arg-type]


@pytest.mark.parametrize(
    "overrides, field",
    [
        ({"state": np.zeros((2, 3))}, "state"),
        ({"next_state": np.zeros(4)}, "next_state"),
        ({"state": [0.0, np.inf, 0.0]}, "state"),
        ({"action": np.zeros(3)}, "action"),
        ({"policy_action": [np.nan, 0.0]}, "policy_action"),
        ({"policy_sensitivity": np.zeros((N_THETA, N_A + 1))}, "policy_sensitivity"),
        ({"policy_sensitivity": np.zeros(N_THETA)}, "policy_sensitivity"),
        ({"stage_cost": float("nan")}, "stage_cost"),
        ({"step": -1}, "step"),
        ({"episode": 1.5}, "episode"),
        ({"terminal": 1}, "terminal"),
    ],
)
def test_transition__invalid_fields__raise_naming_the_field(overrides: dict, field: str) -> None:
    with pytest.raises(TransitionError, match=field):
        make_transition(**overrides)


def test_transition__arrays_are_read_only_copies() -> None:
    s = state_of(0, 0)
    t = make_transition(state=s)
    s[0] = 42.0
    assert t.state[0] != 42.0
    with pytest.raises(ValueError):
        t.state[0] = 1.0


def test_transition__failed_solve_may_carry_nan_sensitivity() -> None:
    t = make_transition(policy_sensitivity=np.full((N_THETA, N_A), np.nan), solver_ok=False)
    assert not t.solver_ok


def test_episode_builder__flags_duplicates_failed_solves_gaps_and_sorts() -> None:
    b = EpisodeBuilder(3)
    assert b.add(make_transition(2, 3))
    assert b.add(make_transition(0, 3))  # out of order: used
    assert not b.add(make_transition(0, 3, stage_cost=99.0))  # duplicate: first wins
    assert not b.add(make_transition(3, 3, solver_ok=False, action=[np.nan, 0.0]))
    assert b.add(make_transition(5, 3, terminal=True))
    with pytest.raises(TransitionError, match="episode 4"):
        b.add(make_transition(1, 4))
    ep = b.build(terminated=True, truncated=False)
    assert (b.duplicates, b.out_of_order, b.failed_solves) == (1, 1, 1)
    assert [t.step for t in ep.transitions] == [0, 2, 5]
    assert ep.length == 6
    assert ep.excluded_steps == (1, 3, 4)
    assert ep.count(ExclusionReason.GAP) == 2 and ep.count(ExclusionReason.FAILED_SOLVE) == 1
    assert ep.stage_costs[0] == cost_of(3, 1)  # not the duplicate's 99
    assert ep.stage_costs[3] == cost_of(3, 4)  # the failed solve's cost still counts for J
    assert np.isnan(ep.stage_costs[1]) and not ep.complete


def test_episode__rejects_inconsistent_contents() -> None:
    t0, t1 = make_transition(0), make_transition(1)
    costs = [t0.stage_cost, t1.stage_cost]
    with pytest.raises(TransitionError, match="increasing"):
        Episode(episode=0, transitions=(t1, t0), stage_costs=costs)
    with pytest.raises(TransitionError, match="terminal"):
        Episode(episode=0, transitions=(make_transition(0, terminal=True), t1), stage_costs=costs)
    with pytest.raises(TransitionError, match="failed solve"):
        Episode(episode=0, transitions=(make_transition(0, solver_ok=False),), stage_costs=[1.25])
    with pytest.raises(TransitionError, match="stage cost"):
        Episode(episode=0, transitions=(t0, t1), stage_costs=[0.0, 0.0])
    with pytest.raises(TransitionError, match="both"):
        Episode(episode=0, transitions=(), stage_costs=[], terminated=True, truncated=True)
    ep = Episode(episode=0, transitions=(t0, t1), stage_costs=costs)
    arrays = ep.arrays
    assert arrays.states.shape == (2, N_S)
    assert arrays.policy_sensitivities.shape == (2, N_THETA, N_A)
