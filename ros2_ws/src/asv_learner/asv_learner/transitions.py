"""Transitions and episodes of the MPC-LSTD-based DPG learner (paper Algorithm 1), ROS-free.

A :class:`Transition` is one sample (s_k, pi_theta(s_k), a_k, L(s_k, a_k), s_{k+1},
grad_theta pi_theta(s_k)) of the closed loop. An :class:`Episode` holds the usable transitions
of one episode in step order, the stage cost of *every* step (for J, eq. ``J``, also of the
steps whose transition was excluded) and a record of every exclusion with its reason.

:class:`EpisodeBuilder` assembles an episode from complete transitions (e.g. offline);
:class:`TransitionAssembler` joins the two message streams of a running system -- states
(with the stage cost of the transition that produced them) and policy outputs -- keyed by
(episode, step), in any interleaving.

Conventions:
- Step k's transition needs state k, the policy output at k and state k+1; the stage cost
  L(s_k, a_k) arrives with state k+1.
- A transition is ``terminal`` when s_{k+1} ends the episode; LSTD then uses Phi(s_{k+1}) = 0.
- Data that cannot be used is never silently dropped: every rejected message or excluded
  transition slot is recorded as an :class:`Exclusion` with a :class:`ExclusionReason`.
"""

from __future__ import annotations

import operator
from collections import deque
from dataclasses import dataclass, field
from enum import Enum
from functools import cached_property
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

FloatArray = NDArray[np.float64]


class TransitionError(ValueError):
    """A transition or episode is malformed (shape, finiteness, ordering)."""


class ExclusionReason(str, Enum):
    """Why a message or a transition slot was not used."""

    FAILED_SOLVE = "failed_solve"  # the MPC solve (or its sensitivity) failed at step k
    DUPLICATE = "duplicate"  # a second message/transition for an (episode, step) already held
    GAP = "gap"  # a message needed for the slot never arrived
    INVALID = "invalid"  # a message was malformed (shape, NaN/inf, after the episode's end)
    LATE = "late"  # a message arrived after its episode was finalised


@dataclass(frozen=True)
class Exclusion:
    """One rejected message or excluded transition slot, with its reason."""

    episode: int
    step: int
    reason: ExclusionReason
    detail: str = ""

    def to_dict(self) -> dict[str, Any]:
        return {
            "episode": self.episode,
            "step": self.step,
            "reason": self.reason.value,
            "detail": self.detail,
        }


def _index(value: object, name: str) -> int:
    if isinstance(value, bool | np.bool_):
        raise TransitionError(f"{name}: expected a non-negative integer, got {value!r}")
    try:
        out = operator.index(value)  # type: ignore[arg-type]
    except TypeError:
        raise TransitionError(f"{name}: expected a non-negative integer, got {value!r}") from None
    if out < 0:
        raise TransitionError(f"{name}: expected a non-negative integer, got {out}")
    return out


def _flag(value: object, name: str) -> bool:
    if not isinstance(value, bool | np.bool_):
        raise TransitionError(f"{name}: expected a bool, got {value!r}")
    return bool(value)


