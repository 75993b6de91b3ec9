"""launch/mission.launch.py starts the runner's nodes (``presets.NODES``) with its parameter file.

launch / launch_ros are not installable here: the file is run against stand-in ``launch``
modules that record what it asks for."""

from __future__ import annotations

import importlib.util
import json
import re
import sys
import types
from pathlib import Path

import pytest

from asv_bringup.presets import NODES, read_params_file

DEFAULT_NODES = [n for n in NODES if n.switch is None]  # the live view's bridge only with live

PACKAGE = Path(__file__).resolve().parents[1]
LAUNCH_FILE = PACKAGE / "launch" / "mission.launch.py"
SRC = PACKAGE.parent


def console_scripts(package: str) -> dict[str, str]:
    """executable -> module of a package's setup.py console_scripts."""
    text = (SRC / package / "setup.py").read_text()
    return {m[0]: m[1] for m in re.findall(r'"(\w+) = ([\w.]+):main"', text)}


class Recorder:
    """Stand-in for a launch action: keeps its arguments."""

    def __init__(self, *args, **kwargs) -> None:
        self.args, self.kwargs = args, kwargs


@pytest.fixture
def stub_launch(monkeypatch):
    modules = {}
    for name in ("launch", "launch.actions", "launch_ros", "launch_ros.actions"):
        modules[name] = types.ModuleType(name)
        monkeypatch.setitem(sys.modules, name, modules[name])
    modules["launch"].LaunchDescription = Recorder
    for action in (
        "DeclareLaunchArgument", "OpaqueFunction", "SetEnvironmentVariable", "Shutdown",
        "TimerAction",
    ):  # fmt: skip
        setattr(modules["launch.actions"], action, type(action, (Recorder,), {}))
    modules["launch_ros.actions"].Node = type("Node", (Recorder,), {})
    spec = importlib.util.spec_from_file_location("mission_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def launched(opaque, configurations: dict) -> list:
    """The Node actions the launch file's OpaqueFunction asks for (the learner's last)."""
    started = opaque.kwargs["function"](types.SimpleNamespace(launch_configurations=configurations))
    nodes = [a for a in started if type(a).__name__ == "Node"]
    timers = [a for a in started if type(a).__name__ == "TimerAction"]
    return nodes + [n for t in timers for n in t.kwargs["actions"]]


def launch_with(stub_launch, runs_dir: Path, workers: str, **arguments: str) -> list:
    """The Node actions of the launch file run with its declared defaults and these values."""
    actions = stub_launch.generate_launch_description().args[0]
    declared = {
        a.args[0]: a.kwargs["default_value"]
        for a in actions
        if type(a).__name__ == "DeclareLaunchArgument"
    }
    opaque = next(a for a in actions if type(a).__name__ == "OpaqueFunction")
    given = {**declared, "workers": workers, "runs_dir": str(runs_dir), **arguments}
    return launched(opaque, given)


def test_launch_file__the_runners_nodes_packages_and_executables(stub_launch, tmp_path):
    nodes = launch_with(stub_launch, tmp_path / "runs", "1")
    started = [(n.kwargs["package"], n.kwargs["executable"], n.kwargs["name"]) for n in nodes]
    assert started == [(n.package, n.executable, n.name) for n in DEFAULT_NODES]
    for spec in NODES:  # the console script launch starts runs the module the runner runs
        assert console_scripts(spec.package)[spec.executable] == spec.module


def test_launch_file__w_workers_in_their_namespaces_with_the_runners_config(stub_launch, tmp_path):
    nodes = launch_with(stub_launch, tmp_path / "runs", "3")
    (run,) = list((tmp_path / "runs").iterdir())
    pairs = [(n.kwargs["name"], n.kwargs.get("namespace", "/")) for n in nodes]
    expected = [("asv_recorder", "/")]
    for i in range(3):
        expected += [("asv_simulator", f"/worker_{i}"), ("asv_mpc_controller", f"/worker_{i}")]
    assert pairs == [*expected, ("asv_learner", "/")]
    params = read_params_file(run / "config.yaml")
    assert params["asv_mission"]["workers"] == 3
    assert params["asv_learner"]["workers"] == [f"/worker_{i}" for i in range(3)]
    assert params["asv_recorder"]["workers"] == params["asv_learner"]["workers"]
    assert params["asv_foxglove_bridge"]["workers"] == params["asv_learner"]["workers"]


@pytest.mark.parametrize("workers", ["1", "2"])
def test_launch_file__live_true__the_bridge_after_the_recorder_and_the_runs_layout(
    stub_launch, tmp_path, capsys, workers
):
    nodes = launch_with(stub_launch, tmp_path / "runs", workers, live="true")
    names = [(n.kwargs["name"], n.kwargs.get("namespace", "/")) for n in nodes]
    assert names[:2] == [("asv_recorder", "/"), ("asv_foxglove_bridge", "/")]
    bridge = nodes[1]
    assert (bridge.kwargs["package"], bridge.kwargs["executable"]) == (
        "asv_live",
        "foxglove_bridge",
    )
    (run,) = list((tmp_path / "runs").iterdir())
    assert read_params_file(run / "config.yaml")["asv_mission"]["live"] is True
    layout = json.loads((run / "foxglove_layout.json").read_text())
    odom = "/odom" if workers == "1" else "/worker_1/odom"
    assert odom in layout["configById"]["3D!asv_map"]["topics"]
    assert "live view: open ws://127.0.0.1:8765 in Foxglove" in capsys.readouterr().out
    assert launch_with(stub_launch, tmp_path / "off", "1", live="false")[1].kwargs["name"] != (
        "asv_foxglove_bridge"
    )


def test_launch_file__runs_the_nodes_with_the_runners_config_yaml(stub_launch, tmp_path):
    description = stub_launch.generate_launch_description()
    actions = description.args[0]
    names = [type(a).__name__ for a in actions]
    assert names[0] == "SetEnvironmentVariable"
    assert actions[0].args == ("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    declared = {
        a.args[0]: a.kwargs["default_value"]
        for a in actions
        if type(a).__name__ == "DeclareLaunchArgument"
    }
    assert declared["preset"] == "quick"
    assert declared["workers"] == "0"  # the config's W (0: the machine's core count)
    opaque = next(a for a in actions if type(a).__name__ == "OpaqueFunction")
    # one worker: the single stack in the root namespace, as the runner starts it
    nodes = launched(opaque, {**declared, "workers": "1", "runs_dir": str(tmp_path / "runs")})
    assert [n.kwargs["name"] for n in nodes] == [n.name for n in DEFAULT_NODES]
    assert {n.kwargs.get("namespace", "/") for n in nodes} == {"/"}
    (run,) = list((tmp_path / "runs").iterdir())
    config = run / "config.yaml"
    for node in nodes:
        assert node.kwargs["parameters"] == [str(config)]
    params = read_params_file(config)
    assert params["asv_mission"]["preset"] == "quick"
    assert params["asv_recorder"]["run_dir"] == str(run / "episodes")
    assert params["asv_learner"]["checkpoint_path"] == str(run / "checkpoint.json")
    learner = nodes[-1]
    assert type(learner.kwargs["on_exit"]).__name__ == "Shutdown"
