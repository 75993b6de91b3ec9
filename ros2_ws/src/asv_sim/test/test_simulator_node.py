"""Simulator node over real DDS (per-test Context and domain from the root conftest)."""

from __future__ import annotations

import math
import signal
import subprocess
import threading
import time

import numpy as np
import pytest
import yaml
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock

from asv_common.qos import reliable_qos
from asv_common.repeats import RepeatFilter
from asv_msgs.msg import ThrusterCommand, VesselState
from asv_msgs.srv import ResetEpisode
from asv_sim.simulator import derive_seed
from asv_sim.simulator_node import SimulatorNode

CRUISE_F, CRUISE_A = [0.0, 50.0, 50.0], [math.pi / 2, 0.0, 0.0]


class Peer(Node):
    """Test peer: records states (with receipt time; an exact repeat counted once, as every
    consumer does) and /clock, sends commands (answering each state if ``answer``), resets."""

    def __init__(self, ctx, answer: bool) -> None:
        super().__init__("peer", context=ctx)
        self.answer = answer
        self.force = CRUISE_F
        self.repeats = RepeatFilter()
        self.states: list[tuple[float, VesselState]] = []
        self.sent_at: list[float] = []
        self.clock: list[int] = []
        self.sent: list[tuple[int, int]] = []
        self.lock = threading.Lock()
        self.pub = self.create_publisher(ThrusterCommand, "thruster_command", reliable_qos(100))
        self.create_subscription(VesselState, "vessel_state", self._on_state, reliable_qos(100))
        best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
        self.create_subscription(Clock, "/clock", self._on_clock, best_effort)
        self.reset_client = self.create_client(ResetEpisode, "reset_episode")

    def _on_state(self, msg: VesselState) -> None:
        if self.repeats.is_repeat("state", msg.episode, msg.step, msg):
            return
        with self.lock:
            self.states.append((time.monotonic(), msg))
        if self.answer and not msg.done:
            self.send(msg.episode, msg.step, force=self.force)

    def _on_clock(self, msg: Clock) -> None:
        self.clock.append(msg.clock.sec * 10**9 + msg.clock.nanosec)

    def send(self, episode: int, step: int, force=CRUISE_F, azimuth=CRUISE_A) -> None:
        cmd = ThrusterCommand(episode=episode, step=step)
        cmd.force, cmd.azimuth = [float(f) for f in force], [float(a) for a in azimuth]
        self.sent.append((episode, step))
        self.sent_at.append(time.monotonic())
        self.pub.publish(cmd)

    def steps(self) -> list[int]:
        with self.lock:
            return [m.step for _, m in self.states]


def _scenario_file(tmp_path, **fields) -> str:
    path = tmp_path / "scenario.yaml"
    path.write_text(yaml.safe_dump(fields))
    return str(path)


def _start(ctx, spin, wait_until, answer, **params):
    sim = SimulatorNode(
        context=ctx, parameter_overrides=[Parameter(k, value=v) for k, v in params.items()]
    )
    peer = Peer(ctx, answer)
    spin(sim, peer)
    assert wait_until(
        lambda: (
            peer.pub.get_subscription_count() >= 1
            and sim._state_out.get_subscription_count() >= 1
            and peer.reset_client.service_is_ready()
        ),
        timeout=10.0,
    )
    return sim, peer


def _reset(peer, wait_until, attempts=1, **fields):
    """Call reset_episode. Across processes, Fast DDS waits only 100 ms for the client's
    response reader to match (ros2/rmw_fastrtps#390), so a response can be lost under load:
    cross-process callers retry."""
    request = ResetEpisode.Request(use_default_initial_state=True, seed=-1)
    for k, v in fields.items():
        setattr(request, k, v)
    for _ in range(attempts):
        future = peer.reset_client.call_async(request)
        if wait_until(future.done, timeout=10.0 / attempts):
            return future.result()
        peer.reset_client.remove_pending_request(future)
    raise AssertionError("no reset_episode response")


