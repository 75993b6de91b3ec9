"""The join of a running system's two message streams into transitions (ROS-free): states
(with the stage cost of the transition that produced them) and policy outputs, keyed by
(episode, step), in any interleaving. The data model it builds (Transition, Episode,
EpisodeBuilder) is ``asv_learner.transitions``.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass, field

from numpy.typing import ArrayLike

from asv_learner.transitions import (
    Episode,
    EpisodeBuilder,
    Exclusion,
    ExclusionReason,
    FloatArray,
    Transition,
    TransitionError,
    _array,
    _flag,
    _index,
    _scalar,
)


@dataclass
class AssemblerCounters:
    """Running counts of a :class:`TransitionAssembler` (messages unless said otherwise).

    gaps: messages missing when their episode was finalised (states in 0..K, policy outputs
    in 0..K-1); duplicates: repeated messages dropped (the first one is kept); out_of_order:
    messages whose step is below one already received on the same stream of the same episode
    (still used -- they are keyed by step); failed_solves: policy outputs with a failed solve;
    invalid: malformed messages rejected; late: messages for an already finalised episode;
    excluded: transition slots of finalised episodes that produced no transition;
    transitions: transitions emitted; episodes: episodes finalised.
    """

    gaps: int = 0
    duplicates: int = 0
    out_of_order: int = 0
    failed_solves: int = 0
    invalid: int = 0
    late: int = 0
    excluded: int = 0
    transitions: int = 0
    episodes: int = 0

    def as_dict(self) -> dict[str, int]:
        return dict(vars(self))


@dataclass
class _StateMsg:
    state: FloatArray
    stage_cost: float
    done: bool
    terminated: bool


@dataclass
class _PolicyMsg:
    policy_action: FloatArray
    action: FloatArray
    policy_sensitivity: FloatArray
    solver_ok: bool
    theta_version: int | None


@dataclass
class _Pending:
    builder: EpisodeBuilder
    states: dict[int, _StateMsg] = field(default_factory=dict)
    policies: dict[int, _PolicyMsg] = field(default_factory=dict)
    invalid_states: set[int] = field(default_factory=set)
    invalid_policies: set[int] = field(default_factory=set)
    emitted: set[int] = field(default_factory=set)
    done_step: int | None = None
    max_state_step: int = -1
    max_policy_step: int = -1
    state_shape: tuple[int, ...] | None = None
    sensitivity_shape: tuple[int, ...] | None = None


class TransitionAssembler:
    """Joins state and policy messages keyed by (episode, step) into transitions.

    Feed it ``add_state`` for every state message s_k (with the stage cost L(s_{k-1}, a_{k-1})
    of the transition that produced it; ignored at step 0) and ``add_policy`` for every policy
    output at s_k, in any interleaving. Each call returns the transitions it completed. An
    episode is finalised automatically once its done state and every message before it have
    arrived (collect those with :meth:`pop_episodes`); otherwise call :meth:`finalize` (e.g.
    on a timeout), which returns the episode -- missing messages then become gaps. Malformed
    input is counted and logged, never raised, so a node can feed raw messages.

    ``bootstrap_truncated``: if False (default) the last transition of a truncated episode is
    terminal like a docked one (the step-cap terminal cost is the end of the objective J); if
    True it is non-terminal and LSTD bootstraps with Phi(s_K).
    ``max_pending``: when more episodes are open, the oldest is finalised (bounded memory).
    """

    def __init__(
        self,
        *,
        bootstrap_truncated: bool = False,
        max_pending: int = 8,
        log_size: int = 1000,
    ) -> None:
        if max_pending < 1:
            raise ValueError("max_pending: must be >= 1")
        self.bootstrap_truncated = bootstrap_truncated
        self.max_pending = max_pending
        self.counters = AssemblerCounters()
        self.log: deque[Exclusion] = deque(maxlen=log_size)
        self._pending: dict[int, _Pending] = {}
        self._finalised: dict[int, int | None] = {}  # episode -> its done step
        self._finished: list[Episode] = []

    # -- bookkeeping -------------------------------------------------------------------------
    @property
    def pending_episodes(self) -> tuple[int, ...]:
        return tuple(self._pending)

    def _record(self, episode: int, step: int, reason: ExclusionReason, detail: str) -> Exclusion:
        exclusion = Exclusion(episode, step, reason, detail)
        self.log.append(exclusion)
        return exclusion

    def _open(self, episode: int) -> _Pending:
        pending = self._pending.get(episode)
        if pending is None:
            if len(self._pending) >= self.max_pending:
                self._finished.append(self._close(next(iter(self._pending))))
            pending = _Pending(builder=EpisodeBuilder(episode))
            self._pending[episode] = pending
        return pending

    def _reject(
        self, pending: _Pending | None, episode: int, step: int, reason: ExclusionReason, what: str
    ) -> list[Transition]:
        if reason is ExclusionReason.INVALID:
            self.counters.invalid += 1
        elif reason is ExclusionReason.DUPLICATE:
            self.counters.duplicates += 1
        elif reason is ExclusionReason.LATE:
            self.counters.late += 1
        exclusion = self._record(episode, step, reason, what)
        if pending is not None:
            pending.builder.note(exclusion)
        return []

    # -- input -------------------------------------------------------------------------------
    def add_state(
        self,
        episode: int,
        step: int,
        state: ArrayLike,
        stage_cost: float,
        done: bool,
        terminated: bool,
    ) -> list[Transition]:
        """State s_k; ``stage_cost`` is L(s_{k-1}, a_{k-1}); ``done``: s_k ends the episode
        (``terminated``: docked, else truncated)."""
        try:
            episode = _index(episode, "episode")
            step = _index(step, "step")
        except TransitionError as exc:
            return self._reject(None, -1, -1, ExclusionReason.INVALID, f"state: {exc}")
        if episode in self._finalised:
            return self._reject(None, episode, step, ExclusionReason.LATE, "state")
        pending = self._open(episode)
        try:
            s = _array(state, "state", 1)
            cost = 0.0 if step == 0 else _scalar(stage_cost, "stage_cost")
            done_flag = _flag(done, "done")
            term_flag = _flag(terminated, "terminated")
            if term_flag and not done_flag:
                raise TransitionError("terminated without done")
            if pending.state_shape is not None and s.shape != pending.state_shape:
                raise TransitionError(f"state shape {s.shape}, episode has {pending.state_shape}")
            if pending.done_step is not None and step > pending.done_step:
                raise TransitionError(f"step after the done state {pending.done_step}")
            if done_flag and step < pending.max_state_step:
                raise TransitionError(f"done state before state {pending.max_state_step}")
        except TransitionError as exc:
            if step not in pending.states:
                pending.invalid_states.add(step)
            return self._reject(pending, episode, step, ExclusionReason.INVALID, f"state: {exc}")
        if step in pending.states:
            return self._reject(pending, episode, step, ExclusionReason.DUPLICATE, "state")
        if step < pending.max_state_step:
            self.counters.out_of_order += 1
        pending.max_state_step = max(pending.max_state_step, step)
        pending.state_shape = s.shape
        pending.invalid_states.discard(step)
        pending.states[step] = _StateMsg(s, cost, done_flag, term_flag)
        if done_flag:
            pending.done_step = step
        out = [t for k in (step - 1, step) if (t := self._try_emit(pending, k)) is not None]
        self._maybe_complete(pending)
        return out

    def add_policy(
        self,
        episode: int,
        step: int,
        policy_action: ArrayLike,
        action: ArrayLike,
        policy_sensitivity: ArrayLike,
        solver_ok: bool,
        theta_version: int | None = None,
    ) -> list[Transition]:
        """Policy output at s_k: pi_theta(s_k), applied a_k, grad_theta pi_theta(s_k)
        (n_theta x n_a), and whether the solve and its sensitivity succeeded."""
        try:
            episode = _index(episode, "episode")
            step = _index(step, "step")
        except TransitionError as exc:
            return self._reject(None, -1, -1, ExclusionReason.INVALID, f"policy: {exc}")
        if episode in self._finalised:
            if step == self._finalised[episode]:
                return []  # a policy output at the final state has no transition: not an error
            return self._reject(None, episode, step, ExclusionReason.LATE, "policy")
        pending = self._open(episode)
        if pending.done_step is not None and step == pending.done_step:
            return []  # as above
        try:
            ok = _flag(solver_ok, "solver_ok")
            pi = _array(policy_action, "policy_action", 1, finite=ok)
            a = _array(action, "action", 1, finite=ok)
            sens = _array(policy_sensitivity, "policy_sensitivity", 2, finite=ok)
            if ok and (a.shape != pi.shape or sens.shape[1] != pi.shape[0]):
                raise TransitionError(
                    f"shapes policy_action {pi.shape}, action {a.shape}, "
                    f"policy_sensitivity {sens.shape} do not match"
                )
            if ok and pending.sensitivity_shape not in (None, sens.shape):
                raise TransitionError(
                    f"policy_sensitivity shape {sens.shape}, episode has "
                    f"{pending.sensitivity_shape}"
                )
            if pending.done_step is not None and step > pending.done_step:
                raise TransitionError(f"step after the done state {pending.done_step}")
            version = None if theta_version is None else _index(theta_version, "theta_version")
        except TransitionError as exc:
            if step not in pending.policies:
                pending.invalid_policies.add(step)
            return self._reject(pending, episode, step, ExclusionReason.INVALID, f"policy: {exc}")
        if step in pending.policies:
            return self._reject(pending, episode, step, ExclusionReason.DUPLICATE, "policy")
        if step < pending.max_policy_step:
            self.counters.out_of_order += 1
        pending.max_policy_step = max(pending.max_policy_step, step)
        pending.invalid_policies.discard(step)
        if ok:
            pending.sensitivity_shape = sens.shape
        else:
            self.counters.failed_solves += 1
        pending.policies[step] = _PolicyMsg(pi, a, sens, ok, version)
        out = [t for t in (self._try_emit(pending, step),) if t is not None]
        self._maybe_complete(pending)
        return out

    # -- assembly ----------------------------------------------------------------------------
    def _terminal(self, msg: _StateMsg) -> bool:
        if not msg.done:
            return False
        return msg.terminated or not self.bootstrap_truncated

    def _try_emit(self, pending: _Pending, k: int) -> Transition | None:
        if k < 0 or k in pending.emitted:
            return None
        s0, s1, pol = pending.states.get(k), pending.states.get(k + 1), pending.policies.get(k)
        if s0 is None or s1 is None or pol is None or not pol.solver_ok:
            return None
        if s0.done:  # a done state has no successor within the episode
            return None
        try:
            transition = Transition(
                episode=pending.builder.episode,
                step=k,
                state=s0.state,
                policy_action=pol.policy_action,
                action=pol.action,
                stage_cost=s1.stage_cost,
                next_state=s1.state,
                policy_sensitivity=pol.policy_sensitivity,
                terminal=self._terminal(s1),
                solver_ok=True,
                theta_version=pol.theta_version,
            )
        except TransitionError as exc:  # e.g. action length vs. an earlier message
            pending.emitted.add(k)
            pending.builder.exclude(k, ExclusionReason.INVALID, s1.stage_cost, str(exc))
            self.counters.invalid += 1
            self._record(pending.builder.episode, k, ExclusionReason.INVALID, str(exc))
            return None
        pending.emitted.add(k)
        pending.builder.add(transition)
        self.counters.transitions += 1
        return transition

    def _maybe_complete(self, pending: _Pending) -> None:
        k_end = pending.done_step
        if k_end is None:
            return
        if all(k in pending.states for k in range(k_end + 1)) and all(
            k in pending.policies for k in range(k_end)
        ):
            self._finished.append(self._close(pending.builder.episode))

    def finalize(self, episode: int) -> Episode:
        """Close pending ``episode`` now and return it (it is not queued for pop_episodes).

        Every slot without a transition is excluded with its reason; missing messages count
        as gaps. Without a done state the episode ends at its last state received (a cut-off
        episode: neither terminated nor truncated).
        """
        return self._close(episode)

    def _close(self, episode: int) -> Episode:
        pending = self._pending.pop(episode, None)
        if pending is None:
            raise KeyError(f"episode {episode} is not pending")
        self._finalised[episode] = pending.done_step
        builder = pending.builder
        if pending.done_step is not None:
            k_len = pending.done_step
        else:
            k_len = max(pending.max_state_step, 0)
        for k in range(k_len + 1):
            if k not in pending.states and k not in pending.invalid_states:
                self.counters.gaps += 1
        for k in range(k_len):
            if k not in pending.policies and k not in pending.invalid_policies:
                self.counters.gaps += 1
        for k in range(k_len):
            if k in pending.emitted:
                continue
            s1 = pending.states.get(k + 1)
            cost = s1.stage_cost if s1 is not None else None
            pol = pending.policies.get(k)
            reason, detail = self._slot_reason(pending, k, pol)
            builder.exclude(k, reason, cost, detail)
            self._record(episode, k, reason, detail)
        done = pending.states.get(pending.done_step) if pending.done_step is not None else None
        result = builder.build(
            terminated=bool(done and done.terminated),
            truncated=bool(done and not done.terminated),
            length=k_len,
        )
        self.counters.excluded += result.n_excluded
        self.counters.episodes += 1
        return result

    @staticmethod
    def _slot_reason(
        pending: _Pending, k: int, pol: _PolicyMsg | None
    ) -> tuple[ExclusionReason, str]:
        if pol is not None and not pol.solver_ok:
            return ExclusionReason.FAILED_SOLVE, "solver_ok False"
        missing = []
        for name, present, invalid in (
            (f"state {k}", k in pending.states, k in pending.invalid_states),
            (f"policy {k}", pol is not None, k in pending.invalid_policies),
            (f"state {k + 1}", k + 1 in pending.states, k + 1 in pending.invalid_states),
        ):
            if not present:
                missing.append((name, invalid))
        if missing and all(invalid for _, invalid in missing):
            return ExclusionReason.INVALID, "invalid " + ", ".join(n for n, _ in missing)
        return ExclusionReason.GAP, "missing " + ", ".join(n for n, _ in missing)

    def forget_from(self, episode: int) -> list[int]:
        """Forget that the episodes with ids >= ``episode`` were finalised: messages with those
        ids open new episodes again instead of counting as late (for a source that numbers
        its episodes anew, e.g. a restarted simulator). Returns the ids forgotten."""
        ids = sorted(e for e in self._finalised if e >= episode)
        for e in ids:
            del self._finalised[e]
        return ids

    @property
    def finalised_episodes(self) -> tuple[int, ...]:
        return tuple(self._finalised)

    def finalize_all(self) -> list[Episode]:
        """Finalise every pending episode (e.g. at shutdown) and return them."""
        return [self.finalize(e) for e in list(self._pending)]

    def pop_episodes(self) -> list[Episode]:
        """Episodes finalised automatically (complete, or evicted by ``max_pending``) since
        the last call, in finalisation order."""
        out, self._finished = self._finished, []
        return out
