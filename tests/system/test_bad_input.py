"""Bad input from outside the stack: commands into a running lockstep simulator process,
malformed params files of every node, damaged MCAP files given to the replay CLI."""

from __future__ import annotations

import math
import random
import re
import signal
import subprocess
import sys

import numpy as np
import pytest
from rclpy.serialization import serialize_message

from asv_common.qos import reliable_qos
from asv_model.scenario import load_scenario_config
from asv_model.vessel import load_vessel
from asv_msgs.msg import PolicySensitivity, ThrusterCommand, VesselState
from asv_recording.mcap_episode_writer import McapEpisodeWriter
from asv_sim.simulator import Simulator

CRUISE_F, CRUISE_A = [0.0, 60.0, 60.0], [math.pi / 2, 0.0, 0.0]
SEED = 11


def command(episode: int, step: int, force=CRUISE_F, azimuth=CRUISE_A) -> ThrusterCommand:
    msg = ThrusterCommand(episode=episode, step=step)
    msg.force, msg.azimuth = [float(f) for f in force], [float(a) for a in azimuth]
    return msg


def test_lockstep_process__nan_out_of_range_stale_future_commands__only_valid_ones_step(
    probe, stack, make_scenario, wait_until
):
    """Commands published from another process: NaN/inf, future and stale steps and another
    episode's are rejected (nothing published, counted by reason: in the log and in the
    simulator's counts at exit); an out-of-range command is clipped and reported; each state
    equals the core simulator's under the valid (sanitised) commands alone."""
    scenario = make_scenario(step_cap=50)
    sim = stack.start("asv_simulator", scenario_file=scenario)
    pub = probe.create_publisher(ThrusterCommand, "thruster_command", reliable_qos(100))
    assert wait_until(lambda: pub.get_subscription_count() >= 1, timeout=30.0), stack.logs_text()
    assert wait_until(lambda: probe.sees("vessel_state"), timeout=30.0), stack.logs_text()
    response = probe.reset(wait_until, seed=SEED)
    assert response.success
    ep = response.episode
    assert wait_until(lambda: len(probe.episode_states(ep)) == 1, timeout=10.0)

    # the same episode in the core simulator, stepped with the valid commands only
    vessel = load_vessel()
    reference = Simulator(vessel, load_scenario_config(scenario))
    reference.reset(seed=SEED)

    def assert_matches_core(msg: VesselState, force, azimuth) -> None:
        result = reference.step(force, azimuth)
        assert msg.step == result.state.step
        np.testing.assert_allclose(msg.eta, result.state.eta, rtol=0, atol=1e-12)
        np.testing.assert_allclose(msg.nu, result.state.nu, rtol=0, atol=1e-12)
        np.testing.assert_array_equal(msg.applied_force, result.applied_force)
        assert (msg.command_rejected, msg.command_clipped) == (result.rejected, result.clipped)

    # One publisher's commands arrive in order: the state that the valid command of a step
    # produces is the first state after the bad ones, so a bad one that stepped would show up
    # as an extra state before it (and in the step count at exit).
    # step 0: four bad commands, then the valid one: it steps once
    pub.publish(command(ep, 0, force=[0.0, math.nan, 10.0]))
    pub.publish(command(ep, 3))
    pub.publish(command(ep + 5, 0))
    pub.publish(command(ep, 0, azimuth=[math.pi / 2, math.inf, 0.0]))
    pub.publish(command(ep, 0))
    assert wait_until(lambda: len(probe.episode_states(ep)) == 2, timeout=10.0)
    state_1 = probe.episode_states(ep)[1]
    assert_matches_core(state_1, CRUISE_F, CRUISE_A)
    assert not state_1.command_rejected and not state_1.command_clipped
    # step 1: stale (step 0 again, another force), future, NaN; then out of range: clipped to
    # the thruster bounds and applied, reported in the state
    pub.publish(command(ep, 0, force=[0.0, 500.0, 500.0]))
    pub.publish(command(ep, 7))
    pub.publish(command(ep, 1, force=[math.nan] * 3))
    huge = [1e7, -1e7, 1e7]
    pub.publish(command(ep, 1, force=huge))
    assert wait_until(lambda: len(probe.episode_states(ep)) == 3, timeout=10.0)
    state_2 = probe.episode_states(ep)[2]
    assert state_2.command_clipped and not state_2.command_rejected
    np.testing.assert_array_equal(state_2.applied_force, np.clip(huge, vessel.f_min, vessel.f_max))
    assert_matches_core(state_2, huge, CRUISE_A)
    states = probe.episode_states(ep)
    assert [m.step for m in states] == [0, 1, 2]  # one state per valid command, nothing else
    assert all(np.all(np.isfinite([*m.eta, *m.nu, *m.applied_force])) for m in states)
    # the first rejection of each reason is logged at once (then at most once a second)
    first_logged = [
        r"command non_finite: step 0: force \[.*nan.*\(count 1\)",
        r"command future_step: step 3, current 0 \(count 1\)",
        rf"command wrong_episode: episode {ep + 5}, current {ep} \(count 1\)",
        r"command stale_step: step 0, current 1 \(count 1\)",
    ]
    stack.wait_log("asv_simulator", *first_logged, timeout=10.0)
    # every rejection counted by reason, two steps and nothing else: the counts at exit
    sim.send_signal(signal.SIGINT)
    assert sim.wait(timeout=15.0) == 0, stack.log("asv_simulator")
    counts = re.search(r"simulator stopped: (.*)", stack.log("asv_simulator", 20000))
    assert counts, stack.log("asv_simulator")
    stats = dict(item.rsplit(" ", 1) for item in counts.group(1).split(", "))
    stats = {k: int(v) for k, v in stats.items() if not k.startswith("state_resends")}
    assert stats == {
        "clipped": 1,
        "future_step": 2,
        "non_finite": 3,
        "stale_step": 1,
        "steps": 2,
        "wrong_episode": 1,
    }, stats


