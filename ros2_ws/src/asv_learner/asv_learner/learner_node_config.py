"""Learner node settings: the single source of the learner node's ROS parameters and defaults.

The core learning config (:class:`asv_learner.config.LearnerConfig`: the discount, lstd_dpg's
critic, exploration and direction) is the nested field ``learning`` (ROS parameters
``learning.gamma``, ``learning.ridge``, ...). The estimators' and the step rule's fields take
their defaults from the core objects that read them (``ParameterSpaceEstimator``,
``FiniteDifferenceEstimator``, ``LstdDpgEstimator``, ``StepRule``, ``ExperimentConfig``);
theta's projection box is always the controller's
(``asv_mpc_controller.theta.THETA_LOWER/THETA_UPPER``), so it is not a parameter here. Field
``metadata`` becomes the ROS parameter descriptor (``asv_common.ros_params``); the
``__post_init__`` checks are what the set-parameters callback runs. Parameters renamed when
``learning`` was nested are refused naming their new name (:data:`RENAMED_PARAMETERS`), the
removed ``learning.*`` fields naming what replaces them (``config.REMOVED_FIELDS``)."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from asv_common import names
from asv_common.config_io import (
    ConfigError,
    from_mapping,
    params_file_section,
    read_yaml_mapping,
    require,
)
from asv_common.config_io import parameter_meta as _meta
from asv_common.workers import check_namespaces
from asv_learner.config import REMOVED_FIELDS, LearnerConfig, check_removed
from asv_learner.estimators import (
    FiniteDifferenceEstimator,
    LstdDpgEstimator,
    ParameterSpaceEstimator,
)
from asv_learner.experiment import ExperimentConfig, StepRule, StepRuleName
from asv_mpc_controller.exploration import ExplorationConfig

NODE_NAME = "asv_learner"

_EXPLORATION_FIELDS = ("space", "std_fraction", "angle_std", "correlation_time", "margin")

#: learner parameters of earlier versions -> their name now (refused with it, never ignored):
#: the flat names before ``learning`` was nested, and the flat exploration fields before they
#: became the nested ``learning.exploration`` (the controller's ExplorationConfig)
RENAMED_PARAMETERS: dict[str, str] = {
    **{
        name: f"learning.{name}"
        for name in (
            "gamma",
            "ridge",
            "averaging",
            "exploration_decay",
            "bootstrap_truncated",
            "state_offset",
            "state_scale",
            "angle_states",
        )
    },
    **{f"exploration_{name}": f"learning.exploration.{name}" for name in _EXPLORATION_FIELDS},
    **{
        f"learning.exploration_{name}": f"learning.exploration.{name}"
        for name in _EXPLORATION_FIELDS
    },
}


def _dotted(names: Iterable[str] | Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Parameter names, dotted, with their values: a nested mapping (a params file's
    ``learning: {...}``) is walked, a value with a ``value`` (an rclpy Parameter) gives it; an
    iterable of names has no values (None)."""
    if not isinstance(names, Mapping):
        return {f"{prefix}{n}": None for n in names}
    out: dict[str, Any] = {}
    for key, value in names.items():
        out[f"{prefix}{key}"] = getattr(value, "value", value)
        if isinstance(value, Mapping):
            out.update(_dotted(value, f"{prefix}{key}."))
    return out


def check_renamed(names: Iterable[str] | Mapping[str, Any], where: str = "") -> None:
    """Raise ConfigError for a parameter name that was renamed, saying its new name, and for
    a removed ``learning.*`` field or value (or its flat name of before the nesting, if not a
    parameter of the node), saying what replaces it."""
    dotted = _dotted(names)
    old = sorted(n for n in dotted if n in RENAMED_PARAMETERS)
    if old:
        moved = ", ".join(f"{n} -> {RENAMED_PARAMETERS[n]}" for n in old)
        raise ConfigError(f"{where}renamed parameter(s): {moved} (the core learning config)")
    prefix = "learning."
    learning = {n[len(prefix) :]: v for n, v in dotted.items() if n.startswith(prefix)}
    flat = {n: v for n, v in dotted.items() if n in REMOVED_FIELDS and n not in _NODE_FIELDS}
    try:
        check_removed(learning, prefix)
        check_removed(flat)
    except ConfigError as exc:
        raise ConfigError(f"{where}{exc}") from None