def _array(value: ArrayLike, name: str, ndim: int, *, finite: bool = True) -> FloatArray:
    """Read-only float copy of ``value`` with ``ndim`` dimensions (finite unless told)."""
    try:
        arr = np.array(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise TransitionError(f"{name}: not a numeric array ({exc})") from None
    if arr.ndim != ndim:
        raise TransitionError(f"{name}: expected a {ndim}-D array, got shape {arr.shape}")
    if arr.size == 0:
        raise TransitionError(f"{name}: empty array")
    if finite and not np.all(np.isfinite(arr)):
        raise TransitionError(f"{name}: contains NaN or inf")
    arr.setflags(write=False)
    return arr


def _scalar(value: object, name: str) -> float:
    try:
        out = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise TransitionError(f"{name}: expected a real number, got {value!r}") from None
    if not np.isfinite(out):
        raise TransitionError(f"{name}: must be finite, got {out}")
    return out


@dataclass(frozen=True, eq=False)
class Transition:
    """One closed-loop sample k -> k+1 of episode ``episode``.

    Shapes: state and next_state (n_s,), policy_action and action (n_a,),
    policy_sensitivity (n_theta, n_a) = grad_theta pi_theta(s_k) (eq. ``sensetivity``).
    ``stage_cost`` is L(s_k, a_k). ``terminal``: s_{k+1} ends the episode (Phi(s_{k+1}) = 0).
    ``solver_ok`` False marks a failed MPC solve: such a transition is kept only as a record
    (its policy_action, action and policy_sensitivity may be NaN) and is never learned from.
    """

    episode: int
    step: int
    state: FloatArray
    policy_action: FloatArray
    action: FloatArray
    stage_cost: float
    next_state: FloatArray
    policy_sensitivity: FloatArray
    terminal: bool
    solver_ok: bool = True
    theta_version: int | None = None

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "episode", _index(self.episode, "episode"))
        put(self, "step", _index(self.step, "step"))
        put(self, "terminal", _flag(self.terminal, "terminal"))
        put(self, "solver_ok", _flag(self.solver_ok, "solver_ok"))
        if self.theta_version is not None:
            put(self, "theta_version", _index(self.theta_version, "theta_version"))
        ok = self.solver_ok
        state = _array(self.state, "state", 1)
        next_state = _array(self.next_state, "next_state", 1)
        if next_state.shape != state.shape:
            raise TransitionError(
                f"next_state: shape {next_state.shape} differs from state {state.shape}"
            )
        policy_action = _array(self.policy_action, "policy_action", 1, finite=ok)
        action = _array(self.action, "action", 1, finite=ok)
        if action.shape != policy_action.shape:
            raise TransitionError(
                f"action: shape {action.shape} differs from policy_action {policy_action.shape}"
            )
        sensitivity = _array(self.policy_sensitivity, "policy_sensitivity", 2, finite=ok)
        if sensitivity.shape[1] != policy_action.shape[0]:
            raise TransitionError(
                f"policy_sensitivity: shape {sensitivity.shape} is not (n_theta, n_a) with "
                f"n_a = {policy_action.shape[0]}"
            )
        put(self, "state", state)
        put(self, "next_state", next_state)
        put(self, "policy_action", policy_action)
        put(self, "action", action)
        put(self, "policy_sensitivity", sensitivity)
        put(self, "stage_cost", _scalar(self.stage_cost, "stage_cost"))

    @property
    def n_theta(self) -> int:
        return int(self.policy_sensitivity.shape[0])

    @property
    def n_action(self) -> int:
        return int(self.policy_action.shape[0])


@dataclass(frozen=True, eq=False)
class EpisodeArrays:
    """The usable transitions of an episode stacked into arrays (K' = number of transitions)."""

    states: FloatArray  # (K', n_s)
    next_states: FloatArray  # (K', n_s)
    stage_costs: FloatArray  # (K',)
    terminal: NDArray[np.bool_]  # (K',)
    policy_actions: FloatArray  # (K', n_a)
    actions: FloatArray  # (K', n_a)
    policy_sensitivities: FloatArray  # (K', n_theta, n_a)


