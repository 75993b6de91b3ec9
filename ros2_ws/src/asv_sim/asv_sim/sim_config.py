"""Simulator settings (docs/simulator.md): the single source of the simulator node's defaults.

Each field's ``metadata`` (description, read_only, range) is what ``asv_common.ros_params``
turns into the ROS parameter descriptor; the dataclass validation is what the node's
set-parameters callback runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from asv_common import frames, names
from asv_common.config_io import load_yaml, require
from asv_common.config_io import parameter_meta as _meta


@dataclass(frozen=True)
class SimulatorConfig:
    """How the simulator runs; the physics and the mission live in the vessel/scenario files."""

    mode: Literal["lockstep", "realtime"] = field(
        default="lockstep",
        metadata=_meta("lockstep: step once per command of the current step; realtime: every dt"),
    )
    substeps: int = field(
        default=4, metadata=_meta("RK4 sub-steps per dt (eq. df)", range=(1, 1000))
    )
    seed: int = field(
        default=0,
        metadata=_meta(
            "base seed of the disturbance; an episode's seed derives from it and the episode id",
            read_only=False,
            range=(0, 2**31 - 1),
        ),
    )
    watchdog_timeout: float = field(
        default=0.75,
        metadata=_meta(
            "realtime: simulated seconds without a fresh command before zero thrust (1.5 dt)",
            read_only=False,
            range=(1e-3, 3600.0),
        ),
    )
    time_scale: float = field(
        default=1.0,
        metadata=_meta("realtime: simulated seconds per wall second", range=(1e-3, 1000.0)),
    )
    auto_start: bool = field(
        default=False,
        metadata=_meta("start episode 1 from the scenario's start state when the node starts"),
    )
    vessel_file: str = field(
        default="", metadata=_meta("vessel YAML; empty = shipped default vessel")
    )
    scenario_file: str = field(
        default="", metadata=_meta("scenario YAML; empty = shipped default scenario")
    )
    publish_clock: bool = field(
        default=True,
        metadata=_meta("lockstep: publish the simulated time on clock_topic (rosgraph_msgs/Clock)"),
    )
    frame_id: str = field(
        default=frames.NED_FRAME,
        metadata=_meta("header frame_id of the state (ned: map's NED twin on tf_static)"),
    )
    state_topic: str = field(default=names.VESSEL_STATE, metadata=_meta("VesselState topic"))
    command_topic: str = field(
        default=names.THRUSTER_COMMAND, metadata=_meta("ThrusterCommand topic")
    )
    reset_service: str = field(default=names.RESET_EPISODE, metadata=_meta("ResetEpisode service"))
    clock_topic: str = field(
        default="clock",
        metadata=_meta(
            "Clock topic (lockstep); relative: /clock in the root namespace (W = 1), each "
            "worker's own /worker_i/clock with W > 1 (a node of the worker with use_sim_time "
            "remaps /clock:=/worker_i/clock)"
        ),
    )
    resend_period: float = field(
        default=2.0,
        metadata=_meta(
            "lockstep: republish the current state, unchanged, after this many wall seconds "
            "without a valid command (a restarted controller then picks the episode up); 0 = "
            "never (a subscription matched late gets the current state at once anyway)",
            read_only=False,
            range=(0.0, 3600.0),
        ),
    )
    standard_topics: bool = field(
        default=True,
        metadata=_meta(
            "publish the standard mirrors (odom, travelled_path, reference_path, "
            "scenario_markers, thruster_markers; REP 103 frames map / base_link)"
        ),
    )
    publish_tf: bool = field(
        default=True,
        metadata=_meta(
            "with standard_topics: publish the TF tree on tf (odom -> base_link, every state) "
            "and tf_static (map -> odom, map -> ned); relative names like the others"
        ),
    )
    view_every: int = field(
        default=10,
        metadata=_meta(
            "lockstep: publish odom and thruster_markers every this many steps (and an "
            "episode's first and last state; realtime: every state): recording every step "
            "of them slowed the main job by 24 % when the recorder spun the classic executor",
            range=(1, 100000),
        ),
    )
    travelled_path_every: int = field(
        default=20,
        metadata=_meta(
            "publish travelled_path every this many steps (and at an episode's end)",
            range=(1, 100000),
        ),
    )
    diagnostics_period: float = field(
        default=1.0,
        metadata=_meta("wall seconds between /diagnostics messages; 0 = none", range=(0.0, 3600.0)),
    )
    qos_depth: int = field(
        default=100,
        metadata=_meta("keep-last depth of state and command (reliable)", range=(100, 100000)),
    )

    def __post_init__(self) -> None:
        require(self.substeps >= 1, "substeps", "must be >= 1")
        require(0 <= self.seed < 2**31, "seed", "must be in [0, 2^31)")
        require(self.watchdog_timeout > 0.0, "watchdog_timeout", "must be > 0")
        require(self.time_scale > 0.0, "time_scale", "must be > 0")
        require(self.resend_period >= 0.0, "resend_period", "must be >= 0")
        require(self.travelled_path_every >= 1, "travelled_path_every", "must be >= 1")
        require(self.view_every >= 1, "view_every", "must be >= 1")
        require(self.diagnostics_period >= 0.0, "diagnostics_period", "must be >= 0")
        require(self.qos_depth >= 100, "qos_depth", "must be >= 100 (lockstep must never drop)")
        for name in ("state_topic", "command_topic", "reset_service", "clock_topic"):
            require(bool(getattr(self, name)), name, "must not be empty")


def load_simulator_config(path: str | Path) -> SimulatorConfig:
    """Load a SimulatorConfig YAML (every field optional)."""
    return load_yaml(SimulatorConfig, path)


__all__ = ["SimulatorConfig", "load_simulator_config"]
