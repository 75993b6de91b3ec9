"""The simulator and the MPC controller as separate OS processes (docs/architecture.md), with the
product's default settings: nothing here waits for the simulator's publisher to be matched
with the controller's subscription (the stack itself makes sure a late match loses nothing,
``asv_common.delivery``); the probe waits for its own subscriptions to be matched and, where it
checks every answer, for the controller's publishers to have matched it (their log line).

``load``: with ASV_LOAD_REPEATS each test runs under a CPU hog (tests/system/conftest.py,
docs/usage.md "Load tests"), the full episode also in the default suite."""

from __future__ import annotations

import re
import signal
import time

import numpy as np
import pytest
from rclpy.time import Time


def matched_at_least(topic: str, count: int) -> str:
    """A regex of the line ``asv_common.delivery`` logs when a publisher of ``topic`` has
    matched a subscription, with at least ``count`` matched then."""
    at_least = "|".join(str(n) for n in range(count, 10)) + r"|\d{2,}"
    return rf"{topic}: a subscription matched \((?:{at_least}) now\)"


@pytest.mark.hog_runs(2)  # the default suite: also twice with every core saturated
def test_full_episode_across_processes__docks_with_no_drop_or_duplicate(
    load, probe, steps, stack, wait_until
):
    stack.start("asv_simulator")
    stack.start("asv_mpc_controller")
    assert wait_until(probe.sees, timeout=60.0), stack.logs_text()
    # the probe observes every answer only once the controller's publishers matched it too
    # (the publisher's side can match seconds after the probe's side under load; it logs it,
    # asv_common.delivery): 3 of 20 runs under the hog missed the first answers without this.
    # The simulator's state is not waited for: its first state must reach the controller
    # whenever they match (the product's late-match handling is what this test exercises)
    stack.wait_log(
        "asv_mpc_controller",
        matched_at_least("thruster_command", 2),  # the simulator and the probe
        matched_at_least("policy_sensitivity", 1),  # the probe
    )
    # at once: the controller may still be building its MPC (its subscription not yet matched
    # with the simulator's publisher); the episode's first state must reach it anyway
    response = probe.reset(wait_until, seed=3)
    assert response.success
    episode = response.episode
    t0 = time.monotonic()
    assert wait_until(lambda: any(m.done for m in probe.episode_states(episode)), timeout=240.0), (
        stack.logs_text()
    )
    wall = time.monotonic() - t0
    # every answer taken in: the last sensitivity can come after the done state (another
    # topic; the command is published first), so both streams are waited for
    assert wait_until(
        lambda: all(
            len(steps(answers, episode)) == len(probe.episode_states(episode)) - 1
            for answers in probe.snapshot()[1:]
        ),
        timeout=10.0,
    ), [steps(m, episode)[:5] + [len(steps(m, episode))] for m in probe.snapshot()]
    states, commands, sens = probe.snapshot()
    k_states = steps(states, episode)
    final = [m for m in states if m.episode == episode][-1]
    assert final.done and final.terminated and not final.truncated, "did not dock"
    K = final.step
    assert K <= 600
    # every step exactly once, in order (exact repeats, the stack's resends, count as one)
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
    print(
        f"K={K} wall={wall:.1f}s ({wall / K * 1e3:.0f} ms/step across processes), "
        f"exact repeats received {probe.repeats}"
    )
    for p in stack.procs.values():
        assert p.poll() is None  # nothing crashed


TRIP = r"no command for ([0-9.]+) simulated s: zero thrust"  # the simulator's watchdog line


