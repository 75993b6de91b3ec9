"""Report metrics and figures on synthetic episodes with known answers (no ROS graph)."""

from __future__ import annotations

import copy
import fcntl
import io
import os
import pty
import select
import struct
import termios

import numpy as np
import pytest

from asv_bringup import figures
from asv_bringup.progress import (
    MIN_BAR_COLUMNS,
    MissionMonitor,
    ProgressDisplay,
    Snapshot,
    UpdateSummary,
    terminal_columns,
)
from asv_bringup.report_episodes import Episode, RunInputs, episode_metrics
from asv_bringup.report_learning import accepted_evaluation_ids, final_episode, update_entry
from asv_learner.learner_status import status_fields, status_message
from asv_model.scenario import Scenario, load_scenario_config
from asv_model.vessel import load_vessel
from asv_msgs.msg import VesselState


@pytest.fixture(scope="module")
def inputs():
    vessel = load_vessel()
    scenario = Scenario(load_scenario_config(), vessel.radius)
    return RunInputs({}, scenario, vessel)


def synthetic(positions, modes, costs, *, statuses=None, valid=None, done=True, steps=None):
    n = len(positions)
    eta = np.column_stack([np.asarray(positions, float), np.zeros(n)])
    k = n - 1
    return Episode(
        episode=4,
        file="episode_0004.mcap",
        complete=True,
        problem=None,
        start_ns=0,
        counts={"/vessel_state": n},
        steps=np.arange(n) if steps is None else np.asarray(steps),
        eta=eta,
        nu=np.tile([0.1, 0.0, 0.0], (n, 1)),
        mode=np.asarray(modes),
        stage_cost=np.asarray(costs, float),
        done=done,
        terminated=False,
        truncated=done,
        applied_force=np.zeros((n, 3)),
        applied_azimuth=np.zeros((n, 3)),
        command_steps=np.arange(k),
        solver_status=np.zeros(k, int) if statuses is None else np.asarray(statuses),
        sensitivity_valid=np.ones(k, bool) if valid is None else np.asarray(valid),
        theta_versions=[0],
        theta=None,
        explored=True,
    )


def test_metrics__collision_with_an_obstacle_is_counted(inputs):
    centre = inputs.scenario.obstacle_centers[1]
    r = inputs.scenario.obstacle_radii[1] + inputs.scenario.vessel_radius
    # far away, then 0.5 (r_n + r0) from obstacle 2's centre, then just outside the circle
    positions = [(0.0, 0.0), centre + [0.5 * r, 0.0], centre + [1.01 * r, 0.0]]
    m = episode_metrics(synthetic(positions, [0, 0, 0], [0.0, 1.0, 2.0]), inputs)
    assert m["collision"] is True and m["collision_steps"] == 1
    assert m["min_clearance_ratio"] == pytest.approx(0.5, rel=1e-9)
    assert m["J"] == 3.0 and m["steps"] == 2


def test_metrics__docking_steps_outside_s(inputs):
    dock = inputs.scenario.dock_pose[:2]
    port = np.array([0.85460, 0.51929])  # row 3 of A: the quay side; b allows 0.5 m
    inside, outside = dock, dock + 2.0 * port
    assert inputs.scenario.in_safe_region(inside) and not inputs.scenario.in_safe_region(outside)
    positions = [(0.0, 0.0), outside, inside, outside]
    m = episode_metrics(synthetic(positions, [0, 0, 1, 1], [0, 1, 1, 1]), inputs)
    # the path-following state outside S does not count, the docking one does
    assert m["docking_steps"] == 2 and m["docking_steps_outside_S"] == 1


def test_metrics__solver_failures_and_step_integrity(inputs):
    ep = synthetic(
        [(0, 0)] * 5,
        [0] * 5,
        [0] * 5,
        statuses=[0, 1, 0, 3],
        valid=[True, False, False, True],
        steps=[0, 1, 1, 3, 4],
    )
    m = episode_metrics(ep, inputs)
    assert m["solver_failures"] == 2 and m["sensitivity_invalid"] == 2
    assert m["state_steps"] == {"missing": 1, "duplicated": 1}