# (node, parameters, the field the error must name)
MALFORMED = {
    "simulator wrong type": ("asv_simulator", {"substeps": "four"}, "substeps"),
    "simulator unknown": ("asv_simulator", {"step_cap": 50}, "step_cap"),
    "controller wrong type": ("asv_mpc_controller", {"qos_depth": "deep"}, "qos_depth"),
    "controller theta wrong type": ("asv_mpc_controller", {"theta_g": "high"}, "theta_g"),
    "controller theta out of bounds": ("asv_mpc_controller", {"theta_g": [5.0]}, "theta_g"),
    "controller unknown": ("asv_mpc_controller", {"inject_failure": 3}, "inject_failure"),
    "learner wrong type": ("asv_learner", {"episodes_per_update": "two"}, "episodes_per_update"),
    "learner unknown": ("asv_learner", {"episodes_per_updates": 2}, "episodes_per_updates"),
    "learner theta_0 out of bounds": ("asv_learner", {"theta_g": [5.0]}, "theta_g"),
    "learner vessel missing": ("asv_learner", {"vessel_file": "/no/such_vessel.yaml"}, "vessel"),
    "recorder wrong type": ("asv_recorder", {"chunk_size": "big"}, "chunk_size"),
    "recorder unknown": ("asv_recorder", {"chunk_sizes": 4096}, "chunk_sizes"),
}


@pytest.mark.parametrize("case", sorted(MALFORMED))
def test_node_process__malformed_params_file__exits_nonzero_naming_the_field(case, stack, tmp_path):
    node, params, field = MALFORMED[case]
    if node == "asv_recorder":
        params = {**params, "run_dir": str(tmp_path / "run")}
    proc = stack.start(node, **params)
    try:
        proc.wait(timeout=20.0)
    except subprocess.TimeoutExpired:
        raise AssertionError(f"{node} kept running with {params}:\n{stack.log(node)}") from None
    out = stack.log(node)
    assert proc.returncode not in (0, None), out
    assert field in out and "Traceback" not in out, out
    assert not (tmp_path / "run").exists()  # the recorder wrote nothing


def _recording(path) -> bytes:
    topics = {"/vessel_state": "asv_msgs/msg/VesselState", "/ps": "asv_msgs/msg/PolicySensitivity"}
    writer = McapEpisodeWriter(path, topics, chunk_size=2048)
    for k in range(40):
        writer.write("/vessel_state", serialize_message(VesselState(episode=1, step=k)), k)
        sens = PolicySensitivity(episode=1, step=k, rows=14, cols=5)
        sens.policy_sensitivity = [0.01 * k] * 70
        writer.write("/ps", serialize_message(sens), k)
    writer.close()
    return path.read_bytes()


@pytest.mark.parametrize("damage", ["truncated", "corrupted"])
def test_replay_process__damaged_mcap__one_line_error_exit_1(damage, subprocess_env, tmp_path):
    """``python -m asv_bringup.replay`` itself (the in-process main() is tested in
    asv_bringup/test/test_mcap_reader_errors.py): one line on stderr, exit 1, no traceback."""
    data = bytearray(_recording(tmp_path / "episode_0001.mcap"))
    if damage == "truncated":
        data = data[: len(data) * 2 // 3]
    else:
        at = len(data) // 2
        data[at : at + 16] = random.Random(3).randbytes(16)
    bad = tmp_path / f"{damage}.mcap"
    bad.write_bytes(bytes(data))
    result = subprocess.run(
        [sys.executable, "-m", "asv_bringup.replay", str(bad), "--fast"],
        env=subprocess_env(),
        capture_output=True,
        text=True,
        timeout=30.0,
    )
    assert result.returncode == 1, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"replay: error: {bad}: "), result.stderr
    assert "Traceback" not in result.stderr and result.stdout == ""