def test_lockstep__one_state_per_command_full_episode(ros_context, spin, wait_until, tmp_path):
    cap = 300
    sim, peer = _start(
        ros_context, spin, wait_until, True, scenario_file=_scenario_file(tmp_path, step_cap=cap)
    )
    t0 = time.monotonic()
    response = _reset(peer, wait_until)
    assert response.success and response.episode == 1 and response.initial_state.step == 0
    assert wait_until(lambda: peer.states and peer.states[-1][1].done, timeout=30.0)
    elapsed = time.monotonic() - t0
    msgs = [m for _, m in peer.states]
    assert [m.step for m in msgs] == list(range(cap + 1))  # no drop, no duplicate
    assert {m.episode for m in msgs} == {1}
    assert peer.sent == [(1, k) for k in range(cap)]  # exactly one command per state
    assert sim.stats["steps"] == cap and sum(sim.stats.values()) == cap  # nothing rejected
    last = msgs[-1]
    assert last.truncated and not last.terminated and last.stage_cost > 1e4
    assert [m.done for m in msgs].count(True) == 1
    assert all(np.allclose(m.applied_force, CRUISE_F) for m in msgs[1:])
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs]
    assert np.all(np.diff(stamps) == 500_000_000)  # simulated time, dt per step
    assert wait_until(lambda: len(peer.clock) == cap + 1, timeout=30.0)
    assert peer.clock == stamps
    print(f"lockstep: {cap} steps in {elapsed:.2f} s")
    # after done: commands are ignored; a reset starts episode 2 later in simulated time
    peer.send(1, cap)
    assert wait_until(lambda: sim.stats["ignored_after_done"] == 1, timeout=5.0)
    peer.answer = False
    response = _reset(peer, wait_until, seed=4)
    assert response.success and response.episode == 2 and sim.sim.seed == 4
    first = response.initial_state.header.stamp
    assert first.sec * 10**9 + first.nanosec == stamps[-1] + 500_000_000
    # nothing followed the done state: the next state the peer got is episode 2's first
    assert wait_until(lambda: len(peer.states) == cap + 2, timeout=10.0)
    assert [(m.episode, m.step) for _, m in peer.states[cap:]] == [(1, cap), (2, 0)]


def test_lockstep__bad_commands_rejected_and_do_not_step(ros_context, spin, wait_until):
    sim, peer = _start(ros_context, spin, wait_until, False)
    _reset(peer, wait_until)
    assert wait_until(lambda: peer.steps() == [0], timeout=5.0)
    cases = [
        ((1, 5), CRUISE_F, "future_step"),
        ((7, 0), CRUISE_F, "wrong_episode"),
        ((1, 0), [0.0, math.nan, 0.0], "non_finite"),
    ]
    for (episode, step), force, reason in cases:
        peer.send(episode, step, force=force)
        assert wait_until(lambda r=reason: sim.stats[r] == 1, timeout=5.0), reason
    peer.send(1, 0)
    assert wait_until(lambda: peer.steps() == [0, 1], timeout=5.0)
    peer.send(1, 0)  # the applied command again, unchanged: a repeat, counted, no step
    assert wait_until(lambda: sim.stats["command_repeats"] == 1, timeout=5.0)
    peer.send(1, 0, force=[0.0, 10.0, 10.0])  # stale: step 0 was already answered
    assert wait_until(lambda: sim.stats["stale_step"] == 1, timeout=5.0)
    # the callbacks that counted them would have stepped (and published) in the same call
    assert peer.steps() == [0, 1] and sim.stats["steps"] == 1 and sim.sim.state.step == 1
    state = peer.states[-1][1]
    assert not state.command_rejected and all(np.isfinite(state.eta)) and not state.done
    bad = _reset(peer, wait_until, use_default_initial_state=False, eta0=[0.0, math.inf, 0.0])
    assert not bad.success and "finite" in bad.message and sim.sim.episode == 1


