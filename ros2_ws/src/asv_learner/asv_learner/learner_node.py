"""Learner node ``asv_learner`` (docs/learning.md): MPC-LSTD-based DPG (Algorithm 1) online.

The episodes run on workers: simulator + controller pairs, each in a namespace of its own
(``workers``: ``""`` = this node's namespace, the single stack of a W = 1 run; a mission with
W > 1 lists ``/worker_0`` ...), and with ``discover_workers`` on any other namespace that offers
a ``reset_episode`` service (a worker started by hand on another host), from its next episode
on (:class:`~asv_learner.worker_pool.WorkerPool`: adoption, loss, return). Each worker has a
:class:`~asv_learner.worker_client.WorkerClient`: its subscriptions
(reliable, depth >= 1000) to ``<ns>/vessel_state`` and ``<ns>/policy_sensitivity`` feed an
:class:`~asv_learner.episode_collector.EpisodeCollector` of its own, keyed by (episode, step), so
transitions are joined by (worker, episode, step). A learning thread (the executor spins
elsewhere, so service futures complete) drives the run:

1. wait for every configured worker's controller parameter services and ``reset_episode``;
2. theta: the learner owns it. From the checkpoint if there is one (then pushed to every
   worker's controller first, so a restarted learner resumes with the same theta and update
   index), else theta_0, this node's ``theta_l`` ... ``theta_g`` parameters (read-only; default
   ``THETA_0``); theta's normalised coordinates from this node's ``vessel_file`` (as the offline
   update computes them). Each worker's controller is checked once, before its first episode,
   to share them (its read-only ``theta_scale``: the same vessel); every theta an episode runs
   with is pushed to its controller, which validates it;
3. per update: the estimator's episode specs handed to idle workers
   (:func:`~asv_learner.dispatch.dispatch`, one thread per worker; the spec's theta and
   exploration set on the worker before its episode, results in spec order), the update
   (asv_learner.experiment), the push of theta_after to every worker with
   ``set_parameters_atomically`` (a rejection stops the run with its reason; theta and the
   checkpoint stay), the checkpoint (atomic), a ``learning_update``. A worker that dies or
   stalls mid-episode is marked lost (status, checkpoint, log) and its spec runs again on
   another worker with the same seeds; a lost worker whose simulator restarted (new endpoint)
   or that delivers messages again (its link came back: a worker on another host cut off
   longer than ``worker_stall_timeout``) is used again from the next batch on;
4. optionally one evaluation episode without exploration; a final status; exit 0.

Progress goes to ``learner_status`` (asv_msgs/LearnerStatus, built by
``asv_learner.learner_status``). SIGINT/SIGTERM stop the worker between two steps of this
sequence; the checkpoint is only ever replaced atomically.
"""

from __future__ import annotations

import dataclasses
import sys
import threading
import time
import traceback
from pathlib import Path
from typing import Any

import numpy as np
import rclpy
from rclpy.callback_groups import ReentrantCallbackGroup
from rclpy.duration import Duration
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter

