"""MPC controller node (docs/mpc.md): state in; thruster command and policy sensitivity out.

theta lives in the ROS parameters theta_l, theta_eta, theta_nu, theta_a, theta_kappa, theta_d,
theta_g (double arrays), validated in the on-set callback (length, finiteness, bounds; rclpy
itself rejects a wrong type): a bad update is rejected with a reason and the old theta stays;
an accepted update (set_parameters_atomically sets several at once) is applied at the next
solve and its version appears in the PolicySensitivity message. A state with NaN/inf, from an
old episode or with a step not after the last answered one is refused, counted and logged.

Lockstep: the answer (sensitivity, command) to the newest state is current
(``asv_common.delivery``): published again, unchanged, to a subscription matched after it was
published, and when the state it answers arrives again unchanged (the simulator resends a
state whose command it did not get): the repeat is answered with the same messages, not
solved again and not refused.

A managed (lifecycle) node (``asv_common.lifecycle``): configure loads the vessel, the
scenario and the MPC options, checks theta and builds the MPC (its compiled C code), and
creates the topics; only an active controller answers states (inactive: a state is ignored,
counted as ``ignored_inactive``). Deactivate stops answering and zeroes thrust: it ends the
current answer (no resend of it), and in realtime mode, where the simulator holds the last
command, publishes a zero-thrust command (source ZERO_THRUST, the applied azimuths) for the
last state it answered. (In lockstep every state received has been answered when the
transition runs, and the simulator applies nothing without a new command.) ``autostart``
(default true) configures and activates it in the constructor; the mission runner and the
launch file start it with ``autostart: false`` and drive it over
``asv_mpc_controller/change_state``.
"""

from __future__ import annotations

from collections import Counter
from typing import Any

import numpy as np
from rcl_interfaces.msg import ParameterDescriptor, SetParametersResult
from rclpy.parameter import Parameter

from asv_common import names
from asv_common.config_io import ConfigError
from asv_common.delivery import CurrentPublisher
from asv_common.diagnostics import DiagnosticsPublisher, diagnostic_name
from asv_common.lifecycle import ManagedNode, declare_autostart
from asv_common.node_signals import spin_until_shutdown
from asv_common.qos import reliable_qos
from asv_common.repeats import same_message
from asv_common.ros_params import (
    ConfigParameters,
    reject_unknown_overrides,
)
from asv_model.scenario import Scenario, load_scenario_config
from asv_model.vessel import load_vessel
from asv_mpc_controller.controller_config import ControllerConfig
from asv_mpc_controller.mpc_config import load_mpc_config
from asv_mpc_controller.policy import CommandSource, MpcPolicy, PolicyOutput, SolveStatus
from asv_mpc_controller.standard_topics import ControllerStandardTopics, controller_diagnostic
from asv_mpc_controller.theta import THETA, coordinates_for_vessel
from asv_mpc_controller.theta_parameters import declare_theta_parameters, theta_from_node
from asv_msgs.msg import PolicySensitivity, ThrusterCommand, VesselState


