"""Two workers (simulator + controller pairs in /worker_0 and /worker_1) as separate OS
processes with the learner and the recorder: both take episodes, the recorder keeps one file
per (worker, episode) and the offline update of those files is the online one; a worker
SIGKILLed mid-episode has that episode run again on the other worker with the same seeds,
nothing lost or duplicated: theta equals a run on one worker alone, bit for bit."""

from __future__ import annotations

import json
import signal
import subprocess
import threading
from pathlib import Path
from typing import Any

import numpy as np
from rcl_interfaces.srv import SetParametersAtomically
from rclpy.node import Node
from rclpy.parameter import Parameter

from asv_common.qos import reliable_qos
from asv_learner.checkpoint import load_checkpoint
from asv_learner.learner_node_config import LearnerNodeConfig
from asv_learner.offline import offline_update
from asv_mpc_controller.theta import THETA, THETA_0
from asv_msgs.msg import VesselState

WORKERS = ["/worker_0", "/worker_1"]
RUN_TIMEOUT = 180.0  # s: a bound for each learner run here (they take 10-40 s)
LEARNER = {  # 12-step episodes never dock: no safety evaluation (test_learner_node)
    "estimator": "parameter_space",
    "perturbation_pairs": 2,
    "evaluation_episodes": 1,
    "safe_updates": False,
    "updates": 1,
    "final_evaluation": False,
    "seed": 13,
    "service_timeout": 10.0,
    "discover_workers": False,
}


class Watcher(Node):
    """(episode, step, done) of every state of each worker, as they arrive."""

    def __init__(self, context: Any) -> None:
        super().__init__("worker_watcher", context=context)
        self.lock = threading.Lock()
        self.states: dict[str, list[tuple[int, int, bool]]] = {ns: [] for ns in WORKERS}
        self.subs = [
            self.create_subscription(
                VesselState, f"{ns}/vessel_state", self._keep(ns), reliable_qos(1000)
            )
            for ns in WORKERS
        ]

    def _keep(self, ns: str):
        def callback(msg: VesselState) -> None:
            with self.lock:
                self.states[ns].append((msg.episode, msg.step, msg.done))

        return callback

    def set_theta(self, namespace: str, theta: np.ndarray, wait_until: Any) -> None:
        """theta on the worker's controller (atomically, checked)."""
        client = self.create_client(
            SetParametersAtomically, f"{namespace}/asv_mpc_controller/set_parameters_atomically"
        )
        assert wait_until(client.service_is_ready, timeout=30.0)
        params = [
            Parameter(n, Parameter.Type.DOUBLE_ARRAY, part).to_parameter_msg()
            for n, part in THETA.to_parameters(theta).items()
        ]
        future = client.call_async(SetParametersAtomically.Request(parameters=params))
        assert wait_until(future.done, timeout=10.0) and future.result().result.successful

    def sees_all(self) -> bool:
        return all(s.get_publisher_count() >= 1 for s in self.subs)

    def running(self, ns: str, min_step: int) -> bool:
        """The worker's newest state is at least ``min_step`` into an episode not done."""
        with self.lock:
            last = self.states[ns][-1] if self.states[ns] else None
        return last is not None and last[1] >= min_step and not last[2]


def start_workers(stack, scenario: str) -> None:
    for ns in WORKERS:
        stack.start("asv_simulator", namespace=ns, scenario_file=scenario, resend_period=0.0)
        stack.start("asv_mpc_controller", namespace=ns, scenario_file=scenario)


def finish(stack, node: str = "asv_learner") -> int:
    try:
        return stack.procs[node].wait(timeout=RUN_TIMEOUT)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"{node} still running:\n{stack.logs_text()}") from None


def recorded_file(run_dir: Path, worker: str, episode: int) -> Path:
    """The recorder's file of (worker, episode), from its recording.json."""
    stats = json.loads((run_dir / "recording.json").read_text())
    found = [
        e["file"]
        for e in stats["episodes"].values()
        if e["worker"] == worker and e["episode"] == episode
    ]
    assert len(found) == 1, (worker, episode, sorted(stats["episodes"]))
    return run_dir / found[0]


def relative_error(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))


