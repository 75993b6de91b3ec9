"""Controller node configuration (the MPC itself is configured by MpcConfig / its YAML)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from asv_common import names
from asv_common.config_io import parameter_meta as _meta
from asv_common.config_io import require
from asv_mpc_controller.exploration import ExplorationConfig


@dataclass(frozen=True)
class ControllerConfig:
    mode: Literal["lockstep", "realtime"] = field(
        default="lockstep",
        metadata=_meta("lockstep: answer every state; realtime: answer only the newest state"),
    )
    vessel_file: str = field(default="", metadata=_meta("vessel YAML ('' = shipped default)"))
    scenario_file: str = field(default="", metadata=_meta("scenario YAML ('' = shipped default)"))
    mpc_file: str = field(default="", metadata=_meta("MPC YAML ('' = shipped default)"))
    state_topic: str = field(default=names.VESSEL_STATE, metadata=_meta("VesselState input"))
    command_topic: str = field(
        default=names.THRUSTER_COMMAND, metadata=_meta("ThrusterCommand out")
    )
    sensitivity_topic: str = field(
        default=names.POLICY_SENSITIVITY, metadata=_meta("PolicySensitivity output")
    )
    qos_depth: int = field(
        default=100, metadata=_meta("reliable keep-last depth", range=(1, 100000))
    )
    compute_sensitivity: bool = field(
        default=True, metadata=_meta("compute grad_theta pi (needed for learning)")
    )
    inject_failures: int = field(
        default=0,
        metadata=_meta(
            "fault drill: treat the next N solves as failed", read_only=False, range=(0, 1000000)
        ),
    )
    standard_topics: bool = field(
        default=True,
        metadata=_meta("publish mpc_horizon (nav_msgs/Path) and mpc_markers (tightened circles)"),
    )
    view_every: int = field(
        default=10,
        metadata=_meta(
            "lockstep: publish mpc_horizon every this many steps (realtime: every answer), "
            "as the simulator's view_every",
            range=(1, 100000),
        ),
    )
    diagnostics_period: float = field(
        default=1.0,
        metadata=_meta("wall seconds between /diagnostics messages; 0 = none", range=(0.0, 3600.0)),
    )
    exploration: ExplorationConfig = field(default_factory=ExplorationConfig)

    def __post_init__(self) -> None:
        require(self.qos_depth >= 1, "qos_depth", "must be >= 1")
        require(self.inject_failures >= 0, "inject_failures", "must be >= 0")
        require(self.diagnostics_period >= 0.0, "diagnostics_period", "must be >= 0")
        require(self.view_every >= 1, "view_every", "must be >= 1")