class FakeUpdate:
    update_index = 1
    episodes = 2
    episode_costs = [10.0, 20.0]
    j_estimate = 15.0
    gradient = [3.0, 4.0]
    gradient_norm = 5.0
    theta_before = [1.0, 1.0]
    theta_after = [1.0, 2.0]
    learning_rate = 0.1
    transitions_used = 30
    transitions_excluded = 2
    critic_v_condition = float("inf")
    critic_w_condition = 7.0
    estimator = "parameter_space"
    gradient_normalized = [0.6, 0.8]
    step_scale = 0.5
    safety = "shortened: x1: seed 3: not docked"
    evaluation_costs = [11.0, 13.0]
    evaluation_j = 12.0
    evaluation_min_clearance = 1.3
    evaluation_docking_steps_outside_s = 0


def test_update_entry__consistency_of_recorded_costs():
    episodes = [
        {"episode": 1, "file": "episode_0001.mcap", "J": 10.0, "steps": 5, "success": True,
         "collision": False, "docking_steps_outside_S": 0, "solver_failures": 0},
        {"episode": 2, "file": "episode_0002.mcap", "J": 20.0, "steps": 6, "success": False,
         "collision": True, "docking_steps_outside_S": 3, "solver_failures": 1},
    ]  # fmt: skip
    entry = update_entry(1, FakeUpdate(), None, episodes)
    assert entry["J_consistent"] is True and entry["theta_change_norm"] == 1.0
    assert entry["gradient_normalized_norm"] == 1.0 and entry["step_scale"] == 0.5
    assert entry["evaluation_j"] == 12.0 and entry["safety"].startswith("shortened")
    assert entry["collisions"] == 1 and entry["docking_steps_outside_S"] == 3
    episodes[1] = {**episodes[1], "J": 20.5}
    assert update_entry(1, FakeUpdate(), None, episodes)["J_consistent"] is False
    assert update_entry(1, FakeUpdate(), None, episodes[:1])["J_consistent"] is False


def test_update_entry__from_checkpoint_history_when_unpublished():
    record = {
        "update_index": 2, "skipped": True, "skip_reason": "no usable episode", "J": [],
        "J_mean": "nan", "gradient": [], "gradient_norm": "nan", "theta_before": [1.0],
        "theta_after": [1.0], "transitions_used": 0, "transitions_excluded": 12,
    }  # fmt: skip
    entry = update_entry(2, None, record, [])
    assert entry["skipped"] and not entry["published"] and entry["transitions_excluded"] == 12
    assert np.isnan(entry["gradient_norm"]) and entry["theta_change_norm"] == 0.0


def test_final_episode__prefers_the_learners_evaluation_record():
    metrics = [
        {"episode": 1, "policy_index": 0, "exploration": True},
        {"episode": 2, "policy_index": 1, "exploration": False},
        {"episode": 3, "policy_index": 1, "exploration": True},
    ]
    ckpt = {"metadata": {"final_evaluation": {"episode": 2}}}
    assert final_episode(metrics, ckpt, 1)["episode"] == 2
    assert final_episode(metrics, None, 1)["episode"] == 2
    chosen = final_episode(metrics[:1], None, 1)
    assert chosen["episode"] == 1 and chosen["evaluation"] is False
    assert final_episode([], None, 0) is None


def test_halfplane_polygon__unit_square_and_empty():
    a = np.array([[1, 0], [-1, 0], [0, 1], [0, -1]], float)
    square = figures.halfplane_polygon(a, np.array([1.0, 1.0, 1.0, 1.0]))
    assert sorted(map(tuple, np.round(square, 9))) == [(-1, -1), (-1, 1), (1, -1), (1, 1)]
    assert len(figures.halfplane_polygon(a, np.array([1.0, -2.0, 1.0, 1.0]))) == 0


