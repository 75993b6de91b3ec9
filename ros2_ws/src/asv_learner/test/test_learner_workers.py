"""The learner node with W workers (simulator + controller pairs in namespaces of their own),
all in this process on real DDS: the same seeds give bit-identical theta with W = 1 and W = 2
(both estimators: lstd_dpg's exploration noise is a function of the spec, not of the worker),
both workers take episodes, and a worker that appears mid-run is used."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from rclpy.parameter import Parameter

from asv_learner.checkpoint import load_checkpoint
from asv_learner.learner_node import LearnerNode
from asv_mpc_controller.controller_node import MpcControllerNode
from asv_sim.simulator_node import SimulatorNode

STEP_CAP = 12
RUN_TIMEOUT = 120.0
# 12-step episodes never dock: the safety evaluation is off (test_learner_node checks it)
LEARNER = {
    "perturbation_pairs": 2,
    "episodes_per_update": 3,
    "evaluation_episodes": 1,
    "safe_updates": False,
    "updates": 1,
    "final_evaluation": False,
    "seed": 7,
    "service_timeout": 10.0,
}


@pytest.fixture
def scenario(tmp_path):
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump({"step_cap": STEP_CAP}))
    return [Parameter("scenario_file", value=str(path))]


def worker(ctx, scenario, namespace: str) -> tuple[SimulatorNode, MpcControllerNode]:
    return (
        SimulatorNode(context=ctx, parameter_overrides=scenario, namespace=namespace),
        MpcControllerNode(context=ctx, parameter_overrides=scenario, namespace=namespace),
    )


def run_learner(ctx, spin, wait_until, path, workers: list[str], **params) -> LearnerNode:
    values = {**LEARNER, "checkpoint_path": str(path), "workers": workers, **params}
    node = LearnerNode(
        context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in values.items()]
    )
    spin(node)
    assert wait_until(node.finished.is_set, timeout=RUN_TIMEOUT), node.status
    assert node.exit_code == 0 and node.error is None, node.error
    return node


@pytest.mark.parametrize("estimator", ["parameter_space", "lstd_dpg"])
def test_workers__w1_and_w2_give_bit_identical_theta(
    estimator, ros_context, spin, wait_until, scenario, tmp_path
):
    namespaces = ["/worker_0", "/worker_1"]
    nodes = [n for ns in ["/single", *namespaces] for n in worker(ros_context, scenario, ns)]
    spin(*nodes)
    # discovery off: the three stacks share the domain, each learner uses the ones it names
    one = run_learner(
        ros_context, spin, wait_until, tmp_path / "w1.json", ["/single"],
        estimator=estimator, discover_workers=False,
    )  # fmt: skip
    two = run_learner(
        ros_context, spin, wait_until, tmp_path / "w2.json", namespaces,
        estimator=estimator, discover_workers=False,
    )  # fmt: skip
    assert one.usable_workers() == ["/single"] and two.usable_workers() == namespaces
    a, b = load_checkpoint(tmp_path / "w1.json"), load_checkpoint(tmp_path / "w2.json")
    ha, hb = a.history[0], b.history[0]
    assert np.array_equal(a.theta, b.theta)  # bit-identical
    assert not np.array_equal(ha["theta_after"], ha["theta_before"])
    assert ha["gradient_z"] == hb["gradient_z"] and ha["J"] == hb["J"]
    assert [e["tag"] for e in ha["episodes"]] == [e["tag"] for e in hb["episodes"]]
    # both workers ran episodes of the batch; each record names its worker
    assert {e["worker"] for e in ha["episodes"]} == {"/single"}
    assert {e["worker"] for e in hb["episodes"]} == set(namespaces)
    summary = b.metadata["workers"]
    assert all(summary[ns]["episodes"] >= 1 for ns in namespaces), summary
    assert b.metadata["workers_lost"] == []
    # every transition of every episode joined by (worker, episode, step), nothing dropped
    counts = two.counters
    assert counts["gaps"] == counts["duplicates"] == counts["late"] == 0, counts
    batch = 2 * LEARNER["perturbation_pairs"] if estimator == "parameter_space" else 3
    episodes = 1 + batch + LEARNER["evaluation_episodes"]
    assert counts["transitions"] == episodes * STEP_CAP
    if estimator == "lstd_dpg":  # the noise seed was the spec's, used as given
        assert all(n.config.exploration.derive_seed is False for n in nodes[1::2])


def test_workers__a_worker_that_appears_mid_run_is_used(
    ros_context, spin, wait_until, scenario, tmp_path
):
    first = worker(ros_context, scenario, "/worker_0")
    spin(*first)
    path = tmp_path / "ckpt.json"
    values = {
        **LEARNER,
        "checkpoint_path": str(path),
        "workers": ["/worker_0"],
        "perturbation_pairs": 4,
        "updates": 2,
    }
    node = LearnerNode(
        context=ros_context, parameter_overrides=[Parameter(k, value=v) for k, v in values.items()]
    )
    spin(node)
    # once the first episodes ran on worker_0 alone, a second worker appears
    assert wait_until(lambda: node.workers["/worker_0"].episodes_run >= 2, timeout=RUN_TIMEOUT)
    spin(*worker(ros_context, scenario, "/worker_7"))
    assert wait_until(node.finished.is_set, timeout=RUN_TIMEOUT), node.status
    assert node.exit_code == 0, node.error
    done = load_checkpoint(path)
    ran_on = [e["worker"] for r in done.history for e in r["episodes"]]
    assert "/worker_7" in ran_on and ran_on[0] == "/worker_0"
    assert done.metadata["workers"]["/worker_7"]["episodes"] >= 1
    assert node.status["workers"] == ["/worker_0", "/worker_7"]


def test_workers__a_worker_of_another_vessel_is_not_used(
    ros_context, spin, wait_until, scenario, tmp_path
):
    """theta's normalised coordinates are the vessel's (theta_a is a force): a worker whose
    controller offers another vessel's theta_scale is dropped before its first episode and the
    episode runs on a worker of the run's vessel."""
    from rclpy.node import Node

    from asv_common import names
    from asv_common.config_io import config_path
    from asv_model.scenario import PACKAGE_DIR as MODEL_DIR
    from asv_model.vessel import load_vessel
    from asv_mpc_controller.theta import coordinates_for_vessel
    from asv_msgs.msg import PolicySensitivity

    good = worker(ros_context, scenario, "/worker_0")
    simulator = SimulatorNode(context=ros_context, parameter_overrides=scenario, namespace="/w9")
    # a controller of CyberShip II (only its parameters: no episode may reach it)
    other = Node("asv_mpc_controller", namespace="/w9", context=ros_context)
    cs2 = coordinates_for_vessel(load_vessel(config_path(MODEL_DIR, "vessel_cybership2.yaml")))
    other.declare_parameter(names.THETA_SCALE_PARAMETER, cs2.scale.tolist())
    other.create_publisher(PolicySensitivity, names.POLICY_SENSITIVITY, 10)
    spin(*good, simulator, other)
    node = run_learner(
        ros_context, spin, wait_until, tmp_path / "ckpt.json", ["/worker_0", "/w9"],
        discover_workers=False,
    )  # fmt: skip
    assert sorted(node.lost_workers) == ["/w9"]
    assert "another vessel" in node.lost_workers["/w9"]["reason"]
    done = load_checkpoint(tmp_path / "ckpt.json")
    assert {e["worker"] for r in done.history for e in r["episodes"]} == {"/worker_0"}
    scale = list(good[1].get_parameter(names.THETA_SCALE_PARAMETER).value)
    assert done.metadata[names.THETA_SCALE_PARAMETER] == scale
    other.destroy_node()
