"""Every node, started as a process the way a user does (``python -m <module>``, what
``./asv run <module>`` runs), says at once that it is up and what it waits for."""

from __future__ import annotations

import pytest

START_LINES = {
    "asv_simulator": r"\[asv_simulator\]: simulator ready \(lockstep, dt 0\.5 s, scenario "
    r"'default'\): publishing /vessel_state, episodes start on /reset_episode",
    "asv_mpc_controller": r"\[asv_mpc_controller\]: MPC ready \(lockstep\): cartesian inputs, "
    r"N=60; answering /vessel_state",
    "asv_learner": r"\[asv_learner\]: learner ready: 13 update\(s\) of 10 episode\(s\); "
    r"waiting for /reset_episode and /asv_mpc_controller/set_parameters_atomically",
    "asv_recorder": r"\[asv_recorder\]: recording \['/learning_update', '/policy_sensitivity', "
    r"'/thruster_command', '/vessel_state'\] to ",
}


@pytest.mark.parametrize("node", sorted(START_LINES))
def test_node_process__prints_a_start_line_when_up(node, stack, tmp_path):
    params = {"run_dir": str(tmp_path / "run")} if node == "asv_recorder" else {}
    stack.start(node, **params)  # alone: nothing to talk to, so it only waits
    stack.wait_log(node, START_LINES[node], timeout=60.0)
    assert stack.procs[node].poll() is None, stack.log(node)
