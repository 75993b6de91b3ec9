"""Learner node in-process with the simulator and controller nodes (real DDS, own domain):
a short run completes and changes theta through the parameter service; checkpoint/resume."""

from __future__ import annotations

import dataclasses
import math
import threading
import time

import numpy as np
import pytest
import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from asv_common import names
from asv_common.config_io import ConfigError
from asv_learner.checkpoint import load_checkpoint, save_checkpoint
from asv_learner.experiment import run_experiment
from asv_learner.learner_node import LearnerNode
from asv_learner.learner_status import PHASES, status_fields
from asv_learner.rollout import ClosedLoopRunner, RolloutSetup
from asv_mpc_controller.controller_node import MpcControllerNode
from asv_mpc_controller.theta import THETA, THETA_0
from asv_msgs.msg import LearnerStatus, LearningUpdate, PolicySensitivity
from asv_sim.simulator_node import SimulatorNode

STEP_CAP = 12
RUN_TIMEOUT = 60.0


class Listener(Node):
    """Records the learner's outputs and the controller's policy messages."""

    def __init__(self, ctx) -> None:
        super().__init__("learner_test_listener", context=ctx)
        self.lock = threading.Lock()
        self.updates: list[LearningUpdate] = []
        self.policies: list[PolicySensitivity] = []
        self.status: list[dict] = []
        reliable = QoSProfile(
            history=HistoryPolicy.KEEP_LAST, depth=1000, reliability=ReliabilityPolicy.RELIABLE
        )
        latched = QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=100,
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
        )
        self.create_subscription(LearningUpdate, "learning_update", self._keep("updates"), latched)
        self.create_subscription(
            PolicySensitivity, "policy_sensitivity", self._keep("policies"), reliable
        )
        self.create_subscription(LearnerStatus, "learner_status", self._on_status, latched)

    def _keep(self, name: str):
        def callback(msg) -> None:
            with self.lock:
                getattr(self, name).append(msg)

        return callback

    def _on_status(self, msg: LearnerStatus) -> None:  # typed: a String would not match
        with self.lock:
            self.status.append(status_fields(msg))


@pytest.fixture
def scenario_file(tmp_path):
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump({"step_cap": STEP_CAP}))
    return str(path)


def stack(ctx, scenario_file):
    scenario = [Parameter("scenario_file", value=scenario_file)]
    return SimulatorNode(context=ctx, parameter_overrides=scenario), MpcControllerNode(
        context=ctx, parameter_overrides=scenario
    )


def learner(ctx, checkpoint, **params) -> LearnerNode:
    # episodes of 12 steps never dock: the safety evaluation would reject every step, so it
    # is off here (test_learner__unsafe_steps_are_rejected checks it)
    values = {
        "perturbation_pairs": 1,
        "episodes_per_update": 2,
        "evaluation_episodes": 1,
        "safe_updates": False,
        "updates": 2,
        "checkpoint_path": str(checkpoint),
        "seed": 5,
        "service_timeout": 10.0,
        **params,
    }
    overrides = [Parameter(k, value=v) for k, v in values.items()]
    return LearnerNode(context=ctx, parameter_overrides=overrides)


def controller_theta(ctrl: MpcControllerNode) -> np.ndarray:
    return np.concatenate([np.asarray(ctrl.get_parameter(n).value) for n in THETA.slices()])


def _policies_by_episode(listener: Listener) -> dict[int, list[PolicySensitivity]]:
    with listener.lock:
        policies = list(listener.policies)
    episodes = sorted({m.episode for m in policies})
    return {e: [m for m in policies if m.episode == e] for e in episodes}