def test_lockstep__state_reaches_a_late_subscription_and_is_resent_without_command(
    ros_context, spin, wait_until
):
    """The current state is published again, unchanged, to a subscription matched after it
    was published (at once, on the match), and after resend_period (2 s) without a command."""
    sim = SimulatorNode(context=ros_context)
    caller = Node("caller", context=ros_context)
    reset_client = caller.create_client(ResetEpisode, "reset_episode")
    spin(sim, caller)
    assert wait_until(reset_client.service_is_ready, timeout=10.0)
    future = reset_client.call_async(ResetEpisode.Request(use_default_initial_state=True))
    assert wait_until(future.done, timeout=10.0) and future.result().success
    assert sim._state_out.get_subscription_count() == 0  # published to nobody
    peer = Peer(ros_context, False)  # a controller whose subscription matches only now
    spin(peer)
    assert wait_until(lambda: peer.steps() == [0], timeout=10.0)
    assert sim.state_resends.get("matched", 0) >= 1, sim.state_resends
    assert peer.states[0][1] == future.result().initial_state  # the same message
    assert wait_until(lambda: sim.state_resends.get("no_command", 0) >= 1, timeout=10.0)
    assert wait_until(lambda: peer.repeats.repeats["state"] >= 1, timeout=5.0)
    assert peer.steps() == [0]  # repeats are one state for every consumer
    peer.send(1, 0)
    assert wait_until(lambda: peer.steps() == [0, 1], timeout=5.0)


def test_realtime__watchdog_zeroes_thrust_when_commands_stop(ros_context, spin, wait_until):
    sim, peer = _start(
        ros_context, spin, wait_until, False, mode="realtime", time_scale=2.0
    )  # period 0.25 s wall; watchdog 0.75 simulated s = 0.375 s wall
    force = [10.0, 100.0, 100.0]
    peer.force, peer.answer = force, True  # a command for every state
    _reset(peer, wait_until)
    assert wait_until(lambda: len(peer.sent) >= 5, timeout=10.0)
    peer.answer = False  # the commands stop
    assert wait_until(lambda: any(m.watchdog_active for _, m in peer.states), timeout=30.0), (
        "watchdog never tripped"
    )
    stopped = peer.sent_at[-1]  # the last command (one may have been in flight above)
    tripped = len(peer.states)
    assert wait_until(lambda: len(peer.states) >= tripped + 3, timeout=5.0)
    with peer.lock:
        states = list(peer.states)
    steps = [m.step for _, m in states]
    assert steps == list(range(len(steps)))  # the timer steps every period, consecutive
    assert len(steps) >= 8
    first_driven = next(t for t, m in states if np.allclose(m.applied_force, force))
    driven = [m for t, m in states if first_driven <= t <= stopped]
    assert len(driven) >= 3
    assert all(np.allclose(m.applied_force, force) and not m.watchdog_active for m in driven)
    first_trip = next(t for t, m in states if m.watchdog_active)
    assert 0.375 - 0.1 <= first_trip - stopped <= 0.375 + 0.6
    late = [m for t, m in states if t > stopped + 0.375 + 0.3]
    assert late and all(m.watchdog_active and not any(m.applied_force) for m in late)
    assert sim.stats["watchdog_steps"] >= len(late)
    period = np.diff([t for t, _ in states[1:]])
    assert np.median(period) == pytest.approx(0.25, abs=0.05)


def test_main__runs_as_module_and_stops_on_sigint(ros_process, ros_context, spin, wait_until):
    process = ros_process(
        "-m", "asv_sim.simulator_node", stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    peer = Peer(ros_context, False)
    spin(peer)
    assert wait_until(peer.reset_client.service_is_ready, timeout=20.0), "node did not start"
    assert wait_until(lambda: peer.pub.get_subscription_count() >= 1, timeout=5.0)
    response = _reset(peer, wait_until, attempts=3)
    assert response.success and response.initial_state.step == 0
    process.send_signal(signal.SIGINT)
    output, _ = process.communicate(timeout=10.0)
    assert process.returncode == 0, output
    assert "Traceback" not in output


def test_parameters__declared_from_config_and_validated(ros_context):
    sim = SimulatorNode(
        context=ros_context,
        parameter_overrides=[Parameter("auto_start", value=True), Parameter("seed", value=3)],
    )
    try:
        assert sim.sim.started and sim.sim.episode == 1 and sim.sim.state.step == 0
        assert sim.sim.seed == derive_seed(3, 1)
        assert sim.describe_parameter("mode").read_only
        ok = sim.set_parameters([Parameter("watchdog_timeout", value=2.0)])[0]
        assert ok.successful and sim.config.watchdog_timeout == 2.0
        for name, value in [("mode", "realtime"), ("seed", -1), ("watchdog_timeout", 0.0)]:
            result = sim.set_parameters([Parameter(name, value=value)])[0]
            assert not result.successful, name
        assert sim.config.mode == "lockstep" and sim.config.watchdog_timeout == 2.0
    finally:
        sim.destroy_node()