def test_halfplane_polygon__scenario_s_contains_the_dock(inputs):
    s = inputs.scenario
    poly = figures.halfplane_polygon(s.safe_region_a, s.safe_region_b)
    assert len(poly) == 4
    for vertex in poly:  # inside S, at a corner (two constraints active)
        slack = s.safe_region_b - s.safe_region_a @ vertex
        assert np.all(slack >= -1e-9) and np.sum(np.abs(slack) < 1e-6) == 2
    assert s.in_safe_region(s.dock_pose[:2])


@pytest.mark.slow
def test_figures__write_every_png_from_synthetic_data(inputs, tmp_path):
    s, v = inputs.scenario, inputs.vessel
    geometry = figures.MapGeometry(
        s.path.points, s.obstacle_centers, s.obstacle_radii, s.vessel_radius,
        s.safe_region_a, s.safe_region_b, np.array(s.config.start_pose), s.dock_pose,
    )  # fmt: skip
    traces = [figures.PathTrace(s.path.points[::50], u) for u in range(2)]
    traces.append(figures.PathTrace(s.path.points[::40], 2, evaluation=True))
    out = [figures.plot_paths(geometry, traces, 2, tmp_path / figures.FILES["paths"])]
    theta = np.tile(np.arange(14.0), (3, 1))
    from asv_mpc_controller.theta import THETA

    out.append(figures.plot_theta(theta, THETA.labels(), THETA.slices(), tmp_path / "t.png"))
    out.append(
        figures.plot_learning(
            np.array([1, 2]),
            np.array([5.0, 4.0]),
            np.array([1.0, 0.5]),
            tmp_path / "l.png",
            3.5,
            [[4.0, 6.0], [3.0, 5.0]],
            evaluation=[5.5, 4.5, 3.9],
            clearance=[1.22, 1.25, 1.3],
        )  # fmt: skip
    )
    k = 20
    out += figures.plot_final_episode(
        figures.FinalEpisode(
            t=np.arange(k + 1) * 0.5, pose_error=np.zeros((k + 1, 3)), nu=np.zeros((k + 1, 3)),
            t_input=np.arange(k) * 0.5, force=np.ones((k, 3)), azimuth=np.zeros((k, 3)),
            f_min=v.f_min, f_max=v.f_max, alpha_min=v.alpha_min, alpha_max=v.alpha_max,
            thruster_names=tuple(t.name for t in v.thrusters),
            fixed_angle=tuple(t.kind == "tunnel" for t in v.thrusters), title="synthetic",
            t_switch=4.0,
        ),
        tmp_path,
    )  # fmt: skip
    assert len(out) == 6
    for path in out:
        assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and path.stat().st_size > 5000


def test_progress_display__plain_lines_without_a_terminal():
    stream = io.StringIO()
    display = ProgressDisplay(3, 1, stream=stream)
    snap = Snapshot(started=0.0, last_activity=0.0, status={"phase": "collecting"})
    display.refresh(snap)
    assert stream.getvalue() == ""
    done = Snapshot(
        started=0.0, last_activity=1.0, episodes_done=1, last_episode_cost=12.5,
        last_episode_steps=180, last_episode_docked=True,
        updates=(UpdateSummary(1, 12.5, 3.0, 0.1, 11.0, "passed"),),
    )  # fmt: skip
    display.refresh(done)
    display.refresh(done)  # nothing new: nothing printed twice
    lines = stream.getvalue().splitlines()
    assert lines == [
        "mission: episode 1/3 done: docked, K = 180, J = 12.50",
        "mission: update 1: J = 11 on the evaluation seeds (batch 12.5), |dtheta| = 0.1, "
        "safety passed",
    ]
    # the status as the monitor keeps it: the fields of the learner's typed message
    status = status_fields(
        status_message({"phase": "collecting", "update": 1, "episode": 2, "of": 2})
    )
    text = display.describe(Snapshot(0.0, 0.0, step=7, episode_cost=1.25, status=status))
    assert text == "update 1/1 episode 2/2 step 7 J 1.2"
    status["episodes_of"] = 0  # not known: no "/of"
    text = display.describe(Snapshot(0.0, 0.0, step=7, episode_cost=1.25, status=status))
    assert text == "update 1/1 episode 2 step 7 J 1.2"


