"""Faults while the stack runs as OS processes (simulator, controller, learner, recorder): a
learner killed between updates resumes, forced solver failures are reported and excluded, a
restarted simulator does not stop the run and the recorder keeps every message of it."""

from __future__ import annotations

import json
import signal
import subprocess
import time
from collections import Counter

import numpy as np
from rclpy.parameter import Parameter

from asv_learner.checkpoint import CheckpointError, load_checkpoint
from asv_mpc_controller.theta import THETA, THETA_0
from asv_msgs.msg import ThrusterCommand
from asv_recording.bag_reader import read_episode

LEARNER = {  # the paper's estimator, no evaluation episodes: m episodes per update
    "estimator": "lstd_dpg",
    "evaluation_episodes": 0,
    "safe_updates": False,
    "episodes_per_update": 1,
    "updates": 1,
    "seed": 3,
    "service_timeout": 10.0,
    "final_evaluation": False,
}
RUN_TIMEOUT = 120.0  # s: a bound for every learner run here (the runs take 5-40 s)
TOPICS = ("vessel_state", "thruster_command", "policy_sensitivity")


def start_stack(stack, probe, wait_until, scenario: str) -> None:
    """Simulator and controller processes, matched with the probe's subscriptions (so it sees
    every episode the learner, started next, drives)."""
    stack.start("asv_simulator", scenario_file=scenario)
    stack.start("asv_mpc_controller", scenario_file=scenario)
    assert wait_until(probe.sees, timeout=60.0), stack.logs_text()


def checkpoint_index(path) -> int:
    try:
        return load_checkpoint(path).update_index
    except (CheckpointError, OSError):
        return -1


def finish(stack, node: str = "asv_learner", timeout: float = RUN_TIMEOUT) -> int:
    """Wait for the node's process to exit (bounded) and return its exit status."""
    try:
        return stack.procs[node].wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        raise AssertionError(
            f"{node} still running after {timeout} s:\n{stack.logs_text()}"
        ) from None


def theta_pushes(probe, since: float) -> list[np.ndarray]:
    """theta of every atomic set of all seven parts on the controller (what the learner sends;
    one event each) received after ``since``."""
    with probe.lock:
        events = [e for t, e in probe.theta_events if t > since]
    full = [e for e in events if set(e) == set(THETA.slices())]
    return [np.concatenate([e[name] for name in THETA.slices()]) for e in full]


def test_learner_sigkill_between_updates__restart_resumes_same_theta_and_index(
    probe, stack, make_scenario, wait_until, tmp_path
):
    scenario = make_scenario(step_cap=12)
    start_stack(stack, probe, wait_until, scenario)
    ckpt = tmp_path / "ckpt.json"
    params = {**LEARNER, "updates": 2, "checkpoint_path": str(ckpt)}
    stack.start("asv_learner", **params)
    assert wait_until(lambda: checkpoint_index(ckpt) >= 1, timeout=RUN_TIMEOUT), stack.logs_text()
    stack.procs["asv_learner"].send_signal(signal.SIGKILL)  # while collecting update 2
    assert stack.procs["asv_learner"].wait(timeout=10.0) == -signal.SIGKILL
    saved = load_checkpoint(ckpt)
    assert saved.update_index == 1 and len(saved.history) == 1
    theta_1 = np.array(saved.theta)
    assert not np.array_equal(theta_1, THETA_0)
    # the controller loses theta (as after its own restart): only a push can bring theta_1 back
    zero = [
        Parameter(n, Parameter.Type.DOUBLE_ARRAY, list(THETA_0[s]))
        for n, s in THETA.slices().items()
    ]
    assert all(r.successful for r in probe.set_controller(wait_until, *zero))
    # its parameter events (one per part: SetParameters is not atomic) are in before the restart
    assert wait_until(
        lambda: any(
            set(e) == {"theta_g"} and e["theta_g"] == [THETA_0[-1]] for _, e in probe.theta_events
        ),
        timeout=5.0,
    )
    restarted_at = time.monotonic()

    stack.start("asv_learner", **params)
    assert finish(stack) == 0, stack.log("asv_learner")
    assert "resuming from" in stack.log("asv_learner", 20000)
    # the first theta the restarted learner pushed is the checkpoint's
    pushed = theta_pushes(probe, restarted_at)
    assert pushed, "no theta pushed after the restart"
    np.testing.assert_array_equal(pushed[0], theta_1)
    done = load_checkpoint(ckpt)
    # its episode ran with it; its update is update 2, from theta_1
    resumed = {e["episode"] for e in done.history[1]["episodes"]}
    sens = [m for m in probe.snapshot()[2] if m.episode in resumed]
    assert len(sens) == 12 and all(np.array_equal(m.theta, theta_1) for m in sens)
    assert wait_until(lambda: any(u.update_index == 2 for u in probe.updates), timeout=5.0)
    update_2 = next(u for u in probe.updates if u.update_index == 2)
    np.testing.assert_array_equal(update_2.theta_before, theta_1)
    assert done.update_index == 2 and len(done.history) == 2
    assert done.history[0] == saved.history[0]
    assert done.history[1]["theta_before"] == list(theta_1)
    np.testing.assert_array_equal(done.theta, update_2.theta_after)
    # and theta_after reached the controller
    assert wait_until(lambda: theta_pushes(probe, restarted_at)[-1].tolist() == list(done.theta))