@dataclass(frozen=True, eq=False)
class Episode:
    """One episode: usable transitions in step order, all stage costs and all exclusions.

    ``stage_costs[k]`` is L(s_k, a_k) for k = 0..K-1 (NaN where no message carried it);
    ``length`` is K. ``transitions`` never contain a failed solve; the steps without a
    transition are ``excluded_steps`` and ``exclusions`` says why (it also lists dropped
    duplicate messages, which do not cost a slot). ``terminated``: the episode reached the
    dock (success); ``truncated``: it hit the step cap (failure); neither: it was cut off.
    """

    episode: int
    transitions: tuple[Transition, ...]
    stage_costs: FloatArray
    terminated: bool = False
    truncated: bool = False
    exclusions: tuple[Exclusion, ...] = field(default=())

    def __post_init__(self) -> None:
        put = object.__setattr__
        put(self, "episode", _index(self.episode, "episode"))
        put(self, "terminated", _flag(self.terminated, "terminated"))
        put(self, "truncated", _flag(self.truncated, "truncated"))
        if self.terminated and self.truncated:
            raise TransitionError("an episode cannot be both terminated and truncated")
        costs = np.array(self.stage_costs, dtype=np.float64).reshape(-1)
        costs.setflags(write=False)
        put(self, "stage_costs", costs)
        transitions = tuple(self.transitions)
        put(self, "transitions", transitions)
        put(self, "exclusions", tuple(self.exclusions))
        length = costs.shape[0]
        previous = -1
        for t in transitions:
            if not isinstance(t, Transition):
                raise TransitionError(f"transitions: expected Transition, got {type(t).__name__}")
            if t.episode != self.episode:
                raise TransitionError(
                    f"transition of episode {t.episode} in episode {self.episode}"
                )
            if t.step <= previous:
                raise TransitionError(
                    f"transitions must have strictly increasing steps: {t.step} after {previous}"
                )
            previous = t.step
            if t.step >= length:
                raise TransitionError(f"transition step {t.step} beyond episode length {length}")
            if not t.solver_ok:
                raise TransitionError(f"step {t.step}: a failed solve cannot be a used transition")
            if t.terminal and t.step != length - 1:
                raise TransitionError(f"step {t.step}: only the last step can be terminal")
            if costs[t.step] != t.stage_cost:
                raise TransitionError(f"step {t.step}: stage cost differs from stage_costs")
        if transitions:
            first = transitions[0]
            for t in transitions[1:]:
                if t.state.shape != first.state.shape or (
                    t.policy_sensitivity.shape != first.policy_sensitivity.shape
                ):
                    raise TransitionError(
                        f"step {t.step}: shapes differ from step {first.step} in the same episode"
                    )

    @property
    def length(self) -> int:
        """K, the number of steps (transitions k -> k+1, k = 0..K-1) of the episode."""
        return int(self.stage_costs.shape[0])

    @property
    def success(self) -> bool:
        """The episode reached the dock."""
        return self.terminated

    @property
    def finished(self) -> bool:
        """The episode ended (docked or step cap) rather than being cut off."""
        return self.terminated or self.truncated

    @property
    def complete(self) -> bool:
        """Every stage cost is known, so J is exact."""
        return bool(np.all(np.isfinite(self.stage_costs)))

    @property
    def J(self) -> float:  # the paper's name (eq. J, gamma = 1)
        """Sum of the stage costs (NaN if a stage cost is missing, see ``complete``)."""
        return float(np.sum(self.stage_costs))

    @property
    def excluded_steps(self) -> tuple[int, ...]:
        used = {t.step for t in self.transitions}
        return tuple(k for k in range(self.length) if k not in used)

    @property
    def n_excluded(self) -> int:
        return self.length - len(self.transitions)

    def count(self, reason: ExclusionReason) -> int:
        """Number of exclusion records with ``reason``."""
        return sum(1 for e in self.exclusions if e.reason is reason)

    @property
    def theta_versions(self) -> frozenset[int]:
        return frozenset(t.theta_version for t in self.transitions if t.theta_version is not None)

    @cached_property
    def arrays(self) -> EpisodeArrays:
        """Stacked arrays of the usable transitions (computed once)."""
        ts = self.transitions
        if ts:
            n_s = ts[0].state.shape[0]
            n_theta, n_a = ts[0].policy_sensitivity.shape
        else:
            n_s, n_theta, n_a = 0, 0, 0
        k = len(ts)
        out = EpisodeArrays(
            states=np.array([t.state for t in ts], dtype=np.float64).reshape(k, n_s),
            next_states=np.array([t.next_state for t in ts], dtype=np.float64).reshape(k, n_s),
            stage_costs=np.array([t.stage_cost for t in ts], dtype=np.float64),
            terminal=np.array([t.terminal for t in ts], dtype=bool),
            policy_actions=np.array([t.policy_action for t in ts], dtype=np.float64).reshape(
                k, n_a
            ),
            actions=np.array([t.action for t in ts], dtype=np.float64).reshape(k, n_a),
            policy_sensitivities=np.array(
                [t.policy_sensitivity for t in ts], dtype=np.float64
            ).reshape(k, n_theta, n_a),
        )
        for value in vars(out).values():
            value.setflags(write=False)
        return out


