"""The simulator and the MPC controller as separate OS processes (SPEC section 6)."""

from __future__ import annotations

import signal
import time

import numpy as np
import yaml


def _params_file(tmp_path, name: str, node: str, params: dict) -> str:  # noqa: ANN001
    path = tmp_path / f"{name}.yaml"
    path.write_text(yaml.safe_dump({node: {"ros__parameters": params}}))
    return str(path)


def _start_stack(tmp_path, ros_process, sim: dict | None = None, ctrl: dict | None = None):  # noqa: ANN001, ANN202
    sim_file = _params_file(tmp_path, "sim", "asv_simulator", sim or {})
    ctrl_file = _params_file(tmp_path, "ctrl", "asv_mpc_controller", ctrl or {})
    logs = {}
    procs = {}
    for key, module, pfile in (
        ("sim", "asv_sim.simulator_node", sim_file),
        ("ctrl", "asv_mpc_controller.controller_node", ctrl_file),
    ):
        logs[key] = open(tmp_path / f"{key}.log", "w")  # noqa: SIM115
        procs[key] = ros_process(
            "-m", module, "--ros-args", "--params-file", pfile, stdout=logs[key], stderr=logs[key]
        )
    return procs, ctrl_file


def test_full_episode_across_processes__docks_with_no_drop_or_duplicate(
    probe, steps, wait_until, ros_process, tmp_path
):  # noqa: ANN001
    # resend_period 0: a resend (a first solve slower than the period under load) would be a
    # legitimate duplicate state; this test asserts that nothing is ever duplicated
    procs, _ = _start_stack(tmp_path, ros_process, sim={"resend_period": 0.0})
    for topic in ("vessel_state", "thruster_command", "policy_sensitivity"):
        assert wait_until(lambda t=topic: probe.matched_publishers(t) >= 1, timeout=60.0), topic
    assert wait_until(lambda: probe.count_subscribers("vessel_state") >= 2, timeout=30.0)
    response = probe.reset(wait_until, seed=3)
    assert response.success
    episode = response.episode
    t0 = time.monotonic()
    assert wait_until(lambda: any(m.done for m in probe.episode_states(episode)), timeout=240.0), (
        tmp_path / "ctrl.log"
    ).read_text()[-2000:]
    wall = time.monotonic() - t0
    assert wait_until(
        lambda: len(steps(probe.snapshot()[2], episode)) == len(probe.episode_states(episode)) - 1,
        timeout=10.0,
    ), [steps(m, episode)[:5] + [len(steps(m, episode))] for m in probe.snapshot()]
    states, commands, sens = probe.snapshot()
    k_states = steps(states, episode)
    final = [m for m in states if m.episode == episode][-1]
    assert final.done and final.terminated and not final.truncated, "did not dock"
    K = final.step
    assert K <= 600
    # zero dropped, duplicated or out-of-order messages, counted over the whole episode
    assert k_states == list(range(K + 1))
    assert steps(commands, episode) == list(range(K))
    assert steps(sens, episode) == list(range(K))
    bad = [
        (m.step, m.solver_status, m.solver_message, m.sensitivity_valid)
        for m in sens
        if m.episode == episode and not (m.solver_status == 0 and m.sensitivity_valid)
    ]
    assert not bad, bad
    for m in states:
        assert np.all(np.isfinite(m.eta)) and np.all(np.isfinite(m.nu))
    print(f"K={K} wall={wall:.1f}s ({wall / K * 1e3:.0f} ms/step across processes)")
    for p in procs.values():
        assert p.poll() is None  # nothing crashed


def test_realtime__controller_killed__watchdog_zeroes_thrust_and_flags_it(
    probe, steps, wait_until, ros_process, tmp_path
):  # noqa: ANN001
    procs, _ = _start_stack(
        tmp_path,
        ros_process,
        sim={"mode": "realtime", "watchdog_timeout": 1.0},
        ctrl={"mode": "realtime"},
    )
    assert wait_until(lambda: probe.count_publishers("thruster_command") >= 1, timeout=60.0)
    assert wait_until(lambda: probe.count_subscribers("vessel_state") >= 2, timeout=30.0)
    episode = probe.reset(wait_until).episode
    # the controller drives: thrust applied, no watchdog
    assert wait_until(lambda: len(probe.episode_states(episode)) >= 8, timeout=30.0)
    driven = probe.episode_states(episode)[-3:]
    assert all(not m.watchdog_active and np.any(np.abs(m.applied_force) > 0) for m in driven)
    procs["ctrl"].send_signal(signal.SIGKILL)
    procs["ctrl"].wait(timeout=10)
    killed_at = time.monotonic()
    assert wait_until(
        lambda: any(m.watchdog_active for m in probe.episode_states(episode)), timeout=5.0
    )
    latency = time.monotonic() - killed_at
    # within the timeout (1 s) plus one step (0.5 s) and delivery slack
    assert latency <= 1.0 + 0.5 + 0.5, latency
    n = len(probe.episode_states(episode))
    assert wait_until(lambda: len(probe.episode_states(episode)) >= n + 2, timeout=5.0)
    after = [m for m in probe.episode_states(episode) if m.watchdog_active]
    assert after and all(np.all(np.array(m.applied_force) == 0.0) for m in after)


def test_lockstep__controller_restarted_mid_episode__episode_continues(
    probe, steps, wait_until, ros_process, tmp_path
):  # noqa: ANN001
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({"step_cap": 60}))
    procs, ctrl_file = _start_stack(
        tmp_path, ros_process, sim={"scenario_file": str(scenario), "resend_period": 1.0}
    )
    assert wait_until(lambda: probe.count_publishers("thruster_command") >= 1, timeout=60.0)
    assert wait_until(lambda: probe.count_subscribers("vessel_state") >= 2, timeout=30.0)
    episode = probe.reset(wait_until).episode
    assert wait_until(lambda: len(probe.episode_states(episode)) >= 15, timeout=60.0)
    procs["ctrl"].send_signal(signal.SIGKILL)
    procs["ctrl"].wait(timeout=10)
    stalled_at = len(probe.episode_states(episode))
    time.sleep(1.5)
    log = open(tmp_path / "ctrl2.log", "w")  # noqa: SIM115
    ros_process(
        "-m",
        "asv_mpc_controller.controller_node",
        "--ros-args",
        "--params-file",
        ctrl_file,
        stdout=log,
        stderr=log,
    )
    assert wait_until(lambda: any(m.done for m in probe.episode_states(episode)), timeout=120.0), (
        tmp_path / "ctrl2.log"
    ).read_text()[-2000:]
    states = probe.episode_states(episode)
    unique = sorted({m.step for m in states})
    assert unique == list(range(61)), "every step reached exactly in order"
    assert states[-1].truncated and states[-1].step == 60
    assert len(states) > len(unique) or stalled_at < 61  # resends are duplicates of one step
