"""Learner configuration: one frozen dataclass whose defaults are the project's defaults.

Defaults follow the paper where it gives a value (gamma = 1) and docs/design.md §5 otherwise.
It holds what the learning core reads; how a run is driven lives where it is used: the number
of updates in ``experiment.ExperimentConfig``, m (episodes per update) in
``estimators.LstdDpgEstimator``, the checkpoint in the learner node's config. Presets
(``quick``, ``paper``) are the mission runner's YAML files (``asv_bringup/config/presets``),
the one preset system of the stack; they state only what differs from these defaults.
``from_dict``/``from_yaml`` are ``asv_common.config_io``'s loader (the stack's one): unknown
keys and bad values raise its :class:`ConfigError`, naming the field."""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

from asv_common.config_io import ConfigError, from_mapping, read_yaml_mapping, to_mapping
from asv_common.config_io import parameter_meta as _meta
from asv_learner.compatible_dpg import CriticTarget, DpgForm
from asv_learner.lstd import Averaging
from asv_mpc_controller.exploration import ExplorationConfig

#: State order of the vessel (VesselState.msg): [x, y, psi, u, v, r].
STATE_NAMES: tuple[str, ...] = ("x", "y", "psi", "u", "v", "r")

_DOCK_HEADING = math.remainder(8.4, 2.0 * math.pi)  # 8.4 rad wrapped: 2.1168 (docs/design.md §2)

#: Fields of earlier versions -> what replaces them; a mapping that still sets one is refused
#: with this message (never ignored). They were the step of a test-only update: the step is
#: the step rule's (``experiment.StepRule``, the learner parameters), the paper's literal one
#: its option ``step_rule: paper``.
REMOVED_FIELDS: dict[str, str] = {
    "learning_rate": "the learner parameter learning_rate (experiment.StepRule: alpha of eq. "
    "update theta, in theta's units with step_rule paper)",
    "trust_region": "the learner parameters step_rule (trust_region or paper, the paper's "
    "literal step without a radius) and trust_region (experiment.StepRule)",
    "max_relative_change": "the learner parameter trust_region (no per-entry cap: the trust "
    "region bounds the whole step)",
    "relative_change_floor": "the learner parameter trust_region (no per-entry cap: the trust "
    "region bounds the whole step)",
    "theta_lower": "the controller's box asv_mpc_controller.theta.THETA_LOWER (every step is "
    "projected onto it: ThetaCoordinates.moved)",
    "theta_upper": "the controller's box asv_mpc_controller.theta.THETA_UPPER (every step is "
    "projected onto it: ThetaCoordinates.moved)",
    "allow_mixed_theta_versions": "nothing: an episode seen with several theta versions is "
    "excluded by the screening (asv_learner.screening) and a batch is planned at one theta",
}

#: Removed ``dpg_step`` values -> what replaces them (refused with this message).
REMOVED_DPG_STEPS: dict[str, str] = {
    "trust_region": "the learner parameter step_rule (trust_region, the default); dpg_step is "
    "the direction only: paper or natural",
}


def check_removed(data: Mapping[str, Any], where: str = "") -> None:
    """Raise ConfigError for a removed field or ``dpg_step`` value in ``data`` (a mapping of
    LearnerConfig fields; ``where``: their prefix, e.g. ``learning.``), naming what replaces
    it."""
    if not isinstance(data, Mapping):
        return  # the loader says what it expected
    gone = [name for name in REMOVED_FIELDS if name in data]
    if gone:
        name = gone[0]
        raise ConfigError(f"{where}{name}: no longer a field; use {REMOVED_FIELDS[name]}")
    step = data.get("dpg_step")
    if isinstance(step, str) and step in REMOVED_DPG_STEPS:
        raise ConfigError(
            f"{where}dpg_step: {step!r} is no longer a value; use {REMOVED_DPG_STEPS[step]}"
        )