def test_two_worker_processes__both_used__recorded_per_worker__offline_equals_online(
    stack, make_scenario, ros_context, spin, wait_until, tmp_path
):
    scenario = make_scenario(step_cap=12)
    watcher = Watcher(ros_context)
    spin(watcher)
    run_dir = tmp_path / "run"
    stack.start("asv_recorder", run_dir=str(run_dir), grace_period=0.2, workers=WORKERS)
    start_workers(stack, scenario)
    assert wait_until(watcher.sees_all, timeout=60.0), stack.logs_text()
    for ns in WORKERS:
        stack.wait_log("asv_recorder", f"matched {ns}/vessel_state: ", f"matched {ns}/thruster")
    ckpt = tmp_path / "ckpt.json"
    stack.start("asv_learner", **LEARNER, workers=WORKERS, checkpoint_path=str(ckpt))
    assert finish(stack) == 0, stack.log("asv_learner")
    stack.procs["asv_recorder"].send_signal(signal.SIGINT)  # drains, closes every file
    assert stack.procs["asv_recorder"].wait(timeout=15.0) == 0, stack.log("asv_recorder")

    done = load_checkpoint(ckpt)
    record = done.history[0]
    batch = record["episodes"]
    assert [e["tag"] for e in batch] == [f"u1 pair {p} {s}" for p in (0, 1) for s in "+-"]
    assert {e["worker"] for e in batch} == set(WORKERS)  # both took batch episodes
    assert all(e["used"] for e in batch) and record["episodes_excluded"] == []
    assert done.metadata["workers_lost"] == []
    # the recorder: one file per (worker, episode), each with its worker's topics only
    files = [recorded_file(run_dir, e["worker"], e["episode"]) for e in batch]
    for e, path in zip(batch, files, strict=True):
        assert path.parent.name == e["worker"].strip("/")
    # offline from those files, in the record's order == the online update
    offline = offline_update(files, LearnerNodeConfig(**LEARNER, workers=WORKERS))
    assert offline.record["episodes_used"] == 4
    assert relative_error(offline.record["gradient_z"], record["gradient_z"]) <= 1e-9
    assert relative_error(offline.theta_after, record["theta_after"]) <= 1e-9
    assert offline.record["J"] == record["J"]


def test_worker_sigkilled_mid_episode__rerun_elsewhere__theta_as_with_one_worker(
    stack, make_scenario, ros_context, spin, wait_until, tmp_path
):
    scenario = make_scenario(step_cap=60)  # long enough to be killed mid-episode
    watcher = Watcher(ros_context)
    spin(watcher)
    start_workers(stack, scenario)
    assert wait_until(watcher.sees_all, timeout=60.0), stack.logs_text()
    # no evaluation episodes: every episode is one of the batch's four, the cut one too
    params = {**LEARNER, "evaluation_episodes": 0, "worker_stall_timeout": 3.0}
    faulted = tmp_path / "faulted.json"
    stack.start("asv_learner", **params, workers=WORKERS, checkpoint_path=str(faulted))
    assert wait_until(lambda: watcher.running("/worker_1", 5), timeout=RUN_TIMEOUT), (
        stack.logs_text()
    )
    killed = stack.procs["/worker_1/asv_simulator"]
    killed.send_signal(signal.SIGKILL)
    assert killed.wait(timeout=10.0) == -signal.SIGKILL
    with watcher.lock:
        cut = watcher.states["/worker_1"][-1][0]  # the episode it was running
    assert finish(stack) == 0, stack.log("asv_learner")
    log = stack.log("asv_learner", 50000)
    assert "worker /worker_1 lost" in log and "runs again on another worker" in log

    # the same run on worker_0 alone: the reference, from the same theta_0 (the learner's own,
    # although the controller still holds the faulted run's theta_after)
    reference = tmp_path / "reference.json"
    stack.start("asv_learner", **params, workers=WORKERS[:1], checkpoint_path=str(reference))
    assert finish(stack) == 0, stack.log("asv_learner")

    got, ref = load_checkpoint(faulted), load_checkpoint(reference)
    assert got.history[0]["theta_before"] == ref.history[0]["theta_before"] == list(THETA_0)
    assert np.array_equal(got.theta, ref.theta)  # bit-identical
    assert not np.array_equal(got.theta, got.history[0]["theta_before"])
    rec, ref_rec = got.history[0], ref.history[0]
    assert rec["J"] == ref_rec["J"] and rec["gradient_z"] == ref_rec["gradient_z"]
    # nothing lost or duplicated: every spec once among the used episodes, as in the reference
    used = [e for e in rec["episodes"] if e["used"]]
    assert [e["tag"] for e in used] == [e["tag"] for e in ref_rec["episodes"]]
    assert rec["episodes_used"] == 4 and len(rec["J"]) == 4
    # the cut episode: recorded as excluded, its worker named; its spec ran on worker_0
    (cut_record,) = [e for e in rec["episodes"] if not e["used"]]
    assert (cut_record["worker"], cut_record["episode"]) == ("/worker_1", cut)
    assert "worker lost" in cut_record["excluded_reason"], cut_record
    assert [e["worker"] for e in used if e["tag"] == cut_record["tag"]] == ["/worker_0"]
    (lost,) = got.metadata["workers_lost"]
    assert lost["worker"] == "/worker_1" and "stalled" in lost["reason"], lost
    assert got.metadata["workers"]["/worker_1"]["lost"] is True