def test_learner__two_updates_change_theta_through_the_parameter_service(
    ros_context, spin, wait_until, scenario_file, tmp_path
):
    sim, ctrl = stack(ros_context, scenario_file)
    listener = Listener(ros_context)
    spin(sim, ctrl, listener)
    started = time.monotonic()
    node = learner(ros_context, tmp_path / "ckpt.json")
    spin(node)
    assert wait_until(node.finished.is_set, timeout=RUN_TIMEOUT), node.status
    wall = time.monotonic() - started
    assert node.exit_code == 0 and node.error is None, node.error
    assert wait_until(lambda: len(listener.updates) == 2, timeout=5.0)
    ups = sorted(listener.updates, key=lambda m: m.update_index)
    assert [m.update_index for m in ups] == [1, 2]
    np.testing.assert_array_equal(ups[0].theta_before, THETA_0)
    np.testing.assert_array_equal(ups[1].theta_before, ups[0].theta_after)
    for m in ups:
        assert m.estimator == "parameter_space" and m.safety == "off" and m.step_scale == 1.0
        assert m.episodes == 2 and len(m.episode_costs) == 2  # one antithetic pair
        assert np.isfinite(m.j_estimate) and m.j_estimate == pytest.approx(np.mean(m.episode_costs))
        assert m.gradient_norm > 0 and m.gradient_norm == pytest.approx(np.linalg.norm(m.gradient))
        assert not np.array_equal(m.theta_after, m.theta_before)
        assert len(m.evaluation_costs) == 1 and m.evaluation_j == m.evaluation_costs[0]
        assert np.isfinite(m.evaluation_min_clearance)
    final = np.asarray(ups[1].theta_after)
    # the controller holds theta_after, as a parameter and in its policy
    np.testing.assert_array_equal(controller_theta(ctrl), final)
    np.testing.assert_array_equal(ctrl.policy.theta, final)
    # initial evaluation, then per update a pair (theta +- sigma delta) and the evaluation of
    # theta_after, then the final policy's episode: 1 + 2 x 3 + 1 episodes, one theta each
    by_episode = _policies_by_episode(listener)
    episodes = list(by_episode)
    assert len(episodes) == 8
    thetas = [np.asarray(by_episode[e][0].theta) for e in episodes]
    assert all(len({m.theta_version for m in by_episode[e]}) == 1 for e in episodes)
    np.testing.assert_array_equal(thetas[0], THETA_0)
    np.testing.assert_allclose((thetas[1] + thetas[2]) / 2, THETA_0, rtol=1e-12, atol=1e-15)
    assert not np.array_equal(thetas[1], thetas[2])
    np.testing.assert_array_equal(thetas[3], ups[0].theta_after)
    np.testing.assert_array_equal(thetas[6], final)
    np.testing.assert_array_equal(thetas[7], final)
    # no action noise in any episode (parameter-space exploration)
    assert all(
        np.array_equal(m.policy_action, m.applied_action) for e in episodes for m in by_episode[e]
    )
    # nothing lost or repeated on the way
    counts = node.collector.counters
    assert counts["gaps"] == 0 and counts["duplicates"] == 0 and counts["late"] == 0
    assert counts["invalid"] == 0 and counts["transitions"] == 8 * STEP_CAP
    # checkpoint and progress reports
    ckpt = load_checkpoint(tmp_path / "ckpt.json")
    assert ckpt.update_index == 2 and len(ckpt.history) == 2
    np.testing.assert_array_equal(ckpt.theta, final)
    assert ckpt.metadata["final_evaluation"]["length"] == STEP_CAP
    assert ckpt.metadata["initial_evaluation"]["J_mean"] == pytest.approx(node.learning_curve()[0])
    assert node.learning_curve()[1:] == [m.evaluation_j for m in ups]
    assert wait_until(lambda: listener.status and listener.status[-1]["phase"] == "done", 5.0)
    with listener.lock:
        phases = [s["phase"] for s in listener.status]
    assert {"waiting", "collecting", "updating", "evaluating", "done"} <= set(phases)
    assert set(phases) <= set(PHASES)
    with listener.lock:
        collecting = [s for s in listener.status if s["phase"] == "collecting"]
        done = listener.status[-1]
    # an update's batch: episodes counted up to its planned size, their costs as they finish
    assert all(1 <= s["episode"] <= s["episodes_of"] for s in collecting), collecting
    assert all(len(s["episode_costs"]) <= s["episode"] for s in collecting), collecting
    assert all(s["workers"] == ["/"] and s["worker"] == "/" for s in collecting), collecting
    assert done["update"] == done["updates"] == 2
    assert done["update_j"] == pytest.approx([m.j_estimate for m in ups])
    assert done["evaluation_j"] == pytest.approx(node.learning_curve())
    assert math.isfinite(done["final_j"]) and done["error"] == "" and done["stamp_ns"] > 0
    assert done["gaps"] == done["duplicates"] == done["late"] == 0
    # the same experiment ROS-free (the learner's own driver on the simulator core and the
    # MPC policy): the same episodes, hence the same theta after every update
    cfg = node.config
    free = run_experiment(
        ClosedLoopRunner(RolloutSetup(scenario_overrides=(("step_cap", STEP_CAP),))),
        cfg.make_estimator(),
        THETA_0,
        cfg.experiment_config(),
    )
    for online, offline in zip(ups, free.updates, strict=True):
        np.testing.assert_array_equal(online.theta_after, offline.theta_after)
        assert online.evaluation_j == offline.evaluation.mean_cost
    print(
        f"\nlearner run: {wall:.1f} s for 8 episodes of {STEP_CAP} steps; "
        f"|grad| {[round(m.gradient_norm, 3) for m in ups]}; "
        f"|theta - theta_0| {np.linalg.norm(final - THETA_0):.4g}"
    )


