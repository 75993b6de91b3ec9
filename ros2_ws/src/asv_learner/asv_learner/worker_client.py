"""One episode worker as the learner node drives it: a simulator + MPC controller pair in a
namespace (``/worker_3``; ``/`` is the single stack of a W = 1 run).

A :class:`WorkerClient` holds what the learner needs of one worker, created on the learner
node: the controller's parameter clients (``<ns>/<controller_node>/set_parameters_atomically``
and ``get_parameters``), the simulator's ``<ns>/reset_episode`` client, subscriptions to
``<ns>/vessel_state`` and ``<ns>/policy_sensitivity`` and an
:class:`~asv_learner.episode_collector.EpisodeCollector` of its own, so episode ids of different
simulators never mix: transitions are joined by (worker, episode, step).

:meth:`WorkerClient.run_spec` runs one :class:`~asv_learner.rollout.EpisodeSpec`: theta
pushed when it differs from what the controller holds (read back), the exploration settings
(with the spec's own noise seed, used as given: ``exploration.derive_seed`` false), the reset
with the spec's disturbance seed, the episode waited for and screened; an unusable episode
(cut off, a gap, another theta) is run again on this worker, up to ``service_retries`` times.
A worker that cannot go on raises :class:`~asv_learner.dispatch.WorkerLost` (with the records
of what it ran): a service that does not answer after ``service_retries`` attempts, an
episode that never starts, or one that stalls (``worker_stall_timeout`` s without a new
message). The dispatcher then gives the spec to another worker, with the same seed.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from typing import Any

import numpy as np
from rcl_interfaces.srv import GetParameters, SetParametersAtomically
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python

from asv_common.names import THETA_SCALE_PARAMETER
from asv_common.qos import reliable_qos
from asv_common.workers import ROOT, join_name
from asv_learner.dispatch import WorkerLost
from asv_learner.episode_collector import EpisodeCollector, EpisodeStalled, outcome_from_episode
from asv_learner.episode_record import EpisodeRecord
from asv_learner.learner_node_config import LearnerNodeConfig
from asv_learner.rollout import EpisodeOutcome, EpisodeSpec
from asv_learner.screening import EpisodeExclusion, Screening, screen_episode
from asv_learner.transitions import Episode
from asv_mpc_controller.exploration import ExplorationConfig
from asv_mpc_controller.theta import THETA
from asv_msgs.msg import PolicySensitivity, VesselState
from asv_msgs.srv import ResetEpisode


class LearnerError(RuntimeError):
    """The run cannot go on (a service missing or refusing, theta rejected)."""


class Stopped(Exception):
    """The node is shutting down."""


def episode_key(worker: str, episode: int) -> str:
    """An episode's name in the learner's records: its id in the root namespace (a W = 1
    run, as before), ``<worker>/<id>`` in a worker's (``/worker_1/4``)."""
    return str(episode) if worker == ROOT else f"{worker}/{episode}"