def test_realtime__controller_killed__watchdog_zeroes_thrust_and_flags_it(
    load, probe, stack, wait_until
):
    """The watchdog trips at the simulator's first step after watchdog_timeout without a
    command: zero thrust, flagged. Measured on the simulator's own steps (stamps, and the
    command age it logs), not on the wall clock of this process: with its CPU taken, the
    simulator's steps come late, and the trip with them."""
    timeout = 1.0
    stack.start("asv_simulator", mode="realtime", watchdog_timeout=timeout)
    ctrl = stack.start("asv_mpc_controller", mode="realtime")
    assert wait_until(probe.sees, timeout=60.0), stack.logs_text()
    episode = probe.reset(wait_until).episode

    def driven() -> bool:  # the controller drives: thrust applied, no watchdog, 3 in a row
        last = probe.episode_states(episode)[-3:]
        return len(last) == 3 and all(
            not m.watchdog_active and np.any(np.abs(m.applied_force) > 0) for m in last
        )

    assert wait_until(driven, timeout=60.0), stack.logs_text()
    driven_until = len(probe.episode_states(episode))
    trips_before = len(re.findall(TRIP, stack.log("asv_simulator", 10**6)))
    ctrl.send_signal(signal.SIGKILL)
    ctrl.wait(timeout=10)
    killed_at = time.monotonic()

    def first_trip() -> int | None:  # index of the first flagged state after the driven ones
        states = probe.episode_states(episode)
        flagged = [i for i in range(driven_until, len(states)) if states[i].watchdog_active]
        return flagged[0] if flagged else None

    assert wait_until(lambda: first_trip() is not None, timeout=10.0), stack.logs_text()
    latency = time.monotonic() - killed_at
    assert wait_until(
        lambda: len(re.findall(TRIP, stack.log("asv_simulator", 10**6))) > trips_before,
        timeout=10.0,
    ), stack.log("asv_simulator")
    age = float(re.findall(TRIP, stack.log("asv_simulator", 10**6))[trips_before])
    states = probe.episode_states(episode)
    i = first_trip()
    trip, before = states[i], states[i - 1]
    assert not before.watchdog_active and np.any(np.abs(before.applied_force) > 0)
    step_gap = (Time.from_msg(trip.header.stamp) - Time.from_msg(before.header.stamp)).nanoseconds
    # the step before the trip still had a fresh command (age <= timeout), this one not: the
    # trip is the first step after the timeout (0.25 s: the age is taken just before the stamp)
    assert timeout < age <= timeout + step_gap * 1e-9 + 0.25, (age, step_gap * 1e-9)
    n = len(states)
    assert wait_until(lambda: len(probe.episode_states(episode)) >= n + 2, timeout=10.0)
    after = probe.episode_states(episode)[i:]
    assert all(m.watchdog_active and np.all(np.array(m.applied_force) == 0.0) for m in after)
    print(f"watchdog: tripped at command age {age:.2f} s, {latency:.2f} s after the kill")


def test_lockstep__controller_restarted_mid_episode__episode_continues(
    load, probe, stack, make_scenario, wait_until
):
    scenario = make_scenario(step_cap=60)
    stack.start("asv_simulator", scenario_file=scenario)
    ctrl = stack.start("asv_mpc_controller", scenario_file=scenario)
    assert wait_until(probe.sees, timeout=60.0), stack.logs_text()
    episode = probe.reset(wait_until).episode
    assert wait_until(lambda: len(probe.episode_states(episode)) >= 15, timeout=60.0)
    repeats = probe.repeats.get("vessel_state", 0)
    ctrl.send_signal(signal.SIGKILL)
    ctrl.wait(timeout=10)
    # the simulator waits for the command of its current state and resends the state, unchanged,
    # every resend_period (2 s) meanwhile
    assert wait_until(lambda: probe.repeats.get("vessel_state", 0) > repeats, timeout=10.0)
    assert probe.episode_states(episode)[-1].step < 60
    stack.start("asv_mpc_controller", scenario_file=scenario)
    assert wait_until(lambda: any(m.done for m in probe.episode_states(episode)), timeout=120.0), (
        stack.logs_text()
    )
    states = probe.episode_states(episode)
    assert [m.step for m in states] == list(range(61)), "every step once, in order"
    assert states[-1].truncated and states[-1].step == 60
    assert "the simulator restarted" not in stack.log("asv_mpc_controller", 20000)
