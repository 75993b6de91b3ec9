"""Transitions and episodes of the MPC-LSTD-based DPG learner (paper Algorithm 1), ROS-free.

A :class:`Transition` is one sample (s_k, pi_theta(s_k), a_k, L(s_k, a_k), s_{k+1},
grad_theta pi_theta(s_k)) of the closed loop. An :class:`Episode` holds the usable transitions
of one episode in step order, the stage cost of *every* step (for J, eq. ``J``, also of the
steps whose transition was excluded) and a record of every exclusion with its reason.

:class:`EpisodeBuilder` assembles an episode from complete transitions (e.g. offline);
``asv_learner.assembler.TransitionAssembler`` joins the two message streams of a running
system -- states (with the stage cost of the transition that produced them) and policy
outputs -- keyed by (episode, step), in any interleaving.

Conventions:
- Step k's transition needs state k, the policy output at k and state k+1; the stage cost
  L(s_k, a_k) arrives with state k+1.
- A transition is ``terminal`` when s_{k+1} ends the episode; LSTD then uses Phi(s_{k+1}) = 0.
- Data that cannot be used is never silently dropped: every rejected message or excluded
  transition slot is recorded as an :class:`Exclusion` with a :class:`ExclusionReason`.
"""

from __future__ import annotations

import operator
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
