"""Load: the whole stack as OS processes (simulator, controller, learner, recorder) for one
update of two full-length episodes of the default scenario; nothing dropped, duplicated or out
of order on any of the three ways it is observed (probe, learner, recorder)."""

from __future__ import annotations

import json
import signal
import subprocess
import time

import pytest

from asv_learner.checkpoint import load_checkpoint

EPISODES = 2


@pytest.mark.slow
def test_stack_processes__two_full_episodes__no_drop_duplicate_or_reorder(
    load, probe, stack, wait_until, recorded_as_probed, tmp_path
):
    run_dir, ckpt = tmp_path / "run", tmp_path / "ckpt.json"
    stack.start("asv_simulator")  # default settings: resends as under any load
    stack.start("asv_mpc_controller")
    stack.start("asv_recorder", run_dir=str(run_dir), grace_period=0.5)
    # the probe's and the recorder's subscriptions matched before the learner starts
    assert wait_until(probe.sees, timeout=60.0), stack.logs_text()
    topics = ("vessel_state", "thruster_command", "policy_sensitivity")
    stack.wait_log("asv_recorder", *(f"matched /{t}: " for t in topics))
    started = time.monotonic()
    learner = stack.start(
        "asv_learner",
        estimator="lstd_dpg",  # m episodes per update, no evaluation episodes
        evaluation_episodes=0,
        safe_updates=False,
        episodes_per_update=EPISODES,
        updates=1,
        final_evaluation=False,
        checkpoint_path=str(ckpt),
        seed=1,
    )
    try:
        assert learner.wait(timeout=240.0) == 0, stack.log("asv_learner")
    except subprocess.TimeoutExpired:
        raise AssertionError(stack.logs_text()) from None
    wall = time.monotonic() - started

    def recorded() -> bool:
        path = run_dir / "recording.json"
        episodes = json.loads(path.read_text())["episodes"] if path.exists() else {}
        return len(episodes) == EPISODES and all(e["closed"] for e in episodes.values())

    assert wait_until(recorded, timeout=15.0), stack.log("asv_recorder")
    stack.procs["asv_recorder"].send_signal(signal.SIGINT)  # drains, closes, final summary
    assert stack.procs["asv_recorder"].wait(timeout=15.0) == 0, stack.log("asv_recorder")

    states, commands, sens = probe.snapshot()
    episodes = sorted({m.episode for m in states})
    assert len(episodes) == EPISODES
    lengths = []
    for ep in episodes:
        ep_states = [m for m in states if m.episode == ep]
        final = ep_states[-1]
        assert final.done and final.terminated, "a full episode of the default scenario docks"
        k = final.step
        lengths.append(k)
        assert [m.step for m in ep_states] == list(range(k + 1))
        assert [m.step for m in commands if m.episode == ep] == list(range(k))
        assert [m.step for m in sens if m.episode == ep] == list(range(k))
    summary = recorded_as_probed(run_dir, probe, episodes)
    assert summary["closed"]
    # the learner: every message joined, none missing, repeated, reordered or late
    saved = load_checkpoint(ckpt)
    messages = saved.metadata["messages"]
    zero = ("gaps", "duplicates", "out_of_order", "late", "invalid")
    assert {k: messages[k] for k in zero} == dict.fromkeys(zero, 0), messages
    assert messages["states"] == len(states) and messages["policy_outputs"] == len(sens)
    record = saved.history[0]
    assert record["episodes_used"] == EPISODES and not record["episodes_excluded"]
    assert record["transitions_used"] + record["transitions_excluded"] == sum(lengths)
    assert set(record["transitions_excluded_by_reason"]) <= {"failed_solve"}
    # the resends (exact repeats) were taken once by everyone: none is a duplicate above
    assert stack.procs["asv_simulator"].poll() is None  # nothing crashed
    assert stack.procs["asv_mpc_controller"].poll() is None
    print(
        f"\nload: K={lengths} in {wall:.1f} s ({wall / sum(lengths) * 1e3:.0f} ms/step); exact "
        f"repeats: probe {probe.repeats}, learner {messages['repeats']}, recorder "
        f"{summary['repeats_not_written']}"
    )