class EpisodeBuilder:
    """Builds an :class:`Episode` from complete transitions, flagging what it cannot use.

    - a transition of another episode is refused (TransitionError: a caller bug);
    - a failed solve (``solver_ok`` False) is excluded (FAILED_SOLVE), its stage cost kept for J;
    - a second transition for a step already held is dropped (DUPLICATE), the first wins;
    - a transition for a step lower than one already added is counted in ``out_of_order``
      and used: transitions are keyed by step and self-contained, so arrival order does not
      change them (the Episode is sorted);
    - steps below the episode length with neither a transition nor an exclusion become GAP
      exclusions at :meth:`build`, with an unknown (NaN) stage cost.
    """

    def __init__(self, episode: int) -> None:
        self.episode = _index(episode, "episode")
        self._transitions: dict[int, Transition] = {}
        self._costs: dict[int, float] = {}
        self._exclusions: list[Exclusion] = []
        self._excluded_steps: set[int] = set()
        self._max_step = -1
        self.duplicates = 0
        self.out_of_order = 0
        self.failed_solves = 0

    def _taken(self, step: int) -> bool:
        return step in self._transitions or step in self._excluded_steps

    def _note_order(self, step: int) -> None:
        if step < self._max_step:
            self.out_of_order += 1
        self._max_step = max(self._max_step, step)

    def add(self, transition: Transition) -> bool:
        """Add a transition; True if it will be learned from."""
        if transition.episode != self.episode:
            raise TransitionError(
                f"transition of episode {transition.episode} given to the builder of "
                f"episode {self.episode}"
            )
        step = transition.step
        if self._taken(step):
            self.duplicates += 1
            self._exclusions.append(
                Exclusion(self.episode, step, ExclusionReason.DUPLICATE, "transition")
            )
            return False
        self._note_order(step)
        self._costs[step] = transition.stage_cost
        if not transition.solver_ok:
            self.failed_solves += 1
            self.exclude(step, ExclusionReason.FAILED_SOLVE, transition.stage_cost)
            return False
        self._transitions[step] = transition
        return True

    def exclude(
        self,
        step: int,
        reason: ExclusionReason,
        stage_cost: float | None = None,
        detail: str = "",
    ) -> None:
        """Record that slot ``step`` yields no transition (its stage cost still counts in J)."""
        step = _index(step, "step")
        if self._taken(step):
            raise TransitionError(f"step {step} of episode {self.episode} is already decided")
        if stage_cost is not None:
            self._costs[step] = _scalar(stage_cost, "stage_cost")
        self._excluded_steps.add(step)
        self._max_step = max(self._max_step, step)
        self._exclusions.append(Exclusion(self.episode, step, reason, detail))

    def note(self, exclusion: Exclusion) -> None:
        """Record a rejected message that does not decide a slot (e.g. a duplicate message)."""
        self._exclusions.append(exclusion)

    def build(
        self,
        *,
        terminated: bool,
        truncated: bool,
        length: int | None = None,
    ) -> Episode:
        """The episode of K = ``length`` steps (default: highest step seen + 1)."""
        k_len = self._max_step + 1 if length is None else _index(length, "length")
        if k_len <= self._max_step:
            raise TransitionError(f"length {k_len} but step {self._max_step} was added")
        exclusions = list(self._exclusions)
        for step in range(k_len):
            if not self._taken(step):
                exclusions.append(
                    Exclusion(self.episode, step, ExclusionReason.GAP, "no transition")
                )
        costs = np.full(k_len, np.nan)
        for step, cost in self._costs.items():
            costs[step] = cost
        transitions = tuple(self._transitions[k] for k in sorted(self._transitions))
        return Episode(
            episode=self.episode,
            transitions=transitions,
            stage_costs=costs,
            terminated=terminated,
            truncated=truncated,
            exclusions=tuple(exclusions),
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