def test_learner__owns_theta_0__pushes_it_over_the_controllers_own_theta(
    ros_context, spin, wait_until, scenario_file, tmp_path
):
    """theta_0 is the learner's parameter: a controller that holds another theta runs the
    learner's from the first episode on; a theta_0 out of bounds stops the node at start."""
    sim, ctrl = stack(ros_context, scenario_file)
    g = THETA.slices()["theta_g"]
    ctrl.set_parameters([Parameter("theta_g", Parameter.Type.DOUBLE_ARRAY, [0.9])])
    listener = Listener(ros_context)
    spin(sim, ctrl, listener)
    with pytest.raises(ConfigError, match="theta_0: theta_g = 3.5 outside"):
        learner(ros_context, tmp_path / "bad.json", theta_g=[3.5])
    node = learner(
        ros_context, tmp_path / "ckpt.json", updates=1, final_evaluation=False, theta_g=[0.7]
    )
    spin(node)
    assert wait_until(node.finished.is_set, timeout=RUN_TIMEOUT), node.status
    assert node.exit_code == 0, node.error
    theta_0 = THETA_0.copy()
    theta_0[g] = 0.7
    np.testing.assert_array_equal(node.theta_0, theta_0)
    assert wait_until(lambda: len(listener.updates) == 1, timeout=5.0)
    np.testing.assert_array_equal(listener.updates[0].theta_before, theta_0)
    first = next(iter(_policies_by_episode(listener).values()))
    np.testing.assert_array_equal(first[0].theta, theta_0)  # the initial evaluation's
    np.testing.assert_array_equal(controller_theta(ctrl), listener.updates[0].theta_after)


def test_learner__lstd_dpg_explores_and_updates(
    ros_context, spin, wait_until, scenario_file, tmp_path
):
    sim, ctrl = stack(ros_context, scenario_file)
    listener = Listener(ros_context)
    spin(sim, ctrl, listener)
    node = learner(
        ros_context,
        tmp_path / "ckpt.json",
        estimator="lstd_dpg",
        updates=1,
        final_evaluation=False,
        **{"learning.exploration.correlation_time": 5.0},
    )
    spin(node)
    assert wait_until(node.finished.is_set, timeout=RUN_TIMEOUT), node.status
    assert node.exit_code == 0 and node.error is None, node.error
    assert wait_until(lambda: len(listener.updates) == 1, timeout=5.0)
    (m,) = listener.updates
    assert m.estimator == "lstd_dpg" and m.episodes == 2
    assert m.transitions_used == 2 * STEP_CAP and np.isfinite(m.critic_w_condition)
    assert not np.array_equal(m.theta_after, m.theta_before)
    by_episode = _policies_by_episode(listener)
    episodes = list(by_episode)
    assert len(episodes) == 4  # initial evaluation, 2 exploring episodes, evaluation
    explored = [any(x.policy_action != x.applied_action for x in by_episode[e]) for e in episodes]
    assert explored == [False, True, True, False]
    # the controller's exploration noise follows the learner's settings
    assert ctrl.config.exploration.correlation_time == 5.0
    assert ctrl.config.exploration.enabled is False  # switched off for the evaluation


