"""One worker (simulator + controller) in one process: a learner in this process runs an update
on it over DDS, and SIGINT stops the process cleanly (exit 0)."""

from __future__ import annotations

import signal

import yaml
from rclpy.parameter import Parameter

from asv_learner.checkpoint import load_checkpoint
from asv_learner.learner_node import LearnerNode

STEP_CAP = 12
LEARNER = {  # 12-step episodes never dock: no safety evaluation (test_learner_node)
    "perturbation_pairs": 1,
    "evaluation_episodes": 1,
    "safe_updates": False,
    "updates": 1,
    "final_evaluation": False,
    "seed": 3,
    "service_timeout": 10.0,
    "discover_workers": False,
    "workers": ["/composed"],
}


def test_worker_process__serves_the_learner_and_stops_on_sigint(
    ros_context, ros_process, spin, wait_until, tmp_path
):
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({"step_cap": STEP_CAP}))
    params = {"scenario_file": str(scenario)}
    config = tmp_path / "config.yaml"
    config.write_text(
        yaml.safe_dump(
            {
                "/**/asv_simulator": {"ros__parameters": dict(params)},
                "/**/asv_mpc_controller": {"ros__parameters": dict(params)},
            }
        )
    )
    args = ["--ros-args", "--params-file", str(config), "-r", "__ns:=/composed"]
    worker = ros_process("-m", "asv_bringup.worker_process", *args)
    values = {**LEARNER, "checkpoint_path": str(tmp_path / "ckpt.json")}
    learner = LearnerNode(
        context=ros_context, parameter_overrides=[Parameter(k, value=v) for k, v in values.items()]
    )
    spin(learner)
    ended = lambda: learner.finished.is_set() or worker.poll() is not None  # noqa: E731
    assert wait_until(ended, timeout=180.0), learner.status
    assert worker.poll() is None, f"the worker process exited with {worker.returncode}"
    assert learner.exit_code == 0 and learner.error is None, learner.error
    done = load_checkpoint(tmp_path / "ckpt.json")
    (record,) = done.history
    assert {e["worker"] for e in record["episodes"]} == {"/composed"}
    assert record["episodes_used"] == 2 and record["transitions_used"] == 2 * STEP_CAP
    assert learner.counters["gaps"] == learner.counters["duplicates"] == 0
    assert worker.poll() is None  # still serving
    worker.send_signal(signal.SIGINT)
    assert worker.wait(timeout=30.0) == 0