def test_solver_forced_to_fail_mid_episode__ladder_reported_and_excluded_by_learner(
    probe, stack, make_scenario, wait_until, tmp_path
):
    cap, injected = 30, 5
    scenario = make_scenario(step_cap=cap)
    start_stack(stack, probe, wait_until, scenario)
    ckpt = tmp_path / "ckpt.json"
    stack.start(
        "asv_learner", **{**LEARNER, "final_evaluation": True, "checkpoint_path": str(ckpt)}
    )
    assert wait_until(lambda: any(m.step >= 5 for m in probe.snapshot()[2]), timeout=RUN_TIMEOUT), (
        stack.logs_text()
    )
    results = probe.set_controller(wait_until, Parameter("inject_failures", value=injected))
    assert results[0].successful, results[0].reason
    assert finish(stack) == 0, stack.log("asv_learner")

    states, commands, sens = probe.snapshot()
    train, final = sorted({m.episode for m in sens})  # the update's episode, the final policy's
    failed = [m for m in sens if m.episode == train and m.solver_status != 0]
    steps = [m.step for m in failed]
    assert len(steps) == injected and steps == list(range(steps[0], steps[0] + injected)), steps
    assert steps[0] >= 5
    for m in failed:  # reported, never hidden
        assert m.solver_message == "injected failure" and not m.sensitivity_valid
        assert m.command_source == ThrusterCommand.SOURCE_SHIFTED_PLAN
    by_step = {c.step: c for c in commands if c.episode == train}
    next_state = {s.step: s for s in states if s.episode == train}
    for k in steps:  # the ladder's command (the previous plan, shifted) is what the vessel got
        cmd = by_step[k]
        assert cmd.source == ThrusterCommand.SOURCE_SHIFTED_PLAN
        assert np.all(np.isfinite([*cmd.force, *cmd.azimuth]))
        np.testing.assert_allclose(next_state[k + 1].applied_force, cmd.force, atol=1e-9)
        assert not next_state[k + 1].command_rejected
    assert all(by_step[k].source == ThrusterCommand.SOURCE_MPC for k in range(steps[-1] + 1, cap))
    # the learner excluded exactly the transitions whose solve or sensitivity failed
    not_ok = {
        m.step
        for m in sens
        if m.episode == train and not (m.solver_status == 0 and m.sensitivity_valid)
    }
    assert set(steps) <= not_ok
    record = load_checkpoint(ckpt).history[0]
    assert record["transitions_excluded"] == len(not_ok), record["transitions_excluded_by_reason"]
    assert record["transitions_excluded_by_reason"] == {"failed_solve": len(not_ok)}
    assert record["transitions_used"] == cap - len(not_ok)
    assert record["episodes"][0]["slots_excluded"] == {"failed_solve": len(not_ok)}
    assert record["episodes"][0]["used"] and record["J"]  # the episode itself is used
    assert wait_until(lambda: len(probe.updates) == 1, timeout=5.0)
    assert probe.updates[0].transitions_excluded == len(not_ok)
    assert probe.updates[0].transitions_used == cap - len(not_ok)
    # the drill is over: the final policy's episode (after the learner's own parameter sets)
    # solves every step
    assert [m.step for m in sens if m.episode == final and m.solver_status != 0] == []
    assert stack.procs["asv_mpc_controller"].poll() is None


