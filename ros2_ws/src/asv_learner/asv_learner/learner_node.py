"""Learner node ``asv_learner`` (SPEC section 6): MPC-LSTD-based DPG (Algorithm 1) online.

Subscriptions (reliable, depth >= 1000) to ``vessel_state`` and ``policy_sensitivity`` feed an
:class:`~asv_learner.learning_loop.EpisodeCollector` keyed by (episode, step); it counts
gaps, duplicates and out-of-order messages. A worker thread (the executor spins elsewhere,
so service futures complete) drives the run:

1. wait for the controller's parameter services and the simulator's ``reset_episode``;
2. theta: from the checkpoint if there is one (then pushed to the controller first, so a
   restarted learner resumes with the same theta and update index), else the controller's;
3. per update: the controller's exploration settings, m episodes (reset with a derived seed,
   retried on a lost response; wait for the done state), the update (learning_loop), the push
   of theta_after with ``set_parameters_atomically`` (a rejection stops the run with its
   reason; theta and the checkpoint stay), the checkpoint (atomic), a ``learning_update``;
4. optionally one evaluation episode without exploration; a final status; exit 0.

Progress goes to ``learner_status`` (std_msgs/String, JSON). SIGINT/SIGTERM stop the worker
between two steps of this sequence; the checkpoint is only ever replaced atomically.
"""

from __future__ import annotations

import json
import math
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from rcl_interfaces.srv import GetParameters, SetParametersAtomically
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from std_msgs.msg import String

from asv_learner.checkpoint import Checkpoint, CheckpointError, load_checkpoint, save_checkpoint
from asv_learner.experiment import (
    UpdateRecord,
    evaluate,
    evaluation_seeds,
    history_record,
    is_evaluation_tag,
    run_update,
)
from asv_learner.learner_node_config import NODE_NAME, LearnerNodeConfig
from asv_learner.learning_loop import (
    EpisodeCollector,
    LearningError,
    episode_record,
    episode_seed,
    outcome_from_episode,
    screen_episode,
)
from asv_learner.rollout import EpisodeOutcome, EpisodeSpec
from asv_learner.transitions import Episode
from asv_mpc_controller.exploration import ExplorationConfig
from asv_mpc_controller.theta import THETA
from asv_msgs.msg import LearningUpdate, PolicySensitivity, VesselState
from asv_msgs.srv import ResetEpisode
from asv_sim.config_io import ConfigError, to_mapping
from asv_sim.qos import reliable_qos
from asv_sim.ros_params import ConfigParameters, reject_unknown_overrides


class LearnerError(RuntimeError):
    """The run cannot go on (a service missing or refusing, theta rejected)."""


class _Stopped(Exception):
    """The node is shutting down."""


def _json_safe(value: Any) -> Any:
    """JSON value with non-finite floats as null (strict JSON for any reader)."""
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


