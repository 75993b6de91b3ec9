"""Simulator node (docs/simulator.md): wiring of ``Simulator`` to topics, a service and a clock.

lockstep: steps exactly once when the command for the current (episode, step) arrives. A
command for another episode, a stale or future step, or with NaN/inf is rejected: counted,
logged, not applied, and nothing is published (the controller may resend for the same step;
the state never sees NaN). Simulated time is monotonic across episodes and goes on ``clock``
(relative: ``/clock`` in the root namespace, ``/worker_i/clock`` in a worker's).
The state waiting for its command is current (``asv_common.delivery``): it is published again,
unchanged, to a subscription matched after it was published (a controller whose subscription
this process matched late would otherwise never get the episode's first state) and after
``resend_period`` s without a valid command (e.g. a restarted controller). An exact repeat of
the last applied command (the controller answering such a repeat) is counted, not rejected.
realtime: a timer steps every dt / time_scale wall seconds with the latest command held
(zero-order hold); without a fresh command for ``watchdog_timeout`` simulated seconds it
applies zero thrust and sets ``watchdog_active``. A non-finite command replaces the held one,
so the core rejects it (zero thrust, ``command_rejected``). After done, commands are ignored
until the next reset.

A managed (lifecycle) node (``asv_common.lifecycle``): configure loads the vessel and the
scenario and creates the topics, the reset service and the timers; only an active simulator
steps: inactive, a command is ignored and a reset refused (both counted as
``ignored_inactive``), the realtime timer and the resends pause, and a state current when
it was deactivated is published again on activation. ``autostart`` (default true) configures
and activates it in the constructor; the mission runner and the launch file start it with
``autostart: false`` and drive it over ``asv_simulator/change_state``.
"""

from __future__ import annotations

import math
import time
from collections import Counter
from typing import Any

import numpy as np
from rclpy.parameter import Parameter
from rclpy.time import Time
from rosgraph_msgs.msg import Clock

from asv_common.delivery import CurrentPublisher
from asv_common.diagnostics import DiagnosticsPublisher, diagnostic_name
from asv_common.lifecycle import ManagedNode, declare_autostart
from asv_common.node_signals import spin_until_shutdown
from asv_common.qos import reliable_qos
from asv_common.repeats import same_message
from asv_common.ros_params import ConfigParameters, reject_unknown_overrides
from asv_model.scenario import load_scenario_config
from asv_model.vessel import load_vessel
from asv_msgs.msg import ThrusterCommand, VesselState
from asv_msgs.srv import ResetEpisode
from asv_sim.sim_config import SimulatorConfig
from asv_sim.simulator import SimState, Simulator, StepResult
from asv_sim.standard_topics import SimulatorStandardTopics, simulator_diagnostic