from asv_common import names
from asv_common.config_io import ConfigError, to_mapping
from asv_common.diagnostics import DiagnosticsPublisher, diagnostic_name
from asv_common.executors import make_executor
from asv_common.node_signals import sigint_stops_through_rclpy
from asv_common.qos import reliable_qos
from asv_common.ros_params import ConfigParameters, reject_unknown_overrides
from asv_common.workers import normalize_namespace
from asv_learner.checkpoint import Checkpoint, CheckpointError, load_checkpoint, save_checkpoint
from asv_learner.dispatch import (
    DispatchReport,
    DispatchStopped,
    NoWorkerLeft,
    WorkerLost,
    dispatch,
)
from asv_learner.episode_collector import EpisodeCollector
from asv_learner.episode_record import EpisodeRecord
from asv_learner.experiment import (
    Evaluation,
    UpdateRecord,
    evaluation_seeds,
    history_record,
    is_evaluation_tag,
    run_experiment,
)
from asv_learner.learner_diagnostics import learner_diagnostic
from asv_learner.learner_node_config import NODE_NAME, LearnerNodeConfig, check_renamed
from asv_learner.learner_phase import LearnerPhase
from asv_learner.learner_status import status_message
from asv_learner.learning_update_msg import learning_update_message
from asv_learner.rollout import EpisodeOutcome, EpisodeSpec
from asv_learner.seeds import episode_seed
from asv_learner.worker_client import LearnerError, WorkerClient, episode_key
from asv_learner.worker_client import Stopped as _Stopped
from asv_learner.worker_pool import WorkerPool
from asv_model.vessel import load_vessel
from asv_mpc_controller.theta import THETA, coordinates_for_vessel
from asv_mpc_controller.theta_parameters import declare_theta_parameters, theta_from_node
from asv_msgs.msg import LearnerStatus, LearningUpdate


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
        check_renamed(getattr(self, "_parameter_overrides", {}), f"{node_name}: ")
        self._params = ConfigParameters(self, LearnerNodeConfig)
        declare_theta_parameters(self, "theta_0, the run's start", read_only=True)
        reject_unknown_overrides(self)
        cfg = self.config
        try:
            self.theta_0 = theta_from_node(self)
        except ValueError as exc:  # a params file's theta_0: wrong length, NaN, out of bounds
            raise ConfigError(f"theta_0: {exc}") from None
        # the run's normalised coordinates of theta: its vessel's (ConfigError if it does not load)
        self.coordinates = coordinates_for_vessel(load_vessel(cfg.vessel_file or None))
        self.learner_config = cfg.learning
        self._group = ReentrantCallbackGroup()
        self._stop = threading.Event()
        self._lock = threading.RLock()  # status, records and workers: several threads
        base = self.get_namespace()
        self.configured_workers = tuple(normalize_namespace(ns, base) for ns in cfg.workers)
        self.pool = WorkerPool(
            self, cfg, self.configured_workers, self._stopping, self._group, self._lock
        )
        self._update_pub = self.create_publisher(
            LearningUpdate, cfg.update_topic, reliable_qos(100, latched=True)
        )
        self._status_pub = self.create_publisher(
            LearnerStatus, cfg.status_topic, reliable_qos(10, latched=True)
        )
        self.theta: np.ndarray | None = None
        self.update_index = 0
        self.history: list[dict[str, Any]] = []
        self.evaluation: dict[str, Any] | None = None
        self.initial_evaluation: dict[str, Any] | None = None
        self._current_update = 0
        self._update_episodes = 0
        self._update_costs: list[float] = []
        self._update_seeds: dict[str, int] = {}
        self._update_records: list[EpisodeRecord] = []
        self.exit_code: int | None = None
        self.error: str | None = None
        self.finished = threading.Event()
        self._status: dict[str, Any] = {"phase": LearnerPhase.STARTING}
        self._reported: dict[str, int] = {}
        if cfg.diagnostics_period > 0.0:
            DiagnosticsPublisher(self, cfg.diagnostics_period, self.diagnostics)
        self._worker = threading.Thread(target=self._run, name="asv_learner", daemon=True)
        waits = " and ".join(
            f"{w._reset.srv_name} and {w._set_params.srv_name}"
            for w in (self.workers[ns] for ns in self.configured_workers)
        )
        joining = " (and any worker that joins)" if cfg.discover_workers else ""
        self.get_logger().info(
            f"learner ready: {cfg.updates} update(s) of {cfg.batch_episodes()} {cfg.estimator} "
            f"episode(s) + {cfg.evaluation_episodes} evaluation episode(s) each; "
            f"waiting for {waits}{joining}"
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
            self._publish_status(phase=LearnerPhase.STOPPED)
        except Exception as exc:  # every failure ends the run with a reason, never silently
            stopping = self._stop.is_set() or not self.context.ok()
            self.exit_code = 0 if stopping else 1
            if not stopping:
                self.error = f"{type(exc).__name__}: {exc}"
                if not isinstance(exc, LearnerError | CheckpointError):
                    self.get_logger().error(traceback.format_exc())
                self.get_logger().error(f"learning stopped: {self.error}")
                with self._lock:
                    lost = list(self.lost_workers.values())
                self._publish_status(
                    phase=LearnerPhase.ERROR,
                    error=self.error,
                    lost_workers=[w["worker"] for w in lost],
                    lost=lost,
                )
        finally:
            self.finished.set()

    def _check_stop(self) -> None:
        if self._stop.is_set() or not self.context.ok():
            raise _Stopped

    def _learn(self) -> None:
        cfg = self.config
        self._publish_status(phase=LearnerPhase.WAITING, updates=cfg.updates)
        self._wait_for_peers()
        evaluations = len(evaluation_seeds(cfg.seed, cfg.evaluation_episodes))

        def begin(update: int, phase: LearnerPhase) -> None:
            batch = cfg.batch_episodes() if update > 0 else 0
            self._begin_update(update, phase=phase, of=batch + evaluations)

        def initial(ev: Evaluation) -> None:  # the learning curve's point 0: theta_0
            self.initial_evaluation = ev.to_dict()
            self._save(ev.theta)

        def updated(rec: UpdateRecord) -> None:
            self._publish_status(phase=LearnerPhase.UPDATING, update=rec.update_index)
            # the controller may hold the last evaluated candidate: it must hold theta_after
            self._push_theta(rec.theta_after)
            self._commit(rec.update_index, rec.theta_after, rec)

        theta = self._initial_theta()  # also the checkpoint's update index and history
        result = run_experiment(  # asv_learner.experiment: the one driver of a learning run
            self,
            cfg.make_estimator(),
            theta,
            dataclasses.replace(cfg.experiment_config(), coordinates=self.coordinates),
            updated,
            first_update=self.update_index + 1,
            previous_gradient=self._previous_gradient(),
            evaluate_initial=self.initial_evaluation is None,
            on_begin=begin,
            on_initial=initial,
        )
        theta = result.theta
        if cfg.final_evaluation:
            self._evaluate(theta)
        self._publish_status(
            phase=LearnerPhase.DONE,
            update=self.update_index,
            J=[r.get("J_mean") for r in self.history],
            J_evaluation=self.learning_curve(),
            final_J=None if self.evaluation is None else self.evaluation["J"],
            workers=self.usable_workers(),
            lost_workers=sorted(self.lost_workers),
            lost=list(self.lost_workers.values()),
        )
        for lost in self.lost_workers.values():
            self.get_logger().warning(
                f"run complete; worker {lost['worker']} was lost in update {lost['update']} "
                f"({lost['reason']}); its episode ran again elsewhere"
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

    # --- workers (asv_learner.worker_pool) ----------------------------------------------------
    def _stopping(self) -> bool:
        return self._stop.is_set() or not self.context.ok()

    @property
    def workers(self) -> dict[str, WorkerClient]:
        return self.pool.workers

    @property
    def lost_workers(self) -> dict[str, dict[str, Any]]:
        return self.pool.lost

    @property
    def collector(self) -> EpisodeCollector:
        return self.pool.collector

    @property
    def counters(self) -> dict[str, int]:
        return self.pool.counters

    def usable_workers(self) -> list[str]:
        return self.pool.usable()

    def _lose(
        self, namespace: str, reason: str, spec: EpisodeSpec | None, permanent: bool = False
    ) -> None:
        self.pool.lose(namespace, reason, spec, self._current_update, permanent)

    # --- episodes as the experiment's runner ----------------------------------------------------
    def _begin_update(self, update: int, phase: LearnerPhase, of: int | None = None) -> None:
        """Start the episodes of update ``update`` (0: the evaluation of theta_0); ``of``: how
        many it runs when no step is shortened (progress reports)."""
        with self._lock:
            self._update_episodes = 0
            self._update_costs = []
            self._update_seeds = {}
            self._update_records = []
            self._current_update = update
        self._publish_status(phase=phase, update=update, updates=self.config.updates, of=of)

    def run_many(self, specs: list[EpisodeSpec]) -> list[EpisodeOutcome]:
        """Run episode specs over ROS (:class:`~asv_learner.experiment.EpisodeRunner`) on the
        workers: each idle worker takes the next spec; results and records in spec order."""
        attempts: dict[int, list[EpisodeRecord]] = {i: [] for i in range(len(specs))}
        scale = self.coordinates.scale

        def execute(namespace: str, index: int, spec: EpisodeSpec) -> EpisodeOutcome:
            self._episode_started(spec, namespace)
            try:
                self.workers[namespace].check_theta_scale(scale)
            except WorkerLost as exc:
                self._lose(namespace, str(exc), spec, permanent=True)
                raise
            try:
                outcome, records = self.workers[namespace].run_spec(spec, self.learner_config.gamma)
            except WorkerLost as exc:
                with self._lock:
                    attempts[index] += list(exc.details or [])
                self._lose(namespace, str(exc), spec)
                raise
            with self._lock:
                attempts[index] += records
            self._episode_finished(spec, namespace, outcome, records[-1])
            return outcome

        report: DispatchReport[str] = DispatchReport()
        try:
            outcomes = dispatch(
                specs,
                execute,
                self.usable_workers,
                no_worker_timeout=self.config.startup_timeout,
                should_stop=self._stopping,
                report=report,
            )
        except DispatchStopped:
            raise _Stopped from None
        except NoWorkerLeft as exc:
            raise LearnerError(str(exc)) from None
        finally:
            with self._lock:  # in spec order, whichever worker ran which
                for i in range(len(specs)):
                    self._update_records += attempts[i]
        return outcomes

    def _episode_started(self, spec: EpisodeSpec, namespace: str) -> None:
        with self._lock:
            self._update_episodes += 1
            episode = self._update_episodes
        counts = self.counters
        self._publish_status(
            phase=LearnerPhase.EVALUATING
            if is_evaluation_tag(spec.tag)
            else LearnerPhase.COLLECTING,
            update=self._current_update,
            episode=episode,
            worker=namespace,
            J=list(self._update_costs),
            messages={k: counts[k] for k in ("gaps", "duplicates", "out_of_order", "late")},
            workers=self.usable_workers(),
            lost_workers=sorted(self.lost_workers),
            lost=list(self.lost_workers.values()),
        )

    def _episode_finished(
        self, spec: EpisodeSpec, namespace: str, outcome: EpisodeOutcome, record: EpisodeRecord
    ) -> None:
        with self._lock:
            if not is_evaluation_tag(spec.tag):
                self._update_costs.append(outcome.cost)
            self._update_seeds[episode_key(namespace, record.episode)] = spec.seed
        self.get_logger().info(
            f"update {self._current_update} {spec.tag} ({namespace} episode "
            f"{record.episode}): K={outcome.steps} J={outcome.cost:.4g} "
            f"docked={outcome.docked} clearance={outcome.min_clearance:.3f} "
            f"outside S={outcome.docking_steps_outside_s} ({outcome.wall_time:.1f} s)"
        )

    def _push_theta(self, theta: np.ndarray) -> None:
        """theta to every usable worker's controller (read back); a worker that does not
        answer is lost. A rejection raises (the caller keeps its theta)."""
        for ns in self.usable_workers():
            try:
                self.workers[ns].push_theta(theta)
            except WorkerLost as exc:
                self._lose(ns, str(exc), None)

    # --- start-up -----------------------------------------------------------------------------
    def _wait_for_peers(self) -> None:
        cfg = self.config
        self.pool.wait_until_ready(time.monotonic() + cfg.startup_timeout, self._check_stop)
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
        """theta to start from: the checkpoint's (taken in this run's coordinates), else
        theta_0 (this node's parameters)."""
        path = Path(self.config.checkpoint_path)
        coordinates = self.coordinates
        if not path.exists():
            theta = self.theta_0.copy()
            self.get_logger().info(f"no checkpoint at {path}: theta_0 {theta.tolist()}")
            self.theta = theta
            return theta
        ckpt = load_checkpoint(path, expected_theta_size=THETA.size)
        saved_scale = ckpt.metadata.get(names.THETA_SCALE_PARAMETER)
        if saved_scale is not None and not np.array_equal(saved_scale, coordinates.scale):
            raise LearnerError(
                f"checkpoint {path} was taken with theta_scale {saved_scale} (another vessel); "
                f"this run's vessel (vessel_file {self.config.vessel_file!r}) gives "
                f"{coordinates.scale.tolist()}: move the checkpoint away to start afresh"
            )
        theta = np.array(ckpt.theta, dtype=float)
        self.update_index, self.history = ckpt.update_index, list(ckpt.history)
        self.initial_evaluation = ckpt.metadata.get("initial_evaluation")
        self.get_logger().info(f"resuming from {path}: {ckpt.update_index} update(s) done")
        self._push_theta(theta)
        self.theta = theta
        return theta

    def _sleep(self, seconds: float) -> None:
        if self._stop.wait(seconds):
            raise _Stopped

    def _evaluate(self, theta: np.ndarray) -> None:
        """The final policy's episode: exploration off, its own seed stream."""
        cfg = self.config
        self._begin_update(self.update_index, phase=LearnerPhase.EVALUATING, of=1)
        seed = episode_seed(cfg.seed, self.update_index, 0, "evaluation")
        spec = EpisodeSpec(tuple(float(v) for v in theta), seed, tag="final evaluation")
        (outcome,) = self.run_many([spec])
        rec = self._update_records[-1].to_dict()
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
            names.THETA_SCALE_PARAMETER: self.coordinates.scale.tolist(),
            "messages": self.counters,
            "initial_evaluation": self.initial_evaluation,
            "final_evaluation": self.evaluation,
            "workers": self.pool.summary(),
            "workers_lost": list(self.pool.losses),  # "rejoined": why, if used again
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
        record["messages"] = self.counters
        record["seeds"] = self._update_seeds
        record["workers_lost"] = [w for w in self.pool.losses if w["update"] == update]
        self.history.append(record)
        self.update_index = update
        self.theta = theta
        self._save(theta)
        self._update_pub.publish(learning_update_message(record, self.get_clock().now().to_msg()))
        ev = record["evaluation"]
        self.get_logger().info(
            f"update {update}: batch J={record['J_mean']:.6g} |dJ/dz|="
            f"{record['gradient_z_norm']:.4g} step x{record['step_scale']:g} "
            f"({record['safety']}); evaluation J="
            f"{'-' if ev is None else format(ev['J_mean'], '.6g')}"
        )

    def _publish_status(self, **fields: Any) -> None:
        try:
            with self._lock:
                self._status = {**self._status, **fields}
                stamp = self.get_clock().now().to_msg()
                self._status_pub.publish(status_message(self._status, stamp))
        except Exception:  # the context may be shutting down: status is best effort
            if not self._stop.is_set() and self.context.ok():
                raise

    @property
    def status(self) -> dict[str, Any]:
        return dict(self._status)

    def diagnostics(self) -> list[Any]:
        """This node's DiagnosticStatus (``asv_learner.learner_diagnostics``)."""
        counters = self.counters
        with self._lock:
            status, lost = dict(self._status), dict(self.lost_workers)
        out = learner_diagnostic(
            diagnostic_name(self, "learner"), self.get_namespace(), status, counters,
            self._reported, lost,
        )  # fmt: skip
        self._reported = counters
        return [out]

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
    sigint_stops_through_rclpy()  # before init: rclpy's handler chains to it
    rclpy.init(args=args)
    node: LearnerNode | None = None
    executor = make_executor()  # asv_common.executors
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