class LearnerNode(Node):
    """See the module docstring. ``exit_code`` is set when the run ends (``finished``)."""

    def __init__(
        self,
        node_name: str = NODE_NAME,
        *,
        context: Any = None,
        parameter_overrides: list[Parameter] | None = None,
        autostart: bool = True,
        **kwargs: Any,
    ) -> None:
        super().__init__(
            node_name, context=context, parameter_overrides=parameter_overrides, **kwargs
        )
        self._params = ConfigParameters(self, LearnerNodeConfig)
        reject_unknown_overrides(self)
        cfg = self.config
        self.learner_config = cfg.learner_config()
        self.collector = EpisodeCollector(bootstrap_truncated=cfg.bootstrap_truncated)
        group = ReentrantCallbackGroup()
        inputs = reliable_qos(cfg.qos_depth)
        self._inputs = (
            self.create_subscription(
                VesselState, cfg.state_topic, self.collector.on_state, inputs, callback_group=group
            ),
            self.create_subscription(
                PolicySensitivity,
                cfg.sensitivity_topic,
                self.collector.on_sensitivity,
                inputs,
                callback_group=group,
            ),
        )
        self._update_pub = self.create_publisher(
            LearningUpdate, cfg.update_topic, reliable_qos(100, latched=True)
        )
        self._status_pub = self.create_publisher(
            String, cfg.status_topic, reliable_qos(10, latched=True)
        )
        prefix = cfg.controller_service_prefix
        self._set_theta = self.create_client(
            SetParametersAtomically, f"{prefix}/set_parameters_atomically", callback_group=group
        )
        self._get_params = self.create_client(
            GetParameters, f"{prefix}/get_parameters", callback_group=group
        )
        self._reset = self.create_client(ResetEpisode, cfg.reset_service, callback_group=group)
        self.theta: np.ndarray | None = None
        self.update_index = 0
        self.history: list[dict[str, Any]] = []
        self.evaluation: dict[str, Any] | None = None
        self.initial_evaluation: dict[str, Any] | None = None
        self._controller_theta: np.ndarray | None = None
        self._controller_exploration: dict[str, Any] | None = None
        self._current_update = 0
        self._update_episodes = 0
        self._update_costs: list[float] = []
        self._update_seeds: dict[str, int] = {}
        self._update_records: list[dict[str, Any]] = []
        self.exit_code: int | None = None
        self.error: str | None = None
        self.finished = threading.Event()
        self._stop = threading.Event()
        self._status: dict[str, Any] = {"phase": "starting"}
        self._worker = threading.Thread(target=self._run, name="asv_learner", daemon=True)
        self.get_logger().info(
            f"learner ready: {cfg.updates} update(s) of {cfg.episodes_per_update} episode(s); "
            f"waiting for {self.resolve_service_name(self._reset.srv_name)} and "
            f"{self.resolve_service_name(self._set_theta.srv_name)}"
        )
        if autostart:
            self.start()

    @property
    def config(self) -> LearnerNodeConfig:
        return self._params.config

    def start(self) -> None:
        if not self._worker.is_alive() and not self.finished.is_set():
            self._worker.start()

    def stop(self, timeout: float = 10.0) -> None:
        """Stop the worker (between two steps) and wait for it."""
        self._stop.set()
        if self._worker.is_alive() and threading.current_thread() is not self._worker:
            self._worker.join(timeout)

    def destroy_node(self) -> None:
        self.stop()
        super().destroy_node()

    # --- worker -----------------------------------------------------------------------------
    def _run(self) -> None:
        try:
            self._learn()
            self.exit_code = 0
        except _Stopped:
            self.exit_code = 0
            self._publish_status(phase="stopped")
        except Exception as exc:  # every failure ends the run with a reason, never silently
            stopping = self._stop.is_set() or not self.context.ok()
            self.exit_code = 0 if stopping else 1
            if not stopping:
                self.error = f"{type(exc).__name__}: {exc}"
                if not isinstance(exc, LearnerError | LearningError | CheckpointError):
                    self.get_logger().error(traceback.format_exc())
                self.get_logger().error(f"learning stopped: {self.error}")
                self._publish_status(phase="error", error=self.error)
        finally:
            self.finished.set()

    def _check_stop(self) -> None:
        if self._stop.is_set() or not self.context.ok():
            raise _Stopped

    def _learn(self) -> None:
        cfg = self.config
        self._publish_status(phase="waiting", updates=cfg.updates)
        self._wait_for_peers()
        theta = self._initial_theta()
        estimator = cfg.make_estimator()
        experiment = cfg.experiment_config()
        seeds = evaluation_seeds(cfg.seed, cfg.evaluation_episodes)
        if self.initial_evaluation is None and seeds:  # the learning curve's point 0: theta_0
            self._begin_update(0, phase="evaluating", of=len(seeds))
            ev = evaluate(self, theta, seeds, "u0 evaluation")
            self.initial_evaluation = ev.to_dict()
            self._save(theta)
        previous = self._previous_gradient()
        for u in range(self.update_index + 1, cfg.updates + 1):
            self._begin_update(u, phase="collecting", of=cfg.batch_episodes() + len(seeds))
            rec = run_update(self, estimator, theta, u, experiment, seeds, previous)
            self._publish_status(phase="updating", update=u)
            # the controller may hold the last evaluated candidate: it must hold theta_after
            self._push_theta(rec.theta_after)
            theta, previous = rec.theta_after, rec.gradient_z
            self._commit(u, theta, rec)
        if cfg.final_evaluation:
            self._evaluate(theta)
        self._publish_status(
            phase="done",
            update=self.update_index,
            J=[r.get("J_mean") for r in self.history],
            J_evaluation=self.learning_curve(),
            final_J=None if self.evaluation is None else self.evaluation["J"],
        )

    def _previous_gradient(self) -> np.ndarray | None:
        """The last update's gradient (momentum across a restart)."""
        if not self.history or "gradient_z" not in self.history[-1]:
            return None
        return np.asarray(self.history[-1]["gradient_z"], dtype=float)

    def learning_curve(self) -> list[float | None]:
        """Evaluation J of theta_0 and of theta after each update (None where unknown)."""
        out: list[float | None] = [
            None if self.initial_evaluation is None else self.initial_evaluation["J_mean"]
        ]
        for r in self.history:
            ev = r.get("evaluation")
            out.append(out[-1] if not ev else ev["J_mean"])
        return out

    # --- episodes as the experiment's runner ----------------------------------------------------
    def _begin_update(self, update: int, phase: str, of: int | None = None) -> None:
        """Start the episodes of update ``update`` (0: the evaluation of theta_0); ``of``: how
        many it runs when no step is shortened (progress reports)."""
        self._update_episodes = 0
        self._update_costs: list[float] = []
        self._update_seeds: dict[str, int] = {}
        self._update_records: list[dict[str, Any]] = []
        self._current_update = update
        self._publish_status(phase=phase, update=update, updates=self.config.updates, of=of)

    def run_many(self, specs: list[EpisodeSpec]) -> list[EpisodeOutcome]:
        """Run episode specs over ROS (:class:`~asv_learner.experiment.EpisodeRunner`)."""
        return [self._run_spec(s) for s in specs]

    def _run_spec(self, spec: EpisodeSpec) -> EpisodeOutcome:
        """One spec: theta and exploration on the controller, reset with its seed, wait for
        the episode. An episode that cannot be used (cut off, messages missing, another
        theta) is run again, up to ``service_retries`` times; the record says why."""
        cfg = self.config
        theta = np.asarray(spec.theta, dtype=float)
        evaluating = is_evaluation_tag(spec.tag)
        self._update_episodes += 1
        counts = self.collector.counters
        self._publish_status(
            phase="evaluating" if evaluating else "collecting",
            update=self._current_update,
            episode=self._update_episodes,
            J=self._update_costs,
            messages={k: counts[k] for k in ("gaps", "duplicates", "out_of_order", "late")},
        )
        for attempt in range(1, cfg.service_retries + 1):
            self._ensure_controller_theta(theta, force=attempt > 1)
            self._set_exploration(spec.exploration, spec.exploration_seed)
            started = time.monotonic()
            episode, abandoned = self._run_episode(spec.seed)
            for e in abandoned:
                self.get_logger().warning(f"episode {e.episode} abandoned: not used")
            reason = screen_episode(episode, self.collector.first_theta(episode.episode), theta)
            rec = episode_record(episode, self.learner_config.gamma, reason)
            rec.update(seed=spec.seed, tag=spec.tag)
            self._update_records.append(rec)
            if not reason:
                break
            self.get_logger().warning(
                f"episode {episode.episode} ({spec.tag}) not usable: {reason} "
                f"(attempt {attempt}/{cfg.service_retries})"
            )
        else:
            raise LearnerError(f"{spec.tag}: no usable episode in {cfg.service_retries} attempts")
        outcome = outcome_from_episode(
            spec, episode, self.collector.safety(episode.episode), time.monotonic() - started
        )
        if not evaluating:
            self._update_costs.append(outcome.cost)
        self._update_seeds[str(episode.episode)] = spec.seed
        self.get_logger().info(
            f"update {self._current_update} {spec.tag} (episode {episode.episode}): "
            f"K={outcome.steps} J={outcome.cost:.4g} docked={outcome.docked} clearance="
            f"{outcome.min_clearance:.3f} outside S={outcome.docking_steps_outside_s} "
            f"({outcome.wall_time:.1f} s)"
        )
        return outcome

    def _set_exploration(self, exploration: ExplorationConfig, seed: int | None) -> None:
        """The controller's exploration for the next episode (set only when it changes)."""
        values: dict[str, Any] = {"exploration.enabled": bool(exploration.enabled)}
        if exploration.enabled:
            values.update(
                {
                    "exploration.space": exploration.space,
                    "exploration.std_fraction": float(exploration.std_fraction),
                    "exploration.angle_std": float(exploration.angle_std),
                    "exploration.correlation_time": float(exploration.correlation_time),
                    "exploration.decay": 1.0,
                    "exploration.seed": int(seed if seed is not None else exploration.seed),
                }
            )
        if values != self._controller_exploration:
            self._set_controller(values)
            self._controller_exploration = values

    # --- start-up -----------------------------------------------------------------------------
    def _wait_for_peers(self) -> None:
        cfg = self.config
        deadline = time.monotonic() + cfg.startup_timeout
        for client, who in (
            (self._set_theta, f"controller node {cfg.controller_service_prefix!r}"),
            (self._get_params, f"controller node {cfg.controller_service_prefix!r}"),
            (self._reset, "simulator"),
        ):
            while not client.service_is_ready():
                self._check_stop()
                if time.monotonic() > deadline:
                    raise LearnerError(
                        f"service {client.srv_name} not available after {cfg.startup_timeout} s:"
                        f" is the {who} running (same ROS_DOMAIN_ID, parameter controller_node)?"
                    )
                time.sleep(0.05)
        for sub in self._inputs:  # matched with a publisher, not only seen in the graph
            while sub.get_publisher_count() < 1:
                self._check_stop()
                if time.monotonic() > deadline:
                    raise LearnerError(
                        f"no publisher of {sub.topic_name} matched after {cfg.startup_timeout} s"
                    )
                time.sleep(0.05)
        # the updates and the status are volatile for the recorder: it must be matched before
        # the first one is published (the nodes started before this one may discover it late)
        match_deadline = time.monotonic() + cfg.output_match_timeout
        while min(self.output_subscribers()) < 1 and time.monotonic() < match_deadline:
            self._check_stop()
            time.sleep(0.05)
        if min(self.output_subscribers()) < 1:
            self.get_logger().info(
                f"no subscriber of {cfg.update_topic} / {cfg.status_topic} after "
                f"{cfg.output_match_timeout} s: going on (nothing records them)"
            )
        self._sleep(cfg.discovery_settle)

    def _initial_theta(self) -> np.ndarray:
        path = Path(self.config.checkpoint_path)
        if not path.exists():
            theta = self._read_controller_theta()
            self.get_logger().info(f"no checkpoint at {path}: theta from the controller {theta}")
            self.theta = theta
            return theta
        ckpt = load_checkpoint(path, expected_theta_size=THETA.size)
        theta = np.array(ckpt.theta, dtype=float)
        self.update_index, self.history = ckpt.update_index, list(ckpt.history)
        self.initial_evaluation = ckpt.metadata.get("initial_evaluation")
        self.get_logger().info(f"resuming from {path}: {ckpt.update_index} update(s) done")
        self._push_theta(theta)
        self.theta = theta
        return theta

    # --- services -----------------------------------------------------------------------------
    def _sleep(self, seconds: float) -> None:
        if self._stop.wait(seconds):
            raise _Stopped

    def _call(self, client: Any, request: Any, what: str) -> Any:
        """Call with a timeout; a lost response is retried (every call here is idempotent
        but reset, whose repetition only abandons an episode, which is reported)."""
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
            self.get_logger().warning(
                f"{what}: no response within {cfg.service_timeout} s "
                f"(attempt {attempt}/{cfg.service_retries})"
            )
        raise LearnerError(f"{what}: no response after {cfg.service_retries} attempts")

    def _read_controller_theta(self) -> np.ndarray:
        names = list(THETA.slices())
        res = self._call(
            self._get_params, GetParameters.Request(names=names), "get_parameters (theta)"
        )
        if len(res.values) != len(names):
            raise LearnerError(f"controller returned {len(res.values)} of {len(names)} theta parts")
        parts = [np.asarray(parameter_value_to_python(v), dtype=float) for v in res.values]
        return np.concatenate(parts)

    def _set_controller(self, values: dict[str, Any]) -> None:
        params = [Parameter(name, value=value).to_parameter_msg() for name, value in values.items()]
        res = self._call(
            self._set_theta,
            SetParametersAtomically.Request(parameters=params),
            f"set_parameters_atomically {sorted(values)}",
        )
        if not res.result.successful:
            raise LearnerError(f"controller rejected {sorted(values)}: {res.result.reason}")

    def _push_theta(self, theta: np.ndarray) -> None:
        """theta to the controller, atomically; read back to confirm. A rejection raises (the
        caller keeps its theta and the checkpoint is not advanced)."""
        values = {
            name: Parameter(name, Parameter.Type.DOUBLE_ARRAY, [float(v) for v in theta[sl]])
            for name, sl in THETA.slices().items()
        }
        res = self._call(
            self._set_theta,
            SetParametersAtomically.Request(
                parameters=[p.to_parameter_msg() for p in values.values()]
            ),
            "set_parameters_atomically (theta)",
        )
        if not res.result.successful:
            raise LearnerError(f"controller rejected theta {theta.tolist()}: {res.result.reason}")
        back = self._read_controller_theta()
        if not np.array_equal(back, theta):
            raise LearnerError(f"controller holds theta {back.tolist()} after the update")
        self._controller_theta = back

    def _ensure_controller_theta(self, theta: np.ndarray, force: bool = False) -> None:
        """Before an episode: the controller must hold theta. Pushed when it differs from the
        last theta pushed (or ``force``: read back, e.g. the controller restarted with
        theta_0 and an episode came back with another theta)."""
        if not force and self._controller_theta is not None:
            if np.array_equal(self._controller_theta, theta):
                return
        elif force:
            held = self._read_controller_theta()
            if np.array_equal(held, theta):
                self._controller_theta = held
                return
            self.get_logger().warning(
                f"controller holds theta {held.tolist()}, expected {theta.tolist()}: pushing it"
            )
        self._push_theta(theta)

    # --- episodes -----------------------------------------------------------------------------
    def _run_episode(self, seed: int) -> tuple[Episode, list[Episode]]:
        """Reset with ``seed`` and wait for the episode; returns it and the episodes abandoned
        on the way (a lost reset response, a start that never got an answer)."""
        cfg = self.config
        abandoned: list[Episode] = []
        for attempt in range(1, cfg.service_retries + 1):
            episode_id = self._reset_episode(seed)
            abandoned += self.collector.abandon_others(episode_id)
            episode = self.collector.wait_episode(
                episode_id,
                cfg.episode_timeout,
                start_timeout=cfg.episode_start_timeout,
                should_stop=lambda: self._stop.is_set() or not self.context.ok(),
            )
            self._check_stop()
            if episode is not None:
                return episode, abandoned
            self.get_logger().warning(
                f"episode {episode_id}: no policy output within {cfg.episode_start_timeout} s "
                f"(attempt {attempt}/{cfg.service_retries}); resetting again"
            )
        raise LearnerError(f"no episode started after {cfg.service_retries} resets")

    def _reset_episode(self, seed: int) -> int:
        """reset_episode; the new episode's id. An id used before means the simulator
        restarted (its ids start again at 1): the old episodes with such ids are forgotten and
        the reset repeated, since the new episode's first messages were taken for late ones of
        the old episode (the repeated reset's id is new; the abandoned one is reported)."""
        request = ResetEpisode.Request(use_default_initial_state=True, seed=seed)
        for repeat in (False, True):
            res = self._call(self._reset, request, "reset_episode")
            if not res.success:
                raise LearnerError(f"reset_episode refused: {res.message}")
            episode_id = int(res.episode)
            if repeat or not self.collector.id_reused(episode_id):
                break
            forgotten = self.collector.forget_from(episode_id)
            self.get_logger().warning(
                f"reset_episode returned episode {episode_id}, an id used before: the simulator "
                f"restarted. Forgot episodes {forgotten}; resetting again"
            )
        return episode_id

    def _evaluate(self, theta: np.ndarray) -> None:
        """The final policy's episode: exploration off, its own seed stream."""
        cfg = self.config
        self._begin_update(self.update_index, phase="evaluating", of=1)
        seed = episode_seed(cfg.seed, self.update_index, 0, "evaluation")
        spec = EpisodeSpec(tuple(float(v) for v in theta), seed, tag="final evaluation")
        outcome = self._run_spec(spec)
        rec = dict(self._update_records[-1])
        rec.update(
            theta=theta.tolist(),
            after_update=self.update_index,
            safe=outcome.safe,
            min_clearance=outcome.min_clearance,
            docking_steps_outside_S=outcome.docking_steps_outside_s,
        )
        self.evaluation = rec
        self._save(theta)

    # --- outputs ------------------------------------------------------------------------------
    def _save(self, theta: np.ndarray) -> None:
        metadata = {
            "config": to_mapping(self.config),
            "messages": self.collector.counters,
            "initial_evaluation": self.initial_evaluation,
            "final_evaluation": self.evaluation,
        }
        ckpt = Checkpoint(
            theta=tuple(theta),
            update_index=self.update_index,
            history=tuple(self.history),
            metadata=metadata,
        )
        save_checkpoint(self.config.checkpoint_path, ckpt)

    def _commit(self, update: int, theta: np.ndarray, rec: UpdateRecord) -> None:
        record = history_record(rec, self._update_records, self.config.learning_rate)
        record["messages"] = self.collector.counters
        record["seeds"] = self._update_seeds
        self.history.append(record)
        self.update_index = update
        self.theta = theta
        self._save(theta)
        self._update_pub.publish(self._update_msg(record))
        ev = record["evaluation"]
        self.get_logger().info(
            f"update {update}: batch J={record['J_mean']:.6g} |dJ/dz|="
            f"{record['gradient_z_norm']:.4g} step x{record['step_scale']:g} "
            f"({record['safety']}); evaluation J="
            f"{'-' if ev is None else format(ev['J_mean'], '.6g')}"
        )

    def _update_msg(self, record: dict[str, Any]) -> LearningUpdate:
        msg = LearningUpdate()
        msg.header.stamp = self.get_clock().now().to_msg()
        msg.update_index = int(record["update_index"])
        msg.estimator = str(record["estimator"])
        msg.episodes = int(record["episodes_used"])
        msg.episode_costs = [float(j) for j in record["J"]]
        msg.j_estimate = float(record["J_mean"])
        msg.gradient = [float(g) for g in record["gradient"]]
        msg.gradient_norm = float(record["gradient_norm"])
        msg.gradient_normalized = [float(g) for g in record["gradient_z"]]
        msg.theta_before = [float(v) for v in record["theta_before"]]
        msg.theta_after = [float(v) for v in record["theta_after"]]
        msg.learning_rate = float(record["learning_rate"])
        msg.step_scale = float(record["step_scale"])
        msg.safety = str(record["safety"])
        ev = record["evaluation"] or {}
        msg.evaluation_costs = [float(j) for j in ev.get("J", [])]
        msg.evaluation_j = float(ev.get("J_mean", math.nan))
        msg.evaluation_min_clearance = float(ev.get("min_clearance", math.nan))
        msg.evaluation_docking_steps_outside_s = int(ev.get("docking_steps_outside_S", 0))
        msg.transitions_used = int(record["transitions_used"])
        msg.transitions_excluded = int(record["transitions_excluded"])
        msg.critic_v_condition = float(record["critic_condition"])
        msg.critic_w_condition = float(record["advantage_condition"])
        return msg

    def _publish_status(self, **fields: Any) -> None:
        self._status = {**self._status, **fields}
        try:
            text = json.dumps(_json_safe(self._status), allow_nan=False)
            self._status_pub.publish(String(data=text))
        except Exception:  # the context may be shutting down: status is best effort
            if not self._stop.is_set() and self.context.ok():
                raise

    @property
    def status(self) -> dict[str, Any]:
        return dict(self._status)

    def output_subscribers(self) -> tuple[int, int]:
        """Matched subscribers of (the learning updates, the status)."""
        return self._update_pub.get_subscription_count(), self._status_pub.get_subscription_count()

    def wait_for_outputs_acked(self, timeout: float) -> bool:
        """Block until every matched subscriber acknowledged the learning updates and the
        status (reliable), at most ``timeout`` s per publisher."""
        limit = Duration(seconds=timeout)
        return all(p.wait_for_all_acked(limit) for p in (self._update_pub, self._status_pub))