@dataclass(frozen=True)
class LearnerConfig:
    """Configuration of the MPC-LSTD-based DPG learner (paper Algorithm 1, docs/design.md §5):
    the objective's discount, the LSTD critic, lstd_dpg's exploration and the direction it
    estimates. The learner node holds it as its nested ``learning`` parameters
    (``learning.gamma``, ...); the step (alpha, the trust region, theta's box) is the step
    rule's, ``experiment.StepRule``, whose fields are the node's own parameters."""

    gamma: float = field(
        default=1.0, metadata=_meta("discount of J and of the LSTD critic (paper Table 1: 1)")
    )
    ridge: float = field(
        default=1e-6, metadata=_meta("ridge of the mean-form LSTD systems (lstd_dpg)")
    )
    averaging: Averaging = field(
        default=Averaging.POOLED,
        metadata=_meta("E_m: pooled LSTD sums (default) or the paper's per-episode average"),
    )
    # lstd_dpg's exploration on the controller: one ExplorationConfig, the controller's own
    exploration: ExplorationConfig = field(
        default_factory=ExplorationConfig,
        metadata=_meta(
            "lstd_dpg: the exploration noise on the controller (asv_mpc_controller.exploration: "
            "space physical / action / gaussian, std_fraction, angle_std, correlation_time, "
            "margin); enabled, seed and derive_seed keep their defaults: the learner sets them "
            "per episode"
        ),
    )
    # issue 24: the compatible features and metric, the advantage target, the direction
    dpg_form: DpgForm = field(
        default=DpgForm.PAPER,
        metadata=_meta(
            "lstd_dpg: paper (Psi = grad pi e, metric grad pi grad pi^T) or whitened "
            "(Psi = grad pi Sigma^-1 e, metric grad pi Sigma^-1 grad pi^T; needs gaussian)"
        ),
    )
    critic_target: CriticTarget = field(
        default=CriticTarget.LSTD,
        metadata=_meta("lstd_dpg: lstd (paper eq. lstdq_1, TD with V_v) or monte_carlo"),
    )
    # the step's direction: the gradient of eq. new_theta or w (the natural gradient); the
    # step itself (the paper's or the trust region's) is the learner parameter step_rule
    dpg_step: Literal["paper", "natural"] = field(
        default="paper",
        metadata=_meta(
            "lstd_dpg: the step's direction: paper (the gradient, eq. new_theta) or natural "
            "(w, the natural gradient); the step itself is step_rule's"
        ),
    )
    exploration_decay: float = field(
        default=1.0,
        metadata=_meta(
            "lstd_dpg: the batch of update u explores with exploration's stds times "
            "exploration_decay**(u - 1) (u = 1 first), in (0, 1]"
        ),
    )
    bootstrap_truncated: bool = field(
        default=False,
        metadata=_meta("truncated episode's last transition: bootstrap (true) or terminal"),
    )
    # state normalisation z = (s - offset) / scale before Phi (order STATE_NAMES);
    # offset = dock pose, heading wrapped relative to it
    state_offset: tuple[float, ...] = field(
        default=(21.3, 23.3, _DOCK_HEADING, 0.0, 0.0, 0.0),
        metadata=_meta("lstd_dpg critic: state normalisation offset (x y psi u v r)"),
    )
    state_scale: tuple[float, ...] = field(
        default=(25.0, 25.0, math.pi, 0.5, 0.5, 0.2),
        metadata=_meta("lstd_dpg critic: state normalisation scale (x y psi u v r)"),
    )
    angle_states: tuple[int, ...] = field(
        default=(2,), metadata=_meta("lstd_dpg critic: indices of wrapped angle states")
    )

    def __post_init__(self) -> None:
        # accept lists for tuple fields and the averaging mode by name, as a YAML would give
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(f.default, tuple) and isinstance(value, list):
                object.__setattr__(self, f.name, tuple(value))
        for name, kind in (
            ("averaging", Averaging),
            ("dpg_form", DpgForm),
            ("critic_target", CriticTarget),
        ):
            value = getattr(self, name)
            if isinstance(value, str) and not isinstance(value, kind):
                try:
                    object.__setattr__(self, name, kind(value))
                except ValueError:
                    pass  # reported by _validate with the field name
        _validate(self)

    # -- construction (asv_common's loader, as every config of the stack) ---------------------
    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> LearnerConfig:
        """Build from a mapping (e.g. parsed YAML); unknown keys and ill-typed values are a
        :class:`ConfigError` naming the field, a removed one names what replaces it."""
        check_removed(data)
        return from_mapping(cls, data)

    @classmethod
    def from_yaml(cls, path: str | Path) -> LearnerConfig:
        """Load a YAML mapping of fields over the defaults. Presets are the mission runner's
        (``asv_bringup/config/presets/*.yaml``), one preset system for the whole stack."""
        data = read_yaml_mapping(path)
        if "preset" in data:
            raise ConfigError(
                f"preset: a learner YAML holds fields only; presets are the mission runner's "
                f"(./asv mission --preset NAME) (in {path})"
            )
        try:
            return cls.from_dict(data)
        except ConfigError as exc:
            raise ConfigError(f"{exc} (in {path})") from None

    def to_dict(self) -> dict[str, Any]:
        """Plain (YAML/JSON-friendly) mapping that ``from_dict`` reads back."""
        return to_mapping(self)


