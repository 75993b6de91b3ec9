"""The simulator's config as ROS parameters: every field declared, with its metadata."""

from __future__ import annotations

from asv_common.ros_params import parameter_fields
from asv_sim.sim_config import SimulatorConfig


def test_simulator_config__declares_every_field_with_its_metadata():
    fields = {p.name: p for p in parameter_fields(SimulatorConfig)}
    assert set(fields) == set(SimulatorConfig.__dataclass_fields__)
    assert fields["mode"].descriptor.read_only and not fields["seed"].descriptor.read_only
    assert not fields["watchdog_timeout"].descriptor.read_only
    assert fields["qos_depth"].descriptor.integer_range[0].from_value == 100
