"""Every node, started as a process the way a user does (``python -m <module>``, what
``./asv run <module>`` runs), says at once that it is up and what it waits for; a managed node
started unconfigured says so and comes up over its lifecycle services."""

from __future__ import annotations

import re

import pytest
from rclpy.node import Node

from asv_common.lifecycle import LifecycleClient

START_LINES = {
    "asv_simulator": r"\[asv_simulator\]: simulator ready \(lockstep, dt 0\.5 s, scenario "
    r"'default'\): publishing /vessel_state, episodes start on /reset_episode",
    "asv_mpc_controller": r"\[asv_mpc_controller\]: MPC ready \(lockstep\): cartesian inputs, "
    r"N=60; answering /vessel_state",
    # the default estimator's batch (parameter_space: 2 x 6 pairs), not episodes_per_update
    "asv_learner": r"\[asv_learner\]: learner ready: 13 update\(s\) of 12 parameter_space "
    r"episode\(s\) \+ 4 evaluation episode\(s\) each; "
    r"waiting for /reset_episode and /asv_mpc_controller/set_parameters_atomically",
    # the record's topics and the standard view topics (docs/standard-topics.md)
    "asv_recorder": r"\[asv_recorder\]: recording \['/diagnostics', '/learning_update', "
    r"'/mpc_horizon', '/mpc_markers', '/odom', '/policy_sensitivity', '/reference_path', "
    r"'/scenario_markers', '/tf', '/tf_static', '/thruster_command', '/thruster_markers', "
    r"'/travelled_path', '/vessel_state'\] to ",
}


@pytest.mark.parametrize("node", sorted(START_LINES))
def test_node_process__prints_a_start_line_when_up(node, stack, tmp_path):
    params = {"run_dir": str(tmp_path / "run")} if node == "asv_recorder" else {}
    stack.start(node, **params)  # alone: nothing to talk to, so it only waits
    stack.wait_log(node, START_LINES[node], timeout=60.0)
    assert stack.procs[node].poll() is None, stack.log(node)


@pytest.mark.parametrize("node", ["asv_mpc_controller", "asv_simulator"])
def test_managed_node_process__waits_unconfigured_then_is_brought_up_over_its_services(
    node, stack, ros_context, spin, wait_until
):
    """With ``autostart: false`` (how the runner and the launch file start it) the node says
    it waits for its change_state; configured and activated from another process over its
    lifecycle services, it prints its usual start line."""
    stack.start(node, autostart=False)
    stack.wait_log(node, rf"\[{node}\]: unconfigured: waiting for /{node}/change_state")
    manager = Node("lifecycle_manager", context=ros_context)
    lifecycle = LifecycleClient(manager, f"/{node}")
    spin(manager)
    assert wait_until(lifecycle.ready, timeout=30.0), stack.log(node)
    assert not re.search(START_LINES[node], stack.log(node))  # not up before it is activated
    for transition in ("configure", "activate"):
        requested = lifecycle.request(transition)
        assert wait_until(lambda r=requested: lifecycle.result(r) is not None, timeout=60.0), (
            f"no outcome of {transition}: {stack.log(node)}"
        )
        assert lifecycle.result(requested), stack.log(node)
    stack.wait_log(node, rf"\[{node}\]: configured: ", START_LINES[node], timeout=10.0)
    future = lifecycle.get_state()
    assert wait_until(future.done, timeout=10.0) and future.result().current_state.label == "active"
    assert stack.procs[node].poll() is None, stack.log(node)