class SimulatorNode(ManagedNode):
    """The freight-mission simulator as a ROS node; ``stats`` counts steps and rejections.
    ``sim`` (the ``Simulator``) is None while the node is unconfigured."""

    def __init__(
        self,
        node_name: str = "asv_simulator",
        *,
        context: Any = None,
        parameter_overrides: list[Parameter] | None = None,
        autostart: bool | None = None,
        **node_kwargs: Any,
    ) -> None:
        super().__init__(
            node_name, context=context, parameter_overrides=parameter_overrides, **node_kwargs
        )
        self.sim: Simulator | None = None  # before the parameters: their callback uses it
        self._params = ConfigParameters(self, SimulatorConfig, on_change=self._on_config)
        autostart = declare_autostart(self, autostart)
        reject_unknown_overrides(self)
        self.stats: Counter[str] = Counter()
        self._last_log: dict[str, float] = {}
        self._state_out: CurrentPublisher | None = None
        self._clock_pub: Any = None
        self._standard: SimulatorStandardTopics | None = None
        self._reported: dict[str, int] = {}
        self._watchdog_active = False
        self._last_progress = time.monotonic()
        cfg = self.config
        if cfg.diagnostics_period > 0.0:  # in every state: an unconfigured node reports too
            DiagnosticsPublisher(self, cfg.diagnostics_period, self.diagnostics)
        self._start(autostart)

    # --- lifecycle ------------------------------------------------------------------------
    def _configure(self) -> None:
        cfg = self.config
        scenario = load_scenario_config(cfg.scenario_file or None)
        self.sim = Simulator(load_vessel(cfg.vessel_file or None), scenario, cfg)
        self._dt_ns = int(round(self.sim.dt * 1e9))
        self._episode_offset_ns = 0
        self._last_stamp_ns: int | None = None
        self._held: tuple[np.ndarray, np.ndarray] | None = None
        self._held_time = 0.0
        self._last_accepted_step = -1
        self._watchdog_active = False
        self._applied_command: Any = None  # lockstep: the last command that stepped
        qos = reliable_qos(cfg.qos_depth)
        self._state_out = CurrentPublisher(self, VesselState, cfg.state_topic, qos)
        if cfg.mode == "lockstep" and cfg.publish_clock:
            self._clock_pub = self.create_publisher(Clock, cfg.clock_topic, 10)
        self.create_subscription(ThrusterCommand, cfg.command_topic, self._on_command, qos)
        self.create_service(ResetEpisode, cfg.reset_service, self._on_reset)
        if cfg.mode == "realtime":
            self.create_timer(self.sim.dt / cfg.time_scale, self._on_timer)
        if cfg.mode == "lockstep":
            self.create_timer(0.25, self._resend_if_stalled)
        if cfg.standard_topics:
            self._standard = SimulatorStandardTopics(
                self,
                self.sim.scenario,
                self.sim.vessel,
                cfg.travelled_path_every,
                1 if cfg.mode == "realtime" else cfg.view_every,
                tf=cfg.publish_tf,
            )
        self.get_logger().info(f"configured: scenario {scenario.name!r}, dt {self.sim.dt:g} s")

    def _activate(self) -> None:
        cfg, sim, out = self.config, self.sim, self._state_out
        assert sim is not None and out is not None
        self._last_progress = time.monotonic()
        self.get_logger().info(
            f"simulator ready ({cfg.mode}, dt {sim.dt:g} s, scenario "
            f"{sim.scenario.config.name!r}): publishing {out.publisher.topic_name}, "
            f"episodes start on {self.resolve_service_name(cfg.reset_service)}"
        )
        if cfg.auto_start and not sim.started:
            self.start_episode()
        elif out.current is not None:  # the episode paused by a deactivate goes on
            out.resend("activated")

    def _deactivate(self) -> None:
        self.get_logger().info("deactivated: not stepping (commands ignored, resets refused)")

    def _release(self) -> None:
        self.sim, self._state_out, self._clock_pub, self._standard = None, None, None, None

    @property
    def config(self) -> SimulatorConfig:
        return self._params.config

    def _on_config(self, config: SimulatorConfig) -> None:
        if self.sim is not None:
            self.sim.config = config  # only non-read-only fields (seed, watchdog) can change

    # --- episodes -------------------------------------------------------------------------
    def start_episode(
        self, seed: int | None = None, eta0: Any = None, nu0: Any = None
    ) -> VesselState:
        """Reset the simulator and publish the initial state (raises ValueError on bad input)."""
        state = self.sim.reset(seed=seed, eta0=eta0, nu0=nu0)
        if self._last_stamp_ns is not None:
            self._episode_offset_ns = self._last_stamp_ns + self._dt_ns
        self._held = (np.zeros(self.sim.vessel.n_thrusters), np.array(self.sim.initial_alpha))
        self._held_time = time.monotonic()
        self._last_accepted_step = -1
        self._watchdog_active = False
        self._applied_command = None
        msg = self._state_msg(state)
        self._publish(msg)
        self.get_logger().info(f"episode {state.episode} started (seed {self.sim.seed})")
        return msg

    def _on_reset(self, request: Any, response: Any) -> Any:
        if not self.active:
            self.stats["ignored_inactive"] += 1
            response.success, response.episode = False, self.sim.episode
            response.message = (
                f"{self.get_fully_qualified_name()} is {self.lifecycle_state}: no episode "
                "starts until it is activated"
            )
            return response
        seed = None if request.seed < 0 else int(request.seed)
        eta0 = nu0 = None
        if not request.use_default_initial_state:
            eta0, nu0 = list(request.eta0), list(request.nu0)
        try:
            response.initial_state = self.start_episode(seed=seed, eta0=eta0, nu0=nu0)
        except ValueError as exc:
            response.success, response.message = False, str(exc)
            response.episode = self.sim.episode
            return response
        response.success = True
        response.episode = self.sim.episode
        response.message = f"episode {self.sim.episode} (seed {self.sim.seed})"
        return response

    # --- commands -------------------------------------------------------------------------
    def _reject(self, reason: str, detail: str) -> None:
        """Count a rejected command; log it (at most once a second per reason)."""
        self.stats[reason] += 1
        now = time.monotonic()
        if now - self._last_log.get(reason, -math.inf) >= 1.0:
            self._last_log[reason] = now
            self.get_logger().warning(f"command {reason}: {detail} (count {self.stats[reason]})")

    def _check(self, msg: Any) -> bool:
        """Checks common to both modes: an episode is running and the command belongs to it."""
        if not self.sim.started or self.sim.done:
            self.stats["ignored_no_episode" if not self.sim.started else "ignored_after_done"] += 1
            return False
        if msg.episode != self.sim.episode:
            self._reject("wrong_episode", f"episode {msg.episode}, current {self.sim.episode}")
            return False
        k = self.sim.state.step
        if msg.step > k:
            self._reject("future_step", f"step {msg.step}, current {k}")
            return False
        return True

    def _on_command(self, msg: Any) -> None:
        if not self.active:
            self.stats["ignored_inactive"] += 1
            return
        if not self._check(msg):
            return
        force, alpha = np.array(msg.force, dtype=float), np.array(msg.azimuth, dtype=float)
        finite = bool(np.all(np.isfinite(force)) and np.all(np.isfinite(alpha)))
        k = self.sim.state.step
        if self.config.mode == "lockstep":
            if msg.step != k:
                if self._applied_command is not None and same_message(msg, self._applied_command):
                    self.stats["command_repeats"] += 1  # the controller answered a repeat
                else:
                    self._reject("stale_step", f"step {msg.step}, current {k}")
            elif not finite:
                self._reject("non_finite", f"step {k}: force {force}, azimuth {alpha}")
            else:
                self._applied_command = msg
                self._advance(self.sim.step(force, alpha))
            return
        if msg.step < self._last_accepted_step:
            self._reject("stale_step", f"step {msg.step} after step {self._last_accepted_step}")
            return
        if not finite:
            self._reject("non_finite", f"step {msg.step}: held as a rejected command")
        self._last_accepted_step = msg.step
        self._held = (force, alpha)
        self._held_time = time.monotonic()

    def _on_timer(self) -> None:
        if not self.active or not self.sim.started or self.sim.done or self._held is None:
            return
        age = (time.monotonic() - self._held_time) * self.config.time_scale
        watchdog = age > self.config.watchdog_timeout
        if watchdog and not self._watchdog_active:
            self.get_logger().warning(f"no command for {age:.2f} simulated s: zero thrust")
        self._watchdog_active = watchdog
        if watchdog:
            self.stats["watchdog_steps"] += 1
            zero = np.zeros(self.sim.vessel.n_thrusters)
            self._advance(self.sim.step(zero, self.sim.applied_alpha), watchdog=True)
        else:
            self._advance(self.sim.step(*self._held))

    def _advance(self, result: StepResult, watchdog: bool = False) -> None:
        self.stats["steps"] += 1
        if result.rejected or result.clipped:
            self.stats["rejected_applied_zero" if result.rejected else "clipped"] += 1
        self._publish(self._state_msg(result.state, result, watchdog))
        if result.done:
            outcome = "docked" if result.terminated else "truncated (failed)"
            self.get_logger().info(
                f"episode {result.state.episode} {outcome} at step {result.state.step}, "
                f"speed {result.info['speed']:.3f} m/s"
            )

    # --- output ---------------------------------------------------------------------------
    def _stamp(self, state: SimState) -> Time:
        if self.config.mode == "realtime":
            return self.get_clock().now()
        ns = self._episode_offset_ns + state.step * self._dt_ns
        self._last_stamp_ns = ns
        return Time(nanoseconds=ns)

    def _state_msg(
        self, state: SimState, result: StepResult | None = None, watchdog: bool = False
    ) -> VesselState:
        msg = VesselState()
        msg.header.stamp = self._stamp(state).to_msg()
        msg.header.frame_id = self.config.frame_id
        msg.episode, msg.step = state.episode, state.step
        msg.eta, msg.nu = state.eta.tolist(), state.nu.tolist()
        msg.mode = int(state.mode)
        msg.clearance = float(np.min(self.sim.scenario.clearance_ratios(state.s)))
        msg.in_safe_region = self.sim.scenario.in_safe_region(state.s)
        msg.watchdog_active = watchdog
        if result is None:
            msg.applied_force = [0.0] * 3
            msg.applied_azimuth = self.sim.initial_alpha.tolist()
            return msg
        msg.stage_cost = float(result.stage_cost)
        msg.done, msg.terminated, msg.truncated = result.done, result.terminated, result.truncated
        msg.command_rejected, msg.command_clipped = result.rejected, result.clipped
        msg.applied_force = result.applied_force.tolist()
        msg.applied_azimuth = result.applied_alpha.tolist()
        return msg

    def _publish(self, msg: VesselState) -> None:
        if self._clock_pub is not None:
            self._clock_pub.publish(Clock(clock=msg.header.stamp))
        # lockstep: the state stays current (resent unchanged) until its command arrives
        self._state_out.publish(msg, current=self.config.mode == "lockstep" and not msg.done)
        self._last_progress = time.monotonic()
        if self._standard is not None:
            self._standard.on_state(msg)

    def diagnostics(self) -> list[Any]:
        """This node's DiagnosticStatus (``asv_sim.standard_topics.simulator_diagnostic``;
        not active: ``ManagedNode.lifecycle_diagnostic``)."""
        if not self.active or self.sim is None:
            name = diagnostic_name(self, "simulator")
            return [self.lifecycle_diagnostic(name, self.stats["ignored_inactive"])]
        counts = {**self.stats, **{f"state_resends_{k}": n for k, n in self.state_resends.items()}}
        started = self.sim.started
        status = simulator_diagnostic(
            diagnostic_name(self, "simulator"),
            self.get_namespace(),
            self.config.mode,
            self.sim.episode,
            self.sim.state.step if started else 0,
            bool(self.sim.done) if started else False,
            self._watchdog_active,
            counts,
            self._reported,
        )
        self._reported = counts
        return [status]

    def _resend_if_stalled(self) -> None:
        """Lockstep: no valid command for resend_period s -> publish the current state again,
        unchanged (a controller that answered it answers the repeat with the same command)."""
        period = self.config.resend_period
        if not self.active or period <= 0.0 or time.monotonic() - self._last_progress < period:
            return
        msg = self._state_out.current
        if msg is not None and self._state_out.resend("no_command"):
            self._last_progress = time.monotonic()
            self.get_logger().warning(
                f"no valid command for step {msg.step} within {period:.1f} s: state resent",
                throttle_duration_sec=5.0,
            )

    @property
    def state_resends(self) -> dict[str, int]:
        """Repeats of the current state by reason: "matched" (a late subscription),
        "no_command" (resend_period passed), "activated" (a paused episode goes on)."""
        return {} if self._state_out is None else dict(self._state_out.resends)

    def stats_line(self) -> str:
        """Steps, resends and rejected commands, for the log."""
        counts = {**self.stats, **{f"state_resends_{k}": n for k, n in self.state_resends.items()}}
        return ", ".join(f"{k} {n}" for k, n in sorted(counts.items())) or "nothing"


def main(args: list[str] | None = None) -> None:
    spin_until_shutdown(
        SimulatorNode,
        "asv_simulator",
        args=args,
        stopped_line=lambda node: f"simulator stopped: {node.stats_line()}",
    )


__all__ = ["SimulatorNode", "main"]

if __name__ == "__main__":
    main()
