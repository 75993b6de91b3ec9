"""``python -m asv_learner.learner_node`` as a process: completes with exit 0, resumes from its
checkpoint, and SIGTERM mid-run exits cleanly with the checkpoint intact."""

from __future__ import annotations

import signal
import subprocess

import numpy as np
import yaml
from rclpy.parameter import Parameter

from asv_learner.checkpoint import load_checkpoint
from asv_mpc_controller.controller_node import MpcControllerNode
from asv_mpc_controller.theta import THETA_0
from asv_sim.simulator_node import SimulatorNode


def learner_args(checkpoint, updates: int) -> list[str]:
    params = {  # 12-step episodes never dock: the safety check would reject every step
        "perturbation_pairs": 1,
        "evaluation_episodes": 1,
        "safe_updates": False,
        "updates": updates,
        "checkpoint_path": str(checkpoint),
        "final_evaluation": False,
        "service_timeout": 10.0,
    }
    args = ["-m", "asv_learner.learner_node", "--ros-args"]
    for key, value in params.items():
        args += ["-p", f"{key}:={str(value).lower() if isinstance(value, bool) else value}"]
    return args


def test_learner_process__completes_resumes_and_stops_cleanly_on_sigterm(
    ros_context, spin, wait_until, ros_process, tmp_path
):
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({"step_cap": 12}))
    files = [Parameter("scenario_file", value=str(scenario))]
    sim = SimulatorNode(context=ros_context, parameter_overrides=files)
    ctrl = MpcControllerNode(context=ros_context, parameter_overrides=files)
    spin(sim, ctrl)
    ckpt = tmp_path / "ckpt.json"

    done = ros_process(*learner_args(ckpt, updates=1), stderr=subprocess.PIPE, text=True)
    _, err = done.communicate(timeout=60)
    assert done.returncode == 0, err
    first = load_checkpoint(ckpt)
    assert first.update_index == 1

    # resumed (update 2 onwards), then SIGTERM while it collects update 3's episode
    run = ros_process(*learner_args(ckpt, updates=50), stderr=subprocess.PIPE, text=True)
    assert wait_until(lambda: load_checkpoint(ckpt).update_index >= 2, timeout=60.0)
    run.send_signal(signal.SIGTERM)
    _, err = run.communicate(timeout=20)
    assert run.returncode == 0, err
    assert "Traceback" not in err, err
    saved = load_checkpoint(ckpt)  # valid JSON, consistent
    assert saved.update_index >= 2 and len(saved.history) == saved.update_index
    assert saved.history[0] == first.history[0]
    assert saved.history[1]["theta_before"] == first.history[0]["theta_after"]
    assert saved.history[-1]["theta_after"] == list(saved.theta)
    # the resumed process pushed the checkpoint's theta before its first episode
    assert not np.array_equal(first.theta, np.asarray(THETA_0))
    assert ctrl.stats["theta_accepted"] >= 1 + saved.update_index
