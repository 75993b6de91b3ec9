"""The simulator, controller, learner and recorder nodes in one process on one rclpy
MultiThreadedExecutor (how ``asv_bringup.mission --in-process`` runs them)."""

from __future__ import annotations

import threading

import numpy as np
from rclpy.executors import MultiThreadedExecutor
from rclpy.parameter import Parameter

from asv_bringup.scene_figure import scene_figure
from asv_learner.learner_node import LearnerNode
from asv_mpc_controller.controller_node import MpcControllerNode
from asv_recording.recorder_node import RecorderNode
from asv_sim.simulator_node import SimulatorNode

CAP, EPISODES = 12, 2


def test_multithreaded_executor__learner_driven_episodes__recorded_mcap_matches_probe(
    ros_context, probe, wait_until, make_scenario, recorded_as_probed, read_bag, tmp_path
):
    files = [Parameter("scenario_file", value=make_scenario(step_cap=CAP))]
    run_dir = tmp_path / "run"
    sim = SimulatorNode(context=ros_context, parameter_overrides=files)  # default settings
    # its /diagnostics every 0.2 s: some fall inside the short episodes (recorded there too)
    ctrl = MpcControllerNode(
        context=ros_context,
        parameter_overrides=[*files, Parameter("diagnostics_period", value=0.2)],
    )
    recorder = RecorderNode(
        context=ros_context,
        parameter_overrides=[
            Parameter("run_dir", value=str(run_dir)),
            Parameter("grace_period", value=0.3),
        ],
    )
    learner_params = {  # the paper's estimator, no evaluation episodes: m episodes per update
        "estimator": "lstd_dpg",
        "evaluation_episodes": 0,
        "safe_updates": False,
        "episodes_per_update": EPISODES,
        "updates": 1,
        "final_evaluation": False,
        "checkpoint_path": str(tmp_path / "ckpt.json"),
        "seed": 2,
    }
    learner = LearnerNode(
        context=ros_context,
        parameter_overrides=[Parameter(k, value=v) for k, v in learner_params.items()],
        autostart=False,
    )
    nodes = [sim, ctrl, recorder, learner]
    executor = MultiThreadedExecutor(num_threads=4, context=ros_context)
    for node in nodes:
        executor.add_node(node)
    thread = threading.Thread(target=executor.spin, name="mt-spin", daemon=True)
    thread.start()
    try:
        # every subscriber (the learner's, the recorder's, the probe's) matched before episode 1
        assert wait_until(
            lambda: (
                sim._state_out.get_subscription_count() >= 4
                and ctrl._cmd_out.get_subscription_count() >= 3
                and ctrl._sens_out.get_subscription_count() >= 3
                and learner._update_pub.get_subscription_count() >= 2
            ),
            timeout=20.0,
        )
        learner.start()
        assert wait_until(learner.finished.is_set, timeout=60.0), learner.status
        assert learner.exit_code == 0 and learner.error is None, learner.error

        def closed() -> bool:
            episodes = recorder.stats["episodes"]
            return len(episodes) == EPISODES and all(e["closed"] for e in episodes.values())

        assert wait_until(closed, timeout=10.0), recorder.summary()
        assert wait_until(lambda: len(probe.updates) == 1, timeout=5.0)
    finally:
        executor.shutdown(timeout_sec=5.0)
        thread.join(timeout=5.0)
        stuck = thread.is_alive()
        for node in nodes:
            node.destroy_node()  # the recorder closes its files
    assert not stuck, "MultiThreadedExecutor did not stop"

    states, commands, sens = probe.snapshot()
    episodes = sorted({m.episode for m in states})
    assert len(episodes) == EPISODES
    for ep in episodes:  # every episode ran to its end, each step exactly once
        assert [m.step for m in states if m.episode == ep] == list(range(CAP + 1))
        assert [m.step for m in commands if m.episode == ep] == list(range(CAP))
        assert [m.step for m in sens if m.episode == ep] == list(range(CAP))
    summary = recorded_as_probed(run_dir, probe, episodes)
    assert sorted(p.name for p in run_dir.iterdir()) == [
        "episode_0001.mcap",
        "episode_0002.mcap",
        "learning.mcap",
        "recording.json",
    ]
    assert summary["closed"] and summary["learning"]["counts"]["/learning_update"] == 1
    # the run's health history (as ros2 bag record -a keeps it): every node's /diagnostics in
    # learning.mcap and, while an episode ran, in its file; the TF tree in every episode file
    assert summary["learning"]["counts"]["/diagnostics"] >= 1
    health = read_bag(run_dir / "learning.mcap")["/diagnostics"]
    names_seen = {s.name for m in health for s in m.status}
    assert {"/asv_simulator: simulator", "/asv_mpc_controller: mpc"} <= names_seen, names_seen
    in_episodes = 0
    for ep in episodes:
        bag = read_bag(run_dir / f"episode_{ep:04d}.mcap")
        in_episodes += len(bag.get("/diagnostics", []))
        (tree,) = bag["/tf_static"]
        assert {(t.header.frame_id, t.child_frame_id) for t in tree.transforms} == {
            ("map", "odom"),
            ("map", "ned"),
        }
        body = [m.transforms[0] for m in bag["/tf"]]
        assert {(t.header.frame_id, t.child_frame_id) for t in body} == {("odom", "base_link")}
        # one per state, by arrival (a boundary message may sit in the neighbouring file)
        assert CAP - 1 <= len(body) <= CAP + 3, len(body)
        odom = {(o.header.stamp.sec, o.header.stamp.nanosec): o for o in bag["/odom"]}
        for t in body:  # where both are in the file: the same pose
            o = odom.get((t.header.stamp.sec, t.header.stamp.nanosec))
            if o is not None:
                assert t.transform.translation.x == o.pose.pose.position.x
                assert t.transform.translation.y == o.pose.pose.position.y
    assert in_episodes >= 1
    # the standard topics are in every episode file (docs/standard-topics.md): the latched
    # scene at each file's start, odometry and plans of (nearly) every step; rosbags decodes
    # them (recorded_as_probed compared their counts with view_counts)
    for ep in episodes:
        view = summary["episodes"][str(ep)]["view_counts"]
        assert {k: view.get(k, 0) >= 1 for k in ("/scenario_markers", "/reference_path")} == {
            "/scenario_markers": True,
            "/reference_path": True,
        }, view
        assert view.get("/mpc_markers", 0) >= 1, view
        # by arrival: a message at an episode boundary may sit in the neighbouring file;
        # odom of steps 0, 10 and the last (view_every 10), plans of steps 0 and 10
        assert 2 <= view["/odom"] <= 4 and 1 <= view["/mpc_horizon"] <= 3, view
    drawn = scene_figure(run_dir / "episode_0001.mcap", tmp_path / "scene.png")
    assert drawn["scenario_markers"] == 8  # 3 obstacles, 3 collision circles, S, the dock
    assert drawn["mpc_markers"] == 3 and drawn["mpc_horizon"] == ctrl.policy.config.horizon + 1
    assert drawn["travelled_path"] == CAP + 1 and drawn["thruster_markers"] == 5
    assert (tmp_path / "scene.png").stat().st_size > 10_000
    # the learner saw the same messages, joined without a gap, duplicate or late one
    counts = learner.collector.counters
    assert {k: counts[k] for k in ("gaps", "duplicates", "out_of_order", "late", "invalid")} == {
        "gaps": 0,
        "duplicates": 0,
        "out_of_order": 0,
        "late": 0,
        "invalid": 0,
    }
    assert counts["states"] == len(states) and counts["policy_outputs"] == len(sens)
    update = probe.updates[0]
    assert update.transitions_used + update.transitions_excluded == EPISODES * CAP
    assert update.transitions_used == counts["transitions"]
    # the recorded LearningUpdate is the published one
    (recorded,) = read_bag(run_dir / "learning.mcap")["/learning_update"]
    assert recorded.update_index == update.update_index == 1
    np.testing.assert_array_equal(recorded.theta_after, update.theta_after)
    np.testing.assert_array_equal(recorded.gradient, update.gradient)
