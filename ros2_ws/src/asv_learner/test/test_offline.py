"""Offline update from recorded MCAP episodes == the online learner's update of them."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
import yaml
from rclpy.parameter import Parameter

from asv_common.config_io import ConfigError
from asv_learner.checkpoint import load_checkpoint
from asv_learner.learner_node import LearnerNode
from asv_learner.learner_node_config import LearnerNodeConfig, load_node_config
from asv_learner.offline import offline_update
from asv_mpc_controller.controller_node import MpcControllerNode
from asv_mpc_controller.theta import THETA_0
from asv_recording.recorder_node import RecorderNode
from asv_sim.simulator_node import SimulatorNode

STEP_CAP = 12
# the learner's parameters of the online run, also given to the offline CLI (12-step episodes
# never dock: the safety check is off, see test_learner_node)
PARAMS = {
    "episodes_per_update": 2,
    "perturbation_pairs": 2,
    "difference_pairs": 14,
    "evaluation_episodes": 1,
    "safe_updates": False,
    "updates": 1,
    "seed": 11,
    "learning_rate": 2e-5,
}


def relative_error(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))


@pytest.mark.parametrize("estimator", ["parameter_space", "finite_difference", "lstd_dpg"])
def test_offline__recorded_episodes_give_the_online_update(
    estimator, ros_context, spin, wait_until, subprocess_env, tmp_path
):
    params = {**PARAMS, "estimator": estimator}
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({"step_cap": STEP_CAP}))
    files = [Parameter("scenario_file", value=str(scenario))]
    sim = SimulatorNode(context=ros_context, parameter_overrides=files)
    ctrl = MpcControllerNode(context=ros_context, parameter_overrides=files)
    run_dir = tmp_path / "rec"
    recorder = RecorderNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("run_dir", value=str(run_dir)),
            Parameter("grace_period", value=0.0),
        ],
    )
    spin(sim, ctrl, recorder)
    # the recorder's subscriptions matched with the publishers of what it records
    assert wait_until(
        lambda: (
            sim._state_out.get_subscription_count() >= 2
            and ctrl._sens_out.get_subscription_count() >= 1
            and ctrl._cmd_out.get_subscription_count() >= 2
        ),
        timeout=10.0,
    )
    ckpt = tmp_path / "ckpt.json"
    learner = LearnerNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("checkpoint_path", value=str(ckpt)),
            Parameter("final_evaluation", value=False),
            *(Parameter(k, value=v) for k, v in params.items()),
        ],
    )
    spin(learner)
    assert wait_until(learner.finished.is_set, timeout=60.0), learner.status
    assert learner.exit_code == 0, learner.error
    online = load_checkpoint(ckpt).history[0]

    # every episode the learner ran (evaluation of theta_0, the batch, the evaluation)
    ran = 1 + len(online["episodes"]) + len(online["evaluation_episodes"])

    def recorded() -> bool:  # every episode to its done state and last sensitivity
        episodes = recorder.stats["episodes"].values()
        return len(episodes) == ran and all(
            e["done_recorded"] and e["counts"]["/policy_sensitivity"] == STEP_CAP for e in episodes
        )

    assert wait_until(recorded, timeout=10.0), recorder.summary()
    recorder.close()
    # the update's batch: its episodes other than the evaluations, in episode order
    batch = [e["episode"] for e in online["episodes"] if "evaluation" not in e["tag"]]
    assert len(batch) == {"parameter_space": 4, "finite_difference": 28, "lstd_dpg": 2}[estimator]
    episodes = [run_dir / f"episode_{e:04d}.mcap" for e in batch]
    assert all(f.exists() for f in episodes), list(run_dir.iterdir())

    config = LearnerNodeConfig(**params)
    offline = offline_update(episodes, config)
    rec = offline.record
    assert rec["episodes_used"] == len(batch) and rec["estimator"] == estimator
    np.testing.assert_allclose(rec["theta_before"], THETA_0, rtol=1e-12, atol=1e-15)
    assert relative_error(rec["gradient_z"], online["gradient_z"]) <= 1e-9
    assert relative_error(rec["proposed_step_z"], online["proposed_step_z"]) <= 1e-9
    # safety off: the online update took the proposed step
    assert relative_error(offline.theta_after, online["theta_after"]) <= 1e-9
    assert rec["J"] == pytest.approx(online["J"], rel=1e-12)
    assert not np.array_equal(offline.theta_after, THETA_0)

    # the CLI on the same files, with the parameters as a ROS params file
    params_file = tmp_path / "learner.yaml"
    params_file.write_text(yaml.safe_dump({"asv_learner": {"ros__parameters": params}}))
    out = subprocess.run(
        [sys.executable, "-m", "asv_learner.offline", "--config", str(params_file)]
        + ["--theta-from-first-message", *map(str, episodes)],
        env=subprocess_env(),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 0, out.stderr
    lines = dict(line.split(": ", 1) for line in out.stdout.strip().splitlines() if ": " in line)
    cli_theta = [float(v) for v in lines["theta_after"].split()]
    assert relative_error(cli_theta, online["theta_after"]) <= 1e-9
    assert float(lines["gradient_norm"]) == pytest.approx(online["gradient_norm"], rel=1e-9)


def test_offline_cli__bad_input_fails_with_a_reason(tmp_path, subprocess_env):
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump({"learning_rate": -1.0}))
    with pytest.raises(ConfigError, match="learning_rate"):
        load_node_config(bad)
    assert load_node_config(None) == LearnerNodeConfig()
    missing = tmp_path / "none.mcap"
    out = subprocess.run(
        [sys.executable, "-m", "asv_learner.offline", "--theta-from-first-message", str(missing)],
        env=subprocess_env(),
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert out.returncode == 1 and "none.mcap" in out.stderr and not out.stdout
