"""Workers on other hosts in the runner's configuration (``asv_mission.remote_workers``): the
runner starts only the local ones, the nodes are told about all, bad values are refused,
and the command it prints starts a worker with the run's config, domain and namespace. The
runs across hosts: tests/system/test_multi_host.py."""

from __future__ import annotations

from pathlib import Path

import pytest

from asv_bringup import mission, mission_graph
from asv_bringup.params_file import given_values
from asv_bringup.presets import MissionConfig, preset_path, start_order
from asv_bringup.resolution import resolve
from asv_bringup.run_folder import RunFolder
from asv_common.config_io import ConfigError


def test_remote_workers__runner_starts_the_local_ones__nodes_know_all():
    config = MissionConfig(workers=3, remote_workers=2)
    assert config.namespaces == ("/worker_0", "/worker_1", "/worker_2")
    assert config.local_namespaces == ("/worker_0",)
    assert config.remote_namespaces == ("/worker_1", "/worker_2")
    started = [(s.name, ns) for s, ns in start_order(config)]
    assert started == [
        ("asv_recorder", "/"),
        ("asv_simulator", "/worker_0"),
        ("asv_mpc_controller", "/worker_0"),
        ("asv_learner", "/"),
    ]
    every_one_remote = MissionConfig(workers=2, remote_workers=2)
    assert every_one_remote.local_namespaces == ()
    assert [s.name for s, _ in start_order(every_one_remote)] == ["asv_recorder", "asv_learner"]
    assert MissionConfig(workers=2).remote_namespaces == ()
    path = preset_path("quick")
    given = given_values(
        path, [("asv_mission", "workers", 3), ("asv_mission", "remote_workers", 2)]
    )
    resolved = resolve(given, base=path.parent, run_specific={}, inputs_dir=None)
    for node in ("asv_learner", "asv_recorder"):
        assert resolved.params[node]["workers"] == ["/worker_0", "/worker_1", "/worker_2"]


@pytest.mark.parametrize(
    ("fields", "message"),
    [
        ({"workers": 2, "remote_workers": 3}, "must be <= workers"),
        ({"workers": 2, "remote_workers": -1}, "must be >= 0"),
    ],
)
def test_remote_workers__bad_values__refused_naming_the_field(fields, message):
    with pytest.raises(ConfigError, match=f"remote_workers.*{message}"):
        MissionConfig(**fields)


def test_remote_workers__core_count_default_covers_them():
    assert MissionConfig(workers=0, remote_workers=64).resolved().workers >= 64


def test_remote_command__the_runs_config_domain_and_namespace(tmp_path: Path):
    folder = RunFolder(tmp_path)
    command = mission_graph.remote_command(folder, "/worker_2", 17)
    assert command.startswith("ROS_DOMAIN_ID=17 python -m asv_bringup.worker_process ")
    assert f"--params-file {tmp_path / 'config.yaml'}" in command
    assert command.endswith("-r __ns:=/worker_2")


def test_remote_workers__in_process__refused(tmp_path: Path, capsys):
    code = mission.main(
        ["--in-process", "--remote-workers", "1", "--workers", "2", "--runs-dir", str(tmp_path)]
    )
    assert code == 2
    assert "remote_workers need separate processes" in capsys.readouterr().err