class WorkerClient:
    """The learner's handle on the worker in ``namespace`` (absolute); see the module
    docstring. ``should_stop()`` true: every wait ends with :class:`Stopped`."""

    def __init__(
        self,
        node: Node,
        namespace: str,
        config: LearnerNodeConfig,
        should_stop: Callable[[], bool],
        callback_group: Any = None,
    ) -> None:
        self.node, self.namespace, self.config = node, namespace, config
        self._should_stop = should_stop
        cfg = config
        self.collector = EpisodeCollector(bootstrap_truncated=cfg.learning.bootstrap_truncated)
        inputs = reliable_qos(cfg.qos_depth)
        self.state_topic = self.name(cfg.state_topic)
        self.sensitivity_topic = self.name(cfg.sensitivity_topic)
        self.inputs = (
            node.create_subscription(
                VesselState,
                self.state_topic,
                self.collector.on_state,
                inputs,
                callback_group=callback_group,
            ),
            node.create_subscription(
                PolicySensitivity,
                self.sensitivity_topic,
                self.collector.on_sensitivity,
                inputs,
                callback_group=callback_group,
            ),
        )
        self.controller = self.name(cfg.controller_node)
        self._set_params = node.create_client(
            SetParametersAtomically,
            f"{self.controller}/set_parameters_atomically",
            callback_group=callback_group,
        )
        self._get_params = node.create_client(
            GetParameters, f"{self.controller}/get_parameters", callback_group=callback_group
        )
        self._reset = node.create_client(
            ResetEpisode, self.name(cfg.reset_service), callback_group=callback_group
        )
        self.controller_theta: np.ndarray | None = None
        self._theta_scale_checked = False
        self._controller_exploration: dict[str, Any] | None = None
        self.episodes_run = 0
        self.steps_run = 0
        self.busy_time = 0.0  # s spent in episodes that were used

    def name(self, relative: str) -> str:
        """A topic/service/node name inside the worker's namespace."""
        return join_name(self.namespace, relative.strip().lstrip("/"))

    @property
    def services(self) -> tuple[Any, ...]:
        return self._set_params, self._get_params, self._reset

    def missing(self) -> list[str]:
        """What of the worker is not reachable yet (empty: ready): services not offered,
        input topics without a matched publisher."""
        out = [c.srv_name for c in self.services if not c.service_is_ready()]
        out += [s.topic_name for s in self.inputs if s.get_publisher_count() < 1]
        return out

    def state_publisher_gids(self) -> set[bytes]:
        """The endpoint GIDs of the publishers of the worker's states (a restarted simulator
        has new ones)."""
        infos = self.node.get_publishers_info_by_topic(self.state_topic)
        return {bytes(i.endpoint_gid) for i in infos}

    # --- waiting --------------------------------------------------------------------------
    def _check_stop(self) -> None:
        if self._should_stop():
            raise Stopped

    def _sleep(self, seconds: float) -> None:
        deadline = time.monotonic() + seconds
        while time.monotonic() < deadline:
            self._check_stop()
            time.sleep(min(0.005, max(0.0, deadline - time.monotonic())))

    def call(self, client: Any, request: Any, what: str) -> Any:
        """Call with a timeout; a lost response is retried (every call here is idempotent
        but reset, whose repetition only abandons an episode, which is reported). No
        response after ``service_retries`` attempts: the worker is lost."""
        cfg = self.config
        for attempt in range(1, cfg.service_retries + 1):
            self._check_stop()
            future = client.call_async(request)
            deadline = time.monotonic() + cfg.service_timeout
            while not future.done() and time.monotonic() < deadline:
                self._sleep(0.005)
            if future.done():
                result = future.result()
                if result is None:
                    raise LearnerError(f"{what}: call failed ({future.exception()})")
                return result
            client.remove_pending_request(future)
            self.node.get_logger().warning(
                f"{self.namespace} {what}: no response within {cfg.service_timeout} s "
                f"(attempt {attempt}/{cfg.service_retries})"
            )
        raise WorkerLost(
            f"{what}: no response from {client.srv_name} after {cfg.service_retries} attempts"
        )

    # --- the controller's parameters ------------------------------------------------------
    def read_theta(self) -> np.ndarray:
        names = list(THETA.slices())
        res = self.call(
            self._get_params, GetParameters.Request(names=names), "get_parameters (theta)"
        )
        if len(res.values) != len(names):
            raise LearnerError(
                f"controller {self.controller} returned {len(res.values)} of {len(names)} "
                "theta parts"
            )
        values = {
            name: parameter_value_to_python(v) for name, v in zip(names, res.values, strict=True)
        }
        try:
            return THETA.from_parameters(values)
        except ValueError as exc:
            raise LearnerError(
                f"controller {self.controller} holds no valid theta: {exc}"
            ) from None

    def read_theta_scale(self) -> np.ndarray:
        """The controller's ``theta_scale`` (its vessel's normalised coordinates of theta)."""
        res = self.call(
            self._get_params,
            GetParameters.Request(names=[THETA_SCALE_PARAMETER]),
            f"get_parameters ({THETA_SCALE_PARAMETER})",
        )
        value = parameter_value_to_python(res.values[0]) if len(res.values) == 1 else None
        if value is None or len(value) != THETA.size:
            raise LearnerError(
                f"controller {self.controller} has no {THETA_SCALE_PARAMETER} parameter "
                f"of {THETA.size} values (got {value!r}): is it this project's controller, and "
                "did its vessel_file load?"
            )
        return np.asarray(value, dtype=float)

    def check_theta_scale(self, expected: np.ndarray) -> None:
        """Before this worker's first episode: its controller's theta_scale must be the run's
        (the learner's vessel_file: the same vessel); otherwise the worker is not used
        (:class:`WorkerLost`)."""
        if self._theta_scale_checked:
            return
        try:
            held = self.read_theta_scale()
        except LearnerError as exc:
            raise WorkerLost(str(exc)) from None
        if not np.array_equal(held, expected):
            raise WorkerLost(
                f"controller {self.controller}'s {THETA_SCALE_PARAMETER} {held.tolist()} "
                f"is not the run's {np.asarray(expected).tolist()} (another vessel: the learner's "
                "vessel_file must be the workers')"
            )
        self._theta_scale_checked = True

    def set_controller(self, values: dict[str, Any]) -> None:
        params = [Parameter(name, value=value).to_parameter_msg() for name, value in values.items()]
        res = self.call(
            self._set_params,
            SetParametersAtomically.Request(parameters=params),
            f"set_parameters_atomically {sorted(values)}",
        )
        if not res.result.successful:
            raise LearnerError(
                f"controller {self.controller} rejected {sorted(values)}: {res.result.reason}"
            )

    def push_theta(self, theta: np.ndarray) -> None:
        """theta to the controller, atomically; the controller validates it (length,
        finiteness, bounds) and accepts it whole or not at all. A rejection raises (the caller
        keeps its theta and the checkpoint is not advanced)."""
        values = {
            name: Parameter(name, Parameter.Type.DOUBLE_ARRAY, part)
            for name, part in THETA.to_parameters(theta).items()
        }
        res = self.call(
            self._set_params,
            SetParametersAtomically.Request(
                parameters=[p.to_parameter_msg() for p in values.values()]
            ),
            "set_parameters_atomically (theta)",
        )
        if not res.result.successful:
            raise LearnerError(
                f"controller {self.controller} rejected theta {theta.tolist()}: {res.result.reason}"
            )
        self.controller_theta = np.array(theta, dtype=float)

    def ensure_theta(self, theta: np.ndarray, force: bool = False) -> None:
        """Before an episode: the controller must hold theta. Pushed when it differs from the
        last theta pushed (or ``force``: read back, e.g. the controller restarted with
        theta_0 and an episode came back with another theta)."""
        if not force and self.controller_theta is not None:
            if np.array_equal(self.controller_theta, theta):
                return
        elif force:
            held = self.read_theta()
            if np.array_equal(held, theta):
                self.controller_theta = held
                return
            self.node.get_logger().warning(
                f"controller {self.controller} holds theta {held.tolist()}, expected "
                f"{theta.tolist()}: pushing it"
            )
        self.push_theta(theta)

    def set_exploration(self, exploration: ExplorationConfig, seed: int | None) -> None:
        """The controller's exploration for the next episode (set only when it changes). The
        noise seed is the spec's, used as given (``derive_seed`` false): the noise is a
        function of the spec, not of the episode id this worker's simulator gives it."""
        values: dict[str, Any] = {"exploration.enabled": bool(exploration.enabled)}
        if exploration.enabled:
            values.update(
                {
                    "exploration.space": exploration.space,
                    "exploration.std_fraction": float(exploration.std_fraction),
                    "exploration.angle_std": float(exploration.angle_std),
                    "exploration.correlation_time": float(exploration.correlation_time),
                    "exploration.seed": int(seed if seed is not None else exploration.seed),
                    "exploration.derive_seed": False,
                }
            )
        if values != self._controller_exploration:
            self.set_controller(values)
            self._controller_exploration = values

    # --- episodes -------------------------------------------------------------------------
    def run_spec(
        self, spec: EpisodeSpec, gamma: float
    ) -> tuple[EpisodeOutcome, list[EpisodeRecord]]:
        """One spec on this worker (see the module docstring): its outcome and the records of
        every episode run for it (the unusable ones first). Raises WorkerLost with those
        records in ``details``."""
        cfg = self.config
        theta = np.asarray(spec.theta, dtype=float)
        records: list[EpisodeRecord] = []
        for attempt in range(1, cfg.service_retries + 1):
            try:
                self.ensure_theta(theta, force=attempt > 1)
                self.set_exploration(spec.exploration, spec.exploration_seed)
                started = time.monotonic()
                episode, abandoned = self.run_episode(spec.seed)
            except EpisodeStalled as exc:
                lost = Screening.excluded(EpisodeExclusion.WORKER_LOST, f"worker lost: {exc}")
                records.append(self._record(exc.episode, spec, gamma, lost))
                raise WorkerLost(str(exc), records) from None
            except WorkerLost as exc:
                raise WorkerLost(str(exc), records) from None
            for e in abandoned:
                self.node.get_logger().warning(
                    f"{self.namespace} episode {e.episode} abandoned: not used"
                )
            screening = screen_episode(episode, self.collector.first_theta(episode.episode), theta)
            records.append(self._record(episode, spec, gamma, screening))
            if screening.used:
                break
            self.node.get_logger().warning(
                f"{self.namespace} episode {episode.episode} ({spec.tag}) not usable: {screening} "
                f"(attempt {attempt}/{cfg.service_retries})"
            )
        else:
            raise LearnerError(f"{spec.tag}: no usable episode in {cfg.service_retries} attempts")
        wall = time.monotonic() - started
        outcome = outcome_from_episode(spec, episode, self.collector.safety(episode.episode), wall)
        self.episodes_run += 1
        self.steps_run += outcome.steps
        self.busy_time += wall
        return outcome, records

    def _record(
        self, episode: Episode, spec: EpisodeSpec, gamma: float, screening: Screening
    ) -> EpisodeRecord:
        return EpisodeRecord.of(
            episode, gamma, screening, seed=spec.seed, tag=spec.tag, worker=self.namespace
        )

    def run_episode(self, seed: int) -> tuple[Episode, list[Episode]]:
        """Reset with ``seed`` and wait for the episode; returns it and the episodes abandoned
        on the way (a lost reset response, a start that never got an answer). Raises
        WorkerLost when no episode starts after ``service_retries`` resets and
        EpisodeStalled when it stops moving."""
        cfg = self.config
        abandoned: list[Episode] = []
        for attempt in range(1, cfg.service_retries + 1):
            episode_id = self.reset_episode(seed)
            abandoned += self.collector.abandon_others(episode_id)
            episode = self.collector.wait_episode(
                episode_id,
                cfg.episode_timeout,
                start_timeout=cfg.episode_start_timeout,
                stall_timeout=cfg.worker_stall_timeout,
                should_stop=self._should_stop,
            )
            self._check_stop()
            if episode is not None:
                return episode, abandoned
            self.node.get_logger().warning(
                f"{self.namespace} episode {episode_id}: no policy output within "
                f"{cfg.episode_start_timeout} s (attempt {attempt}/{cfg.service_retries}); "
                "resetting again"
            )
        raise WorkerLost(f"no episode started after {cfg.service_retries} resets")

    def reset_episode(self, seed: int) -> int:
        """reset_episode; the new episode's id. An id used before means the simulator
        restarted (its ids start again at 1): the old episodes with such ids are forgotten and
        the reset repeated, since the new episode's first messages were taken for late ones of
        the old episode (the repeated reset's id is new; the abandoned one is reported)."""
        request = ResetEpisode.Request(use_default_initial_state=True, seed=seed)
        for repeat in (False, True):
            res = self.call(self._reset, request, "reset_episode")
            if not res.success:
                raise LearnerError(f"{self._reset.srv_name} refused: {res.message}")
            episode_id = int(res.episode)
            if repeat or not self.collector.id_reused(episode_id):
                break
            forgotten = self.collector.forget_from(episode_id)
            self.node.get_logger().warning(
                f"{self._reset.srv_name} returned episode {episode_id}, an id used before: the "
                f"simulator restarted. Forgot episodes {forgotten}; resetting again"
            )
        return episode_id


__all__ = ["LearnerError", "Stopped", "WorkerClient", "episode_key"]
