"""Learner node settings: the single source of the learner node's ROS parameters and defaults.

The learning fields mirror the core :class:`asv_learner.config.LearnerConfig` and take their
defaults from it (one source); only ROS-friendly encodings differ (``0`` = "no limit" for
``trust_region`` and ``max_relative_change``, which the core spells ``None``; ``averaging`` by
name). Two node defaults deliberately differ from the core's paper defaults, see
``max_relative_change`` below. theta's projection box is always the controller's
(``asv_mpc_controller.theta.THETA_LOWER/THETA_UPPER``), so it is not a parameter here.
Field ``metadata`` becomes the ROS parameter descriptor (``asv_sim.ros_params``); the
``__post_init__`` checks (which build the core config) are what the set-parameters callback runs.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from asv_learner.config import ConfigError as CoreConfigError
from asv_learner.config import LearnerConfig
from asv_mpc_controller.theta import THETA_LOWER, THETA_UPPER
from asv_sim.config_io import ConfigError, from_mapping, read_yaml_mapping, require
from asv_sim.config_io import parameter_meta as _meta

_CORE = LearnerConfig()
NODE_NAME = "asv_learner"


@dataclass(frozen=True)
class LearnerNodeConfig:
    """What the learner node learns with (Algorithm 1) and how it drives the other nodes."""

    # --- learning (mirrors LearnerConfig; see its comments) ------------------------------------
    learning_rate: float = field(
        default=_CORE.learning_rate, metadata=_meta("alpha of eq. new_theta (step size)")
    )
    episodes_per_update: int = field(
        default=_CORE.episodes_per_update,
        metadata=_meta("m, episodes per update (paper: 10)", range=(1, 100000)),
    )
    updates: int = field(
        default=_CORE.updates, metadata=_meta("number of updates (paper: 13)", range=(1, 100000))
    )
    gamma: float = field(default=_CORE.gamma, metadata=_meta("discount of J and of LSTD"))
    ridge: float = field(default=_CORE.ridge, metadata=_meta("ridge of the mean-form LSTD"))
    averaging: Literal["pooled", "per_episode"] = field(
        default=_CORE.averaging.value,  # type: ignore[assignment]
        metadata=_meta("E_m: pooled LSTD sums (default) or the paper's per-episode average"),
    )
    trust_region: float = field(
        default=_CORE.trust_region or 0.0,
        metadata=_meta("cap on ||delta theta||_2 per update; 0 = none (paper)"),
    )
    # Node default 0.1 (core/paper: none): measured at theta_0 the gradient spans 1e-3..1e4 over
    # theta's entries (theta_g dominates), so a plain alpha step would throw theta_g onto its
    # bound in one update; the per-entry cap keeps every update within 10 % (absolute 0.1 for
    # entries below relative_change_floor). 0 restores the paper's uncapped step.
    max_relative_change: float = field(
        default=0.1,
        metadata=_meta("cap on |delta theta_i| / max(|theta_i|, floor) per update; 0 = none"),
    )
    relative_change_floor: float = field(
        default=_CORE.relative_change_floor, metadata=_meta("floor of the relative cap")
    )
    exploration_std_fraction: float = field(
        default=_CORE.exploration_std_fraction,
        metadata=_meta("exploration std as a fraction of each input's range"),
    )
    exploration_decay: float = field(
        default=_CORE.exploration_decay,
        metadata=_meta("std times exploration_decay**(update index - 1), in (0, 1]"),
    )
    bootstrap_truncated: bool = field(
        default=_CORE.bootstrap_truncated,
        metadata=_meta("truncated episode's last transition: bootstrap (true) or terminal"),
    )
    allow_mixed_theta_versions: bool = field(
        default=_CORE.allow_mixed_theta_versions,
        metadata=_meta("accept a batch collected with several theta versions"),
    )
    state_offset: tuple[float, ...] = field(
        default=_CORE.state_offset, metadata=_meta("state normalisation offset (x y psi u v r)")
    )
    state_scale: tuple[float, ...] = field(
        default=_CORE.state_scale, metadata=_meta("state normalisation scale (x y psi u v r)")
    )
    angle_states: tuple[int, ...] = field(
        default=_CORE.angle_states, metadata=_meta("indices of wrapped angle states")
    )
    checkpoint_path: str = field(
        default=_CORE.checkpoint_path,
        metadata=_meta("JSON checkpoint (theta, update index, history); resumed if present"),
    )
    # --- run -----------------------------------------------------------------------------------
    seed: int = field(
        default=0,
        metadata=_meta(
            "base seed: episode and exploration seeds derive from it", range=(0, 2**31 - 1)
        ),
    )
    controller_node: str = field(
        default="asv_mpc_controller", metadata=_meta("node name of the MPC controller")
    )
    reset_service: str = field(default="reset_episode", metadata=_meta("ResetEpisode service"))
    state_topic: str = field(default="vessel_state", metadata=_meta("VesselState input"))
    sensitivity_topic: str = field(
        default="policy_sensitivity", metadata=_meta("PolicySensitivity input")
    )
    update_topic: str = field(default="learning_update", metadata=_meta("LearningUpdate output"))
    status_topic: str = field(
        default="learner_status", metadata=_meta("std_msgs/String JSON progress output")
    )
    qos_depth: int = field(
        default=1000, metadata=_meta("reliable keep-last depth of the inputs", range=(1000, 10**6))
    )
    startup_timeout: float = field(
        default=60.0, metadata=_meta("s to wait for the controller's and simulator's services")
    )
    service_timeout: float = field(
        default=5.0, metadata=_meta("s to wait for one service response before retrying")
    )
    service_retries: int = field(
        default=3, metadata=_meta("attempts per service call (lost responses)", range=(1, 100))
    )
    episode_start_timeout: float = field(
        default=10.0,
        metadata=_meta("s after a reset without any policy output: reset again (lost start)"),
    )
    episode_timeout: float = field(
        default=600.0, metadata=_meta("s an episode may take; then it is cut off and excluded")
    )
    discovery_settle: float = field(
        default=0.0,
        metadata=_meta(
            "extra s to wait before episode 1 once the inputs are matched and the services "
            "ready (not needed: the stack resends what a late-matched subscriber missed)"
        ),
    )
    final_evaluation: bool = field(
        default=True,
        metadata=_meta("after the last update: one episode without exploration (final policy)"),
    )
    exit_when_done: bool = field(
        default=True, metadata=_meta("exit (code 0) when the run is complete")
    )
    output_match_timeout: float = field(
        default=5.0,
        metadata=_meta(
            "s to wait, before episode 1 and at exit, for subscribers of the update and status "
            "topics to match: a recorder or monitor that has not discovered this node yet would "
            "miss what is published (none: the run goes on after this time)",
            range=(0.0, 60.0),
        ),
    )

    def __post_init__(self) -> None:
        for name in ("startup_timeout", "service_timeout", "episode_start_timeout"):
            require(getattr(self, name) > 0.0, name, "must be > 0 s")
        require(self.episode_timeout > 0.0, "episode_timeout", "must be > 0 s")
        require(self.discovery_settle >= 0.0, "discovery_settle", "must be >= 0 s")
        require(
            0.0 <= self.output_match_timeout <= 60.0, "output_match_timeout", "must be in [0, 60] s"
        )
        require(self.service_retries >= 1, "service_retries", "must be >= 1")
        require(self.qos_depth >= 1000, "qos_depth", "must be >= 1000 (lockstep must not drop)")
        require(0 <= self.seed < 2**31, "seed", "must be in [0, 2^31)")
        for name in ("controller_node", "reset_service", "state_topic", "sensitivity_topic"):
            require(bool(getattr(self, name).strip()), name, "must not be empty")
        for name in ("trust_region", "max_relative_change"):
            require(getattr(self, name) >= 0.0, name, "must be >= 0 (0 = no limit)")
        try:
            self.learner_config()
        except CoreConfigError as exc:
            raise ConfigError(str(exc)) from None

    def learner_config(self) -> LearnerConfig:
        """The core configuration; theta's box is the controller's (THETA_LOWER/UPPER)."""
        return LearnerConfig(
            learning_rate=self.learning_rate,
            episodes_per_update=self.episodes_per_update,
            updates=self.updates,
            gamma=self.gamma,
            ridge=self.ridge,
            averaging=self.averaging,  # type: ignore[arg-type]
            trust_region=self.trust_region or None,
            max_relative_change=self.max_relative_change or None,
            relative_change_floor=self.relative_change_floor,
            theta_lower=tuple(float(v) for v in THETA_LOWER),
            theta_upper=tuple(float(v) for v in THETA_UPPER),
            exploration_std_fraction=self.exploration_std_fraction,
            exploration_decay=self.exploration_decay,
            bootstrap_truncated=self.bootstrap_truncated,
            checkpoint_path=self.checkpoint_path,
            state_offset=self.state_offset,
            state_scale=self.state_scale,
            angle_states=self.angle_states,
            allow_mixed_theta_versions=self.allow_mixed_theta_versions,
        )

    @property
    def controller_service_prefix(self) -> str:
        """Fully qualified name of the controller node, e.g. ``/asv_mpc_controller``."""
        name = self.controller_node.strip()
        return name if name.startswith("/") else "/" + name


def _ros_parameters(data: Mapping[str, Any]) -> Mapping[str, Any]:
    """The parameters of a ROS params file (``node: {ros__parameters: {...}}``), or ``data``."""
    for key in (NODE_NAME, "/" + NODE_NAME, "/**"):
        entry = data.get(key)
        if isinstance(entry, Mapping) and isinstance(entry.get("ros__parameters"), Mapping):
            return entry["ros__parameters"]
    return data


def load_node_config(path: str | Path | None) -> LearnerNodeConfig:
    """Load from a YAML file: a flat mapping of fields or a ROS params file for ``asv_learner``
    (the format ``--ros-args --params-file`` reads); ``None``: the defaults."""
    if path is None:
        return LearnerNodeConfig()
    data = read_yaml_mapping(path)
    try:
        return from_mapping(LearnerNodeConfig, dict(_ros_parameters(data)))
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


__all__ = ["NODE_NAME", "LearnerNodeConfig", "load_node_config"]