def _pty(columns: int):
    """A pseudo-terminal of ``columns`` columns: (the stream a display writes to, master fd)."""
    master, slave = pty.openpty()
    fcntl.ioctl(slave, termios.TIOCSWINSZ, struct.pack("HHHH", 24, columns, 0, 0))
    return os.fdopen(slave, "w"), master


def _read_all(master: int) -> str:
    out = b""
    while select.select([master], [], [], 0.2)[0]:
        out += os.read(master, 65536)
    return out.decode(errors="replace")


DONE = Snapshot(
    started=0.0, last_activity=1.0, episodes_done=1, last_episode_cost=12.5,
    last_episode_steps=180, last_episode_docked=True,
    updates=(UpdateSummary(1, 12.5, 3.0, 0.1, 11.0, "passed"),),
)  # fmt: skip


def test_progress_display__terminal_without_a_width__plain_lines():
    stream, master = _pty(0)  # a terminal that reports 0 columns (some CI / serial consoles)
    try:
        assert terminal_columns(stream) == 0
        display = ProgressDisplay(3, 1, stream=stream)
        display.message("started asv_recorder (pid 1)")
        display.refresh(DONE)
        display.close()
        text = _read_all(master)
    finally:
        stream.close()
        os.close(master)
    assert text.splitlines() == [
        "mission: started asv_recorder (pid 1)",
        "mission: episode 1/3 done: docked, K = 180, J = 12.50",
        "mission: update 1: J = 11 on the evaluation seeds (batch 12.5), |dtheta| = 0.1, "
        "safety passed",
    ]


def test_progress_display__wide_terminal__a_bar():
    stream, master = _pty(MIN_BAR_COLUMNS + 40)
    try:
        display = ProgressDisplay(3, 1, stream=stream)
        display.refresh(DONE)
        display.close()
        text = _read_all(master)
    finally:
        stream.close()
        os.close(master)
    assert "1/3 episodes |" in text and "episode 1/3 done" not in text


def test_mission_monitor__a_resent_state_is_no_progress(ros_context):
    """The simulator resends a state whose command does not come (a stalled controller): the
    stall watch must still see the stall, and the episode's J must not count it twice."""
    monitor = MissionMonitor(context=ros_context)
    try:
        for step in range(3):
            state = VesselState(episode=1, step=step, stage_cost=2.0 * step)
            monitor._on_state(state)
        before = monitor.snapshot()
        assert before.step == 2 and before.episode_cost == 6.0
        monitor._on_state(copy.deepcopy(state))  # resent, unchanged
        after = monitor.snapshot()
        assert after.last_activity == before.last_activity and after.episode_cost == 6.0
        monitor._on_state(VesselState(episode=1, step=3, stage_cost=1.0))
        assert monitor.snapshot().episode_cost == 7.0
    finally:
        monitor.destroy_node()


def test_accepted_evaluation__the_episodes_of_the_candidate_the_update_took():
    ev = [
        {"episode": 7, "tag": "u2 candidate x1 seed 11"},
        {"episode": 8, "tag": "u2 candidate x1 seed 12"},
        {"episode": 9, "tag": "u2 candidate x0.5 seed 11"},
        {"episode": 10, "tag": "u2 candidate x0.5 seed 12"},
    ]
    shortened = {"step_scale": 0.5, "safety": "shortened: x1: ...", "evaluation_episodes": ev}
    assert accepted_evaluation_ids(shortened) == [9, 10]
    assert accepted_evaluation_ids({**shortened, "step_scale": 1.0, "safety": "passed"}) == [7, 8]
    assert accepted_evaluation_ids({**shortened, "step_scale": 0.0}) == []  # rejected
    off = {"step_scale": 1.0, "safety": "off", "evaluation_episodes": [
        {"episode": 3, "tag": "u1 evaluation seed 5"}]}  # fmt: skip
    assert accepted_evaluation_ids(off) == [3]
    assert accepted_evaluation_ids(None) == []