@dataclass(frozen=True)
class LearnerNodeConfig:
    """What the learner node learns with (Algorithm 1) and how it drives the other nodes."""

    # --- learning: the gradient estimator ------------------------------------------------------
    estimator: Literal["parameter_space", "finite_difference", "lstd_dpg"] = field(
        default="parameter_space",
        metadata=_meta(
            "gradient estimator: parameter_space (theta perturbed per episode in antithetic "
            "pairs on shared seeds, no action noise), finite_difference (central differences "
            "along theta's entries, pairs shared out by each entry's seed-to-seed spread) or "
            "lstd_dpg (the paper's compatible DPG with an LSTD critic and action exploration)"
        ),
    )
    perturbation_pairs: int = field(
        default=ParameterSpaceEstimator.pairs,
        metadata=_meta("parameter_space: antithetic pairs P per update", range=(1, 10000)),
    )
    perturbation_sigma: float = field(
        default=ParameterSpaceEstimator.sigma,
        metadata=_meta("parameter_space: perturbation size per entry (normalised units)"),
    )
    difference_pairs: int = field(
        default=FiniteDifferenceEstimator.pairs,
        metadata=_meta(
            "finite_difference: pairs P per update (>= 14: one per entry)", range=(14, 10000)
        ),
    )
    difference_step: float = field(
        default=FiniteDifferenceEstimator.step,
        metadata=_meta("finite_difference: h per entry (normalised units)"),
    )
    episodes_per_update: int = field(
        default=LstdDpgEstimator.episodes,
        metadata=_meta("lstd_dpg: m, exploring episodes per update (paper: 10)", range=(1, 100000)),
    )
    updates: int = field(
        default=ExperimentConfig.updates,
        metadata=_meta("number of updates (paper: 13)", range=(1, 100000)),
    )
    # --- learning: the step rule (experiment.StepRule) ---------------------------------------
    step_rule: StepRuleName = field(
        default=StepRule.rule,
        metadata=_meta(
            "trust_region: dz = -learning_rate * dJ/dz in normalised coordinates z, ||dz||_2 "
            "<= trust_region; paper: the paper's step theta <- theta - learning_rate * "
            "dJ/dtheta in theta's units (eq. update theta), no trust region; both projected "
            "onto theta's box"
        ),
    )
    learning_rate: float = field(
        default=StepRule.learning_rate,
        metadata=_meta(
            "alpha: per unit of z (step_rule trust_region) or of theta (step_rule paper)"
        ),
    )
    trust_region: float = field(
        default=StepRule.trust_region,
        metadata=_meta("step_rule trust_region: cap on ||dz||_2 per update (z)"),
    )
    momentum: float = field(
        default=StepRule.momentum,
        metadata=_meta("gradient used = momentum * previous + (1 - momentum) * estimate"),
    )
    # --- learning: safe updates and the learning curve ----------------------------------------
    safe_updates: bool = field(
        default=True,
        metadata=_meta(
            "take a step only if the exploration-free evaluation of its theta docks on every "
            "evaluation seed, never within r_n + r0 of an obstacle and never outside S while "
            "docking; else halve it (backtracks times), then reject it"
        ),
    )
    backtracks: int = field(
        default=StepRule.backtracks,
        metadata=_meta("halvings of an unsafe step before it is rejected", range=(0, 10)),
    )
    refuse_worse: bool = field(
        default=ExperimentConfig.refuse_worse,
        metadata=_meta(
            "with safe_updates: also refuse (halve, then reject) a safe step whose evaluation J "
            "rises by more than worse_z paired standard errors on the evaluation seeds"
        ),
    )
    worse_z: float = field(
        default=ExperimentConfig.worse_z,
        metadata=_meta("refuse_worse's threshold in paired standard errors", range=(0.0, 100.0)),
    )
    evaluation_episodes: int = field(
        default=4,
        metadata=_meta(
            "fixed evaluation seeds (disjoint from training): the safety check and the "
            "learning curve; 0: none (needs safe_updates false)",
            range=(0, 1000),
        ),
    )
    # --- learning: the core learning config (discount, lstd_dpg's critic and exploration) ----
    learning: LearnerConfig = field(default_factory=LearnerConfig)
    checkpoint_path: str = field(
        default="runs/learner/checkpoint.json",
        metadata=_meta("JSON checkpoint (theta, update index, history); resumed if present"),
    )
    # --- run -----------------------------------------------------------------------------------
    vessel_file: str = field(
        default="",
        metadata=_meta(
            "vessel YAML of the run ('' = shipped default): theta's normalised coordinates, "
            "which every worker's controller must share (its theta_scale, checked before its "
            "first episode). theta_0 itself is this node's theta_l ... theta_g parameters"
        ),
    )
    seed: int = field(
        default=0,
        metadata=_meta(
            "base seed: episode and exploration seeds derive from it", range=(0, 2**31 - 1)
        ),
    )
    workers: tuple[str, ...] = field(
        default=("",),
        metadata=_meta(
            "namespaces of the workers (simulator + controller pairs) the episodes run on; "
            "'' = this node's own namespace (the single stack); e.g. [/worker_0, /worker_1]. "
            "Every one must be up before the first episode"
        ),
    )
    discover_workers: bool = field(
        default=True,
        metadata=_meta(
            "also use any other namespace that offers reset_service (a worker started by hand, "
            "e.g. on another host), from its next episode on"
        ),
    )
    worker_stall_timeout: float = field(
        default=30.0,
        metadata=_meta(
            "s without a new message of a running episode: its worker is lost and the episode "
            "runs again on another worker with the same seeds"
        ),
    )
    controller_node: str = field(
        default="asv_mpc_controller",
        metadata=_meta("node name of the MPC controller (in each worker's namespace)"),
    )
    reset_service: str = field(default=names.RESET_EPISODE, metadata=_meta("ResetEpisode service"))
    state_topic: str = field(default=names.VESSEL_STATE, metadata=_meta("VesselState input"))
    sensitivity_topic: str = field(
        default=names.POLICY_SENSITIVITY, metadata=_meta("PolicySensitivity input")
    )
    update_topic: str = field(
        default=names.LEARNING_UPDATE, metadata=_meta("LearningUpdate output")
    )
    status_topic: str = field(
        default=names.LEARNER_STATUS, metadata=_meta("asv_msgs/LearnerStatus progress output")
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
    diagnostics_period: float = field(
        default=1.0,
        metadata=_meta("wall seconds between /diagnostics messages; 0 = none", range=(0.0, 3600.0)),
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
        require(self.diagnostics_period >= 0.0, "diagnostics_period", "must be >= 0 s")
        require(
            0.0 <= self.output_match_timeout <= 60.0, "output_match_timeout", "must be in [0, 60] s"
        )
        require(self.service_retries >= 1, "service_retries", "must be >= 1")
        require(self.worker_stall_timeout > 0.0, "worker_stall_timeout", "must be > 0 s")
        problem = check_namespaces(self.workers)
        require(problem is None, "workers", str(problem))
        require(self.qos_depth >= 1000, "qos_depth", "must be >= 1000 (lockstep must not drop)")
        require(0 <= self.seed < 2**31, "seed", "must be in [0, 2^31)")
        for name in ("controller_node", "reset_service", "state_topic", "sensitivity_topic"):
            require(bool(getattr(self, name).strip()), name, "must not be empty")
        require(
            self.estimator in ("parameter_space", "finite_difference", "lstd_dpg"),
            "estimator",
            "must be parameter_space, finite_difference or lstd_dpg",
        )
        require(self.difference_step > 0.0, "difference_step", "must be > 0")
        require(self.difference_pairs >= 14, "difference_pairs", "must be >= 14 (one per entry)")
        require(
            self.evaluation_episodes >= 1 or not self.safe_updates,
            "evaluation_episodes",
            "must be >= 1 with safe_updates (the safety check evaluates on them)",
        )
        require(
            self.safe_updates or not self.refuse_worse,
            "refuse_worse",
            "needs safe_updates (it is part of the safe step)",
        )
        require(math.isfinite(self.worse_z) and self.worse_z >= 0.0, "worse_z", "must be >= 0")
        require(self.learning_rate > 0.0, "learning_rate", "must be > 0")
        require(self.episodes_per_update >= 1, "episodes_per_update", "must be >= 1")
        require(self.updates >= 1, "updates", "must be >= 1")
        require(bool(self.checkpoint_path.strip()), "checkpoint_path", "must be a non-empty path")
        require(self.trust_region > 0.0, "trust_region", "must be > 0")
        require(
            self.step_rule in ("trust_region", "paper"),
            "step_rule",
            "must be trust_region or paper",
        )
        require(0.0 <= self.momentum < 1.0, "momentum", "must be in [0, 1)")
        require(self.perturbation_sigma > 0.0, "perturbation_sigma", "must be > 0")
        if not isinstance(self.learning, LearnerConfig):  # pragma: no cover - typed
            raise ConfigError(f"learning: expected a LearnerConfig, got {self.learning!r}")

    def exploration(self) -> ExplorationConfig:
        """lstd_dpg's exploration on the controller (``learning.exploration``, switched on; its
        stds decay per update with ``learning.exploration_decay``, the seed is per episode)."""
        return dataclasses.replace(self.learning.exploration, enabled=True)

    def make_estimator(
        self,
    ) -> ParameterSpaceEstimator | FiniteDifferenceEstimator | LstdDpgEstimator:
        if self.estimator == "finite_difference":
            return FiniteDifferenceEstimator(pairs=self.difference_pairs, step=self.difference_step)
        if self.estimator == "parameter_space":
            return ParameterSpaceEstimator(
                pairs=self.perturbation_pairs, sigma=self.perturbation_sigma
            )
        return LstdDpgEstimator(
            episodes=self.episodes_per_update,
            exploration=self.exploration(),
            config=self.learning,
            decay=self.learning.exploration_decay,
            vessel_file=self.vessel_file or None,
        )

    def experiment_config(self) -> ExperimentConfig:
        return ExperimentConfig(
            updates=self.updates,
            base_seed=self.seed,
            evaluation_episodes=self.evaluation_episodes,
            safety_check=self.safe_updates,
            step=StepRule(
                learning_rate=self.learning_rate,
                trust_region=self.trust_region,
                momentum=self.momentum,
                backtracks=self.backtracks,
                rule=self.step_rule,
            ),
            refuse_worse=self.refuse_worse,
            worse_z=self.worse_z,
        )

    def batch_episodes(self) -> int:
        """Episodes of one update's batch (without the evaluation)."""
        if self.estimator == "parameter_space":
            return 2 * self.perturbation_pairs
        if self.estimator == "finite_difference":
            return 2 * self.difference_pairs
        return self.episodes_per_update


_NODE_FIELDS = frozenset(f.name for f in dataclasses.fields(LearnerNodeConfig))


def _ros_parameters(data: Mapping[str, Any]) -> Mapping[str, Any]:
    """The parameters of a ROS params file (``node: {ros__parameters: {...}}``), or ``data``."""
    for node in (NODE_NAME, "**"):
        section = params_file_section(data, node)
        if section is not None:
            return section
    return data


def load_node_config(path: str | Path | None) -> LearnerNodeConfig:
    """Load from a YAML file: a flat mapping of fields or a ROS params file for ``asv_learner``
    (the format ``--ros-args --params-file`` reads); ``None``: the defaults."""
    if path is None:
        return LearnerNodeConfig()
    data = read_yaml_mapping(path)
    try:
        values = dict(_ros_parameters(data))
        check_renamed(values)
        return from_mapping(LearnerNodeConfig, values)
    except ConfigError as exc:
        raise ConfigError(f"{path}: {exc}") from None


__all__ = [
    "NODE_NAME",
    "RENAMED_PARAMETERS",
    "LearnerNodeConfig",
    "check_renamed",
    "load_node_config",
]