def main(args: list[str] | None = None) -> int:
    """Run the learner; 0 when the run completed or was stopped by SIGINT/SIGTERM."""
    rclpy.init(args=args)
    node: LearnerNode | None = None
    executor = SingleThreadedExecutor()
    code = 0
    try:
        node = LearnerNode()
        executor.add_node(node)
        while not (node.finished.is_set() and node.config.exit_when_done):
            executor.spin_once(timeout_sec=0.1)
        # a run can end before a monitor (the mission runner) or the recorder has discovered
        # this process: linger until both outputs are matched (latched: a late match delivers
        # the history), then until every matched subscriber acknowledged them
        linger_end = time.monotonic() + node.config.output_match_timeout
        while min(node.output_subscribers()) == 0 and time.monotonic() < linger_end:
            executor.spin_once(timeout_sec=0.05)
        for _ in range(5):  # let the final status and update reach late subscribers
            executor.spin_once(timeout_sec=0.02)
        node.wait_for_outputs_acked(2.0)  # the last update published just before the exit
        code = node.exit_code or 0
    except (KeyboardInterrupt, ExternalShutdownException):
        code = 0
    except ConfigError as exc:
        print(f"asv_learner: invalid configuration: {exc}", file=sys.stderr)
        code = 2
    except RuntimeError:
        # SIGINT/SIGTERM shut the context down asynchronously; spin_once can then fail to
        # build its wait set ("context is not valid"). That is a shutdown, not an error.
        if rclpy.ok():
            raise
    finally:
        if node is not None:
            node.stop()
            if node.exit_code not in (None, 0):
                code = node.exit_code
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()
    return code


if __name__ == "__main__":
    sys.exit(main())