def _fail(name: str, message: str, value: Any) -> None:
    raise ConfigError(f"{name}: {message}, got {value!r}")


def _validate(c: LearnerConfig) -> None:
    if not (isinstance(c.gamma, int | float) and 0.0 < c.gamma <= 1.0):
        _fail("gamma", "must be in (0, 1]", c.gamma)
    if not (isinstance(c.ridge, int | float) and math.isfinite(c.ridge) and c.ridge >= 0.0):
        _fail("ridge", "must be a finite number >= 0", c.ridge)
    if not isinstance(c.averaging, Averaging):
        _fail("averaging", f"must be one of {[a.value for a in Averaging]}", c.averaging)
    if not isinstance(c.exploration, ExplorationConfig):
        _fail("exploration", "must be an ExplorationConfig", c.exploration)
    for name in ("enabled", "seed", "derive_seed"):  # the learner sets them per episode
        value = getattr(ExplorationConfig(), name)
        if getattr(c.exploration, name) != value:
            _fail(
                f"exploration.{name}",
                f"set per episode by the learner (it explores in lstd_dpg's batches with the "
                f"spec's seed): keep {value}",
                getattr(c.exploration, name),
            )
    if not (math.isfinite(c.exploration.std_fraction) and c.exploration.std_fraction > 0.0):
        _fail("exploration.std_fraction", "must be a finite number > 0", c.exploration.std_fraction)
    for name in ("angle_std", "correlation_time"):
        value = getattr(c.exploration, name)
        if not math.isfinite(value):
            _fail(f"exploration.{name}", "must be a finite number >= 0", value)
    if not (isinstance(c.exploration_decay, int | float) and 0.0 < c.exploration_decay <= 1.0):
        _fail("exploration_decay", "must be in (0, 1]", c.exploration_decay)
    if not isinstance(c.dpg_form, DpgForm):
        _fail("dpg_form", f"must be one of {[a.value for a in DpgForm]}", c.dpg_form)
    if not isinstance(c.critic_target, CriticTarget):
        _fail("critic_target", f"must be one of {[a.value for a in CriticTarget]}", c.critic_target)
    if c.dpg_step in REMOVED_DPG_STEPS:
        _fail("dpg_step", f"no longer a value; use {REMOVED_DPG_STEPS[c.dpg_step]}", c.dpg_step)
    if c.dpg_step not in ("paper", "natural"):
        _fail("dpg_step", "must be paper or natural", c.dpg_step)
    if c.dpg_form is DpgForm.WHITENED:
        if c.exploration.space != "gaussian":
            _fail(
                "exploration.space",
                "dpg_form whitened needs the gaussian space (a known Sigma per step)",
                c.exploration.space,
            )
        if c.exploration.correlation_time != 0.0:
            _fail(
                "exploration.correlation_time",
                "dpg_form whitened needs white noise (0)",
                c.exploration.correlation_time,
            )
    if len(c.state_offset) != len(c.state_scale) or not c.state_offset:
        _fail(
            "state_scale",
            f"must have the length of state_offset ({len(c.state_offset)})",
            c.state_scale,
        )
    if not all(math.isfinite(v) for v in c.state_offset):
        _fail("state_offset", "must be finite", c.state_offset)
    if not all(math.isfinite(v) and v > 0.0 for v in c.state_scale):
        _fail("state_scale", "every entry must be finite and > 0", c.state_scale)
    if not all(
        isinstance(k, int) and not isinstance(k, bool) and 0 <= k < len(c.state_offset)
        for k in c.angle_states
    ):
        _fail(
            "angle_states", f"must be state indices in [0, {len(c.state_offset)})", c.angle_states
        )
    if not isinstance(c.bootstrap_truncated, bool):
        _fail("bootstrap_truncated", "must be true or false", c.bootstrap_truncated)


def default_config() -> LearnerConfig:
    """The defaults (the paper preset)."""
    return LearnerConfig()


__all__ = [
    "REMOVED_FIELDS",
    "STATE_NAMES",
    "ConfigError",
    "LearnerConfig",
    "check_removed",
    "default_config",
]