def test_simulator_restarted_mid_run__learner_excludes_the_cut_episode_and_finishes(
    probe, stack, make_scenario, wait_until, tmp_path
):
    cap, m = 15, 5
    scenario = make_scenario(step_cap=cap)
    run_dir = tmp_path / "run"
    stack.start("asv_recorder", run_dir=str(run_dir), grace_period=0.5)
    start_stack(stack, probe, wait_until, scenario)
    stack.wait_log("asv_recorder", *(f"matched /{t}: " for t in TOPICS))
    ckpt = tmp_path / "ckpt.json"
    stack.start(
        "asv_learner",
        **{
            **LEARNER,
            "episodes_per_update": m,
            "checkpoint_path": str(ckpt),
            "episode_timeout": 8.0,
            "episode_start_timeout": 4.0,
            "service_timeout": 3.0,
        },
    )

    assert wait_until(lambda: len(probe.episode_states(3)) >= 5, timeout=RUN_TIMEOUT), (
        stack.logs_text()
    )
    stack.procs["asv_simulator"].send_signal(signal.SIGKILL)
    assert stack.procs["asv_simulator"].wait(timeout=10.0) == -signal.SIGKILL
    killed_at = time.monotonic()
    cut = max(s.episode for s in probe.snapshot()[0])
    assert cut == 3
    n_before = len(probe.snapshot()[0])
    stack.start("asv_simulator", scenario_file=scenario)
    assert finish(stack) == 0, stack.logs_text()
    elapsed = time.monotonic() - killed_at
    assert elapsed < 60.0, elapsed  # episode_timeout + a few resets, not a hang

    # both noticed the restart (the new simulator numbers its episodes from 1 again)
    assert "the simulator restarted" in stack.log("asv_learner", 20000)
    assert "the simulator restarted" in stack.log("asv_mpc_controller", 20000)
    record = load_checkpoint(ckpt).history[0]
    excluded = {e["episode"]: e["reason"] for e in record["episodes_excluded"]}
    assert "cut off" in excluded.get(cut, ""), record["episodes_excluded"]
    # the cut episode was run again with its seed: the batch is whole
    assert record["episodes_used"] == m and len(record["J"]) == m
    assert record["accepted"]
    # the restarted simulator's episodes the learner used ran to their end, every step once
    states = probe.snapshot()[0][n_before:]
    after = sorted({s.episode for s in states})
    complete = [
        e for e in after if {s.step for s in states if s.episode == e} == set(range(cap + 1))
    ]
    assert len(complete) >= 2, (after, stack.log("asv_learner"))

    # the recorder kept every message of both simulators, the reused ids in files of their own
    stack.procs["asv_recorder"].send_signal(signal.SIGINT)  # drains, closes, final summary
    assert stack.procs["asv_recorder"].wait(timeout=15.0) == 0, stack.log("asv_recorder")
    files = sorted(run_dir.glob("episode_*.mcap"))
    reused = [f.name for f in files if "-" in f.stem]
    assert reused, [f.name for f in files]  # the new simulator's episode 1 at least

    def key(m) -> tuple[int, int, int]:
        return m.episode, m.step, m.header.stamp.sec * 10**9 + m.header.stamp.nanosec

    recorded: dict[str, Counter] = {f"/{t}": Counter() for t in TOPICS}
    for path in files:
        for topic, messages in read_episode(path, matching=TOPICS).items():  # the record
            steps = [m.step for _, m in messages]
            assert steps == sorted(set(steps)), (path.name, topic, steps)  # one episode each
            recorded[topic].update(key(m) for _, m in messages)
    # a message that arrives after its episode's file closed (grace_period after the episode
    # ended: e.g. the cold-start answer to an episode the learner gave up at step 0, seconds
    # late on an overloaded machine) is kept apart, in late_episode_NNNN.mcap
    summary = json.loads((run_dir / "recording.json").read_text())
    late = summary["late_written_apart"]
    for path in sorted(run_dir.glob("late_episode_*.mcap")):
        for topic, messages in read_episode(path, matching=TOPICS).items():
            recorded[topic].update(key(m) for _, m in messages)
    for topic, seen in zip(TOPICS, probe.snapshot(), strict=True):
        assert recorded[f"/{topic}"] == Counter(key(m) for m in seen), (topic, summary)
    print(
        f"\nsimulator restart: learner finished {elapsed:.1f} s after the kill; recorded "
        f"{[f.name for f in files]}; late, kept apart: {late}"
    )