def test_learner__unsafe_steps_are_rejected_and_theta_kept(
    ros_context, spin, wait_until, scenario_file, tmp_path
):
    """12-step episodes never dock: every candidate fails the safety evaluation."""
    sim, ctrl = stack(ros_context, scenario_file)
    listener = Listener(ros_context)
    spin(sim, ctrl, listener)
    node = learner(ros_context, tmp_path / "ckpt.json", safe_updates=True, updates=1, backtracks=1)
    spin(node)
    assert wait_until(node.finished.is_set, timeout=RUN_TIMEOUT), node.status
    assert node.exit_code == 0 and node.error is None, node.error
    assert wait_until(lambda: len(listener.updates) == 1, timeout=5.0)
    (m,) = listener.updates
    assert m.step_scale == 0.0 and m.safety.startswith("rejected")
    assert "not docked" in m.safety and "x0.5" in m.safety  # the halved step was tried too
    np.testing.assert_array_equal(m.theta_after, THETA_0)
    np.testing.assert_array_equal(controller_theta(ctrl), THETA_0)
    assert len(m.evaluation_costs) == 0 and np.isnan(m.evaluation_j)
    # initial evaluation, the pair, the full and the halved candidate, the final episode
    assert len(_policies_by_episode(listener)) == 6


def test_learner__restart_resumes_from_the_checkpoint_with_the_same_theta(
    ros_context, spin, wait_until, scenario_file, tmp_path
):
    sim, ctrl = stack(ros_context, scenario_file)
    listener = Listener(ros_context)
    spin(sim, ctrl, listener)
    path = tmp_path / "ckpt.json"
    first = learner(ros_context, path, updates=1, final_evaluation=False)
    executor = spin(first)
    assert wait_until(first.finished.is_set, timeout=RUN_TIMEOUT), first.status
    assert first.exit_code == 0, first.error
    executor.remove_node(first)
    first.destroy_node()
    saved = load_checkpoint(path)
    assert saved.update_index == 1
    theta_1 = np.array(saved.theta)
    # the controller restarts at theta_0 (as if restarted too)
    ctrl.set_parameters(
        [
            Parameter(n, Parameter.Type.DOUBLE_ARRAY, list(THETA_0[s]))
            for n, s in THETA.slices().items()
        ]
    )
    np.testing.assert_array_equal(controller_theta(ctrl), THETA_0)
    with listener.lock:
        listener.policies.clear()
    second = learner(ros_context, path, updates=2, final_evaluation=False)
    spin(second)
    assert wait_until(second.finished.is_set, timeout=RUN_TIMEOUT), second.status
    assert second.exit_code == 0, second.error
    assert wait_until(lambda: len(listener.updates) == 2, timeout=5.0)
    resumed = max(listener.updates, key=lambda m: m.update_index)
    assert resumed.update_index == 2
    np.testing.assert_array_equal(resumed.theta_before, theta_1)
    by_episode = _policies_by_episode(listener)
    assert len(by_episode) == 3  # the pair and the evaluation; no second initial evaluation
    first = [np.asarray(m.theta) for m in next(iter(by_episode.values()))]
    np.testing.assert_allclose(  # the pair is centred on theta_1: pushed before episode 1
        (first[0] + np.asarray(list(by_episode.values())[1][0].theta)) / 2,
        theta_1,
        rtol=1e-12,
        atol=1e-15,
    )
    done = load_checkpoint(path)
    assert done.update_index == 2 and len(done.history) == 2
    assert done.history[0] == saved.history[0]
    np.testing.assert_array_equal(done.theta, resumed.theta_after)
    np.testing.assert_array_equal(controller_theta(ctrl), resumed.theta_after)
    # the checkpoint holds the run's normalised coordinates (its vessel's, the controller's too) ...
    scale = list(ctrl.get_parameter(names.THETA_SCALE_PARAMETER).value)
    assert done.metadata[names.THETA_SCALE_PARAMETER] == scale
    # ... and one taken with another vessel's is refused: no episode, theta kept
    other = {**done.metadata, names.THETA_SCALE_PARAMETER: [1.0] * THETA.size}
    save_checkpoint(path, dataclasses.replace(done, metadata=other))
    third = learner(ros_context, path, updates=3, final_evaluation=False)
    spin(third)
    assert wait_until(third.finished.is_set, timeout=RUN_TIMEOUT), third.status
    assert third.exit_code == 1 and "another vessel" in (third.error or ""), third.error
    assert load_checkpoint(path).update_index == 2
    np.testing.assert_array_equal(controller_theta(ctrl), resumed.theta_after)