class MpcControllerNode(ManagedNode):
    """The MPC policy as a ROS node; ``policy`` (the ``MpcPolicy``) is None while the node
    is unconfigured."""

    def __init__(
        self,
        node_name: str = "asv_mpc_controller",
        *,
        context: Any = None,
        parameter_overrides: list[Parameter] | None = None,
        autostart: bool | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(
            node_name, context=context, parameter_overrides=parameter_overrides, **kwargs
        )
        self.policy: MpcPolicy | None = None  # before the parameters: their callbacks use it
        self._params = ConfigParameters(self, ControllerConfig, on_change=self._on_config)
        self._declare_theta()
        self._declare_theta_scale()
        autostart = declare_autostart(self, autostart)
        reject_unknown_overrides(self)
        self.add_post_set_parameters_callback(self._on_inject_failures)
        self.stats: Counter[str] = Counter()
        self._cmd_out: CurrentPublisher | None = None
        self._sens_out: CurrentPublisher | None = None
        self._standard: ControllerStandardTopics | None = None
        self._state_sub: Any = None
        self._reset_episodes()
        self._last_out: PolicyOutput | None = None
        self._sources: Counter[str] = Counter()  # commands by source (diagnostics)
        self._reported: dict[str, int] = {}
        cfg = self.config
        if cfg.diagnostics_period > 0.0:  # in every state: an unconfigured node reports too
            DiagnosticsPublisher(self, cfg.diagnostics_period, self.diagnostics)
        self._start(autostart)

    def _reset_episodes(self) -> None:
        self._episode: int | None = None
        self._last_step = -1
        self._last_state: VesselState | None = None  # the newest state answered
        self._answered: VesselState | None = None  # lockstep: the state the current answer is for

    # --- lifecycle ------------------------------------------------------------------------
    def _configure(self) -> None:
        cfg = self.config
        try:
            theta = self._theta_from_parameters({})
        except ValueError as exc:  # a params file's theta: wrong length, NaN, out of bounds
            raise ConfigError(f"theta: {exc}") from None
        vessel = load_vessel(cfg.vessel_file or None)
        scenario = Scenario(load_scenario_config(cfg.scenario_file or None), vessel.radius)
        mpc = load_mpc_config(cfg.mpc_file or None)
        self.policy = MpcPolicy(
            vessel,
            scenario,
            mpc,
            exploration=cfg.exploration,
            theta=theta,
            compute_sensitivity=cfg.compute_sensitivity,
        )
        self.policy.inject_failures(cfg.inject_failures)
        self._reset_episodes()
        depth = 1 if cfg.mode == "realtime" else cfg.qos_depth
        qos = reliable_qos(cfg.qos_depth)
        self._cmd_out = CurrentPublisher(self, ThrusterCommand, cfg.command_topic, qos)
        self._sens_out = CurrentPublisher(self, PolicySensitivity, cfg.sensitivity_topic, qos)
        self._state_sub = self.create_subscription(
            VesselState, cfg.state_topic, self._on_state, reliable_qos(depth)
        )
        every = 1 if cfg.mode == "realtime" else cfg.view_every
        self._standard = (
            ControllerStandardTopics(self, scenario, every) if cfg.standard_topics else None
        )
        if self._standard is not None:
            self._standard.on_theta(theta)
        self.get_logger().info(
            f"configured: MPC built ({mpc.action_coordinates} inputs, N={mpc.horizon})"
        )

    def _activate(self) -> None:
        policy = self.policy
        assert policy is not None
        self.get_logger().info(
            f"MPC ready ({self.config.mode}): {policy.config.action_coordinates} inputs, "
            f"N={policy.config.horizon}; answering {self._state_sub.topic_name}"
        )

    def _deactivate(self) -> None:
        """Stop answering; zero thrust (see the module docstring)."""
        self._clear_answer()
        last = self._last_state
        zeroed = self.config.mode == "realtime" and last is not None and not last.done
        if zeroed:
            cmd = ThrusterCommand()
            cmd.header.stamp = last.header.stamp
            cmd.header.frame_id = "body"
            cmd.episode, cmd.step = last.episode, last.step
            cmd.force = [0.0] * len(last.applied_force)
            cmd.azimuth = [float(a) for a in last.applied_azimuth]
            cmd.source = int(CommandSource.ZERO_THRUST)
            self._cmd_out.publish(cmd, current=False)
            self.stats["zero_thrust_on_deactivate"] += 1
        self.get_logger().info(
            "deactivated: not answering states"
            + (f"; zero thrust sent for step {last.step}" if zeroed and last else "")
        )

    def _release(self) -> None:
        self.policy, self._cmd_out, self._sens_out, self._standard = None, None, None, None
        self._state_sub = None

    @property
    def config(self) -> ControllerConfig:
        return self._params.config

    def _on_config(self, config: ControllerConfig) -> None:
        if self.policy is not None:
            self.policy.exploration.config = config.exploration

    def _on_inject_failures(self, parameters: list[Parameter]) -> None:
        """Arm the drill only when inject_failures itself is set (the config is rebuilt on
        every accepted set, e.g. the learner's exploration settings: that must not re-arm)."""
        for p in parameters:
            if p.name == "inject_failures" and self.policy is not None:
                self.policy.inject_failures(p.value)

    # --- theta parameters --------------------------------------------------------------------
    def _declare_theta(self) -> None:
        declare_theta_parameters(self, "MPC parameter")
        self.add_on_set_parameters_callback(self._validate_theta)
        self.add_post_set_parameters_callback(self._apply_theta)

    def _declare_theta_scale(self) -> None:
        """The read-only ``theta_scale``: theta's normalised-coordinate scale for this vessel
        (theta_a is a force: a fraction of its thrust), which the learner steps in. Derived
        from ``vessel_file`` (read-only itself); not declared if the vessel does not load
        (configure then fails with the vessel's error)."""
        name = names.THETA_SCALE_PARAMETER
        if name in getattr(self, "_parameter_overrides", {}):
            raise ConfigError(f"{name}: derived from the vessel (vessel_file), not settable")
        try:
            scale = coordinates_for_vessel(load_vessel(self.config.vessel_file or None)).scale
        except (ConfigError, OSError, ValueError):
            return
        desc = ParameterDescriptor(
            name=name,
            type=Parameter.Type.DOUBLE_ARRAY.value,
            read_only=True,
            description=(
                "theta's normalised-coordinate scale for this vessel (order of theta; theta_a: "
                "a fraction of its largest f_max, its yaw entry times the largest lever arm); "
                "read by the learner"
            ),
        )
        self.declare_parameter(name, [float(v) for v in scale], desc, ignore_override=True)

    def _theta_from_parameters(self, proposed: dict[str, Any]) -> np.ndarray:
        """theta from the proposed parts, the held ones for the rest (ValueError if invalid)."""
        return theta_from_node(self, proposed)

    def _validate_theta(self, parameters: list[Parameter]) -> SetParametersResult:
        proposed = {p.name: p.value for p in parameters if p.name in THETA.slices()}
        if not proposed:
            return SetParametersResult(successful=True)
        try:
            self._theta_from_parameters(proposed)
        except (ValueError, TypeError) as exc:
            self.stats["theta_rejected"] += 1
            self.get_logger().warning(f"theta update rejected: {exc}")
            return SetParametersResult(successful=False, reason=str(exc))
        return SetParametersResult(successful=True)

    def _apply_theta(self, parameters: list[Parameter]) -> None:
        if self.policy is not None and any(p.name in THETA.slices() for p in parameters):
            self.policy.set_theta(self._theta_from_parameters({}))
            self.stats["theta_accepted"] += 1

    # --- states ----------------------------------------------------------------------------
    def _refuse(self, reason: str, msg: VesselState) -> None:
        self.stats[f"refused_{reason}"] += 1
        self.get_logger().warning(
            f"state refused ({reason}): episode {msg.episode} step {msg.step}",
            throttle_duration_sec=1.0,
        )

    def _on_state(self, msg: VesselState) -> None:
        if not self.active:
            self.stats["ignored_inactive"] += 1
            return
        if self._answered is not None and same_message(msg, self._answered):
            # the state answered last, again: its answer is the same (sent again, unchanged)
            self.stats["repeats_answered"] += 1
            self._sens_out.resend("repeated_state")
            self._cmd_out.resend("repeated_state")
            return
        state = np.concatenate([np.asarray(msg.eta, dtype=float), np.asarray(msg.nu, dtype=float)])
        if not np.all(np.isfinite(state)):
            self._refuse("non_finite", msg)
            return
        # The initial state of an episode id that is not after the current one, or another
        # initial state of the current one (not a repeat, see above): a restarted simulator
        # numbers its episodes from 1 again. It starts a new episode.
        restarted = (
            msg.step == 0
            and self._episode is not None
            and (msg.episode < self._episode or msg.episode == self._episode)
        )
        if restarted:
            self.stats["episode_id_restarts"] += 1
            self.get_logger().warning(
                f"episode {msg.episode} starts after episode {self._episode} step "
                f"{self._last_step}: the simulator restarted; answering the new episode"
            )
        elif self._episode is not None and msg.episode < self._episode:
            self._refuse("old_episode", msg)
            return
        elif msg.episode == self._episode and msg.step <= self._last_step:
            self._refuse("stale_step", msg)
            return
        if msg.episode != self._episode or restarted:
            self.policy.reset_episode(seed=self._exploration_seed(msg))
            self._episode = msg.episode
        self._last_step = msg.step
        self._last_state = msg
        self._clear_answer()
        if msg.done:
            return
        out = self.policy.act(state)
        self.stats["answered"] += 1
        if out.status != SolveStatus.SUCCESS:
            self.stats["solver_failures"] += 1
            self.get_logger().warning(
                f"solver failure at episode {msg.episode} step {msg.step}: {out.solver_message}"
                f" -> command source {out.source.name}",
                throttle_duration_sec=1.0,
            )
        self._publish(msg, out)

    def _exploration_seed(self, msg: VesselState) -> int:
        """The episode's noise seed: derived from (exploration.seed, episode id), reproducible
        across restarts of the controller; or exploration.seed as given (``derive_seed``
        false: the learner sets it per episode spec, so the noise does not depend on the id
        this worker's simulator gives the episode)."""
        cfg = self.config.exploration
        if not cfg.derive_seed:
            return int(cfg.seed)
        return int(np.random.SeedSequence([cfg.seed, msg.episode]).generate_state(1)[0])

    def _publish(self, state: VesselState, out: PolicyOutput) -> None:
        stamp = state.header.stamp
        cmd = ThrusterCommand()
        cmd.header.stamp = stamp
        cmd.header.frame_id = "body"
        cmd.episode, cmd.step = state.episode, state.step
        cmd.force = [float(v) for v in out.force]
        cmd.azimuth = [float(v) for v in out.alpha]
        cmd.source = int(out.source)
        # the command first: the simulator steps while the sensitivity is built and sent (the
        # learner joins the two streams in any order, the recorder keeps a grace period)
        current = self.config.mode == "lockstep"
        self._cmd_out.publish(cmd, current=current)
        sens = PolicySensitivity()
        sens.header.stamp = stamp
        sens.episode, sens.step = state.episode, state.step
        sens.action_coordinates = self.policy.config.action_coordinates
        sens.policy_action = [float(v) for v in out.policy_action]
        sens.applied_action = [float(v) for v in out.applied_action]
        rows, cols = out.sensitivity.shape
        sens.rows, sens.cols = rows, cols
        sens.policy_sensitivity = [float(v) for v in out.sensitivity.ravel()]
        sens.sensitivity_valid = bool(out.sensitivity_valid)
        sens.theta = [float(v) for v in out.theta]
        sens.theta_version = int(out.theta_version)
        sens.solver_status = int(out.status)
        sens.solver_message = out.solver_message
        sens.iterations = int(out.iterations)
        sens.solve_time = float(out.solve_time)
        sens.sensitivity_time = float(out.sensitivity_time)
        sens.command_source = int(out.source)
        self._sens_out.publish(sens, current=current)
        if current:
            self._answered = state
        self._last_out = out
        self._sources[out.source.name.lower()] += 1
        if self._standard is not None and self._standard.wants(state.step):
            ok = out.status == SolveStatus.SUCCESS and out.solution is not None
            predicted = self.policy.solver.predicted_states(out.solution) if ok else None
            self._standard.on_answer(stamp, predicted)
            self._standard.on_theta(out.theta)

    def diagnostics(self) -> list[Any]:
        """This node's DiagnosticStatus (``standard_topics.controller_diagnostic``; not
        active: ``ManagedNode.lifecycle_diagnostic``)."""
        if not self.active or self.policy is None:
            name = diagnostic_name(self, "mpc")
            return [self.lifecycle_diagnostic(name, self.stats["ignored_inactive"])]
        counts = {
            **self.stats,
            **{f"commands_{k}": n for k, n in self._sources.items()},
        }
        status = controller_diagnostic(
            diagnostic_name(self, "mpc"),
            self.get_namespace(),
            self._last_out,
            counts,
            self._reported,
        )
        self._reported = counts
        return [status]

    def _clear_answer(self) -> None:
        """No answer is current any more (a newer state arrived)."""
        self._answered = None
        if self._sens_out is not None and self._cmd_out is not None:
            self._sens_out.clear()
            self._cmd_out.clear()


def main(args: list[str] | None = None) -> None:
    spin_until_shutdown(MpcControllerNode, "asv_mpc_controller", args=args)


if __name__ == "__main__":
    main()
