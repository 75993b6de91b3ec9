"""launch/mission.launch.py starts the runner's nodes (``presets.NODES``) with its parameter file,
and brings the managed ones up with the runner's bring-up: the bring-up executable
(``asv_bringup.bring_up``, tested against real nodes in test_bring_up.py) started beside them,
and what follows on its exit; no OnStateTransition / ChangeState chain.

launch / launch_ros are not installable here: the file is run against stand-in ``launch``
modules that record what it asks for (importing anything else fails); the bring-up is played
through by calling its event handlers as launch would, with the events a real run emits (the
bring-up's output and exit), and its wait for the ROS graph is run (its coroutine) against a
stand-in graph."""

from __future__ import annotations

import asyncio
import importlib.util
import json
import re
import sys
import types
from pathlib import Path

import pytest
import yaml

from asv_bringup import bring_up, mission, mission_prepare
from asv_bringup.params_file import read_params_file
from asv_bringup.presets import COMPOSED_WORKER, MANAGED_NODES, NODES, preset_names
from asv_common.workers import join_name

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


STUBS = {  # module -> the names the launch file may import from it (no TimerAction, no
    # lifecycle events: launch_ros.event_handlers.OnStateTransition, EmitEvent(ChangeState))
    "launch": ["LaunchDescription"],
    "launch.actions": [
        "DeclareLaunchArgument", "LogInfo", "OpaqueCoroutine", "OpaqueFunction",
        "RegisterEventHandler", "SetEnvironmentVariable", "Shutdown",
    ],
    "launch.event_handlers": ["OnExecutionComplete", "OnProcessExit", "OnProcessIO"],
    "launch_ros": [],
    "launch_ros.actions": ["Node"],
    "launch_ros.ros_adapters": [],  # get_ros_node: the test context's graph (below)
}  # fmt: skip
NODE_ACTIONS = ("Node",)
#: the bring-up executable's console script (asv_bringup.bring_up)
BRING_UP = ("asv_bringup", "bring_up")


@pytest.fixture
def stub_launch(monkeypatch):
    for name, members in STUBS.items():
        module = types.ModuleType(name)
        for member in members:
            setattr(module, member, type(member, (Recorder,), {}))
        monkeypatch.setitem(sys.modules, name, module)
    sys.modules["launch_ros.ros_adapters"].get_ros_node = lambda context: context.graph
    spec = importlib.util.spec_from_file_location("mission_launch", LAUNCH_FILE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


class Graph:
    """The ROS graph as launch_ros's node sees it (what ``mission_graph.graph_missing`` asks):
    empty until ``ready_after`` looks, then every endpoint of the bring-up there."""

    def __init__(self, namespaces: list[str], ready_after: int = 0) -> None:
        self.namespaces, self.looks, self.ready_after = namespaces, 0, ready_after

    @property
    def ready(self) -> bool:
        return self.looks > self.ready_after

    def get_service_names_and_types(self) -> list:
        self.looks += 1  # graph_missing asks for the services once per look
        if not self.ready:
            return []
        return [
            (join_name(ns, "reset_episode"), ["asv_msgs/srv/ResetEpisode"])
            for ns in self.namespaces
        ]

    def get_subscriptions_info_by_topic(self, topic: str) -> list:
        if not self.ready:
            return []
        namespace = topic.rsplit("/", 1)[0] or "/"  # the controller's: <ns>/vessel_state
        return [
            types.SimpleNamespace(node_name=name, node_namespace=ns)
            for name, ns in (
                ("asv_recorder", "/"),
                ("asv_mpc_controller", namespace),
                ("asv_foxglove_bridge", "/"),
            )
        ]


class Launch:
    """What the OpaqueFunction asks for, and the bring-up played through its handlers."""

    def __init__(self, actions: list) -> None:
        self.actions = actions
        processes = [a for a in actions if type(a).__name__ in NODE_ACTIONS]
        (self.bring_up_action,) = [a for a in processes if executable(a) == BRING_UP]
        self.nodes = [a for a in processes if a is not self.bring_up_action]
        self.handlers = [a.args[0] for a in actions if type(a).__name__ == "RegisterEventHandler"]
        self.managed = {
            f"{n.kwargs.get('namespace', '').rstrip('/')}/{n.kwargs['name']}": n
            for n in self.nodes
            if {"autostart": False} in n.kwargs["parameters"]
        }
        self.recorder = next(n for n in self.nodes if n.kwargs["name"] == "asv_recorder")
        namespaces = sorted({n.kwargs.get("namespace", "/") for n in self.managed.values()})
        self.graph = Graph(namespaces)

    def of(self, kind: str, target) -> list:
        return [
            h
            for h in self.handlers
            if type(h).__name__ == kind and h.kwargs["target_action"] is target
        ]

    def output(self, node, text: bytes) -> list:
        """The process printed ``text`` on stderr: what its handlers ask for."""
        out = []
        for handler in self.of("OnProcessIO", node):
            out += handler.kwargs["on_stderr"](types.SimpleNamespace(text=text)) or []
        return out

    def exited(self, node, returncode: int = 1, shutting_down: bool = False) -> list:
        """The node's process exited: what its handlers ask for."""
        (handler,) = self.of("OnProcessExit", node)
        context = types.SimpleNamespace(is_shutdown=shutting_down)
        event = types.SimpleNamespace(returncode=returncode)
        return handler.kwargs["on_exit"](event, context) or []

    def graph_wait(self, actions: list) -> list:
        """Run the graph wait among ``actions`` (its coroutine, then its completion handler)
        on ``self.graph``: what it asks for."""
        (wait,) = [a for a in actions if type(a).__name__ == "OpaqueCoroutine"]
        context = types.SimpleNamespace(graph=self.graph, is_shutdown=False)
        asyncio.run(wait.kwargs["coroutine"](context))
        (handler,) = self.of("OnExecutionComplete", wait)
        return handler.kwargs["on_completion"](types.SimpleNamespace(action=wait), context) or []

    def bring_up(self) -> list:
        """Every event of a good start: the bring-up executable prints its phases and exits
        0, the graph is there; the learner's action."""
        assert self.output(self.bring_up_action, b"configured /a in 1.0 s\n") == []
        started = self.exited(self.bring_up_action, returncode=0)
        started += self.graph_wait(started)
        return [a for a in started if type(a).__name__ in NODE_ACTIONS]


def executable(action) -> tuple[str, str]:
    return action.kwargs["package"], action.kwargs["executable"]


def launched(opaque, configurations: dict) -> list:
    """The node actions the launch file asks for, the learner's last (started by the
    bring-up's events)."""
    launch = Launch(
        opaque.kwargs["function"](types.SimpleNamespace(launch_configurations=configurations))
    )
    return launch.nodes + launch.bring_up()


def launch_of(stub_launch, runs_dir: Path, workers: str, **arguments: str) -> Launch:
    """The launch file run with its declared defaults and these values."""
    actions = stub_launch.generate_launch_description().args[0]
    declared = {
        a.args[0]: a.kwargs["default_value"]
        for a in actions
        if type(a).__name__ == "DeclareLaunchArgument"
    }
    opaque = next(a for a in actions if type(a).__name__ == "OpaqueFunction")
    configurations = {**declared, "workers": workers, "runs_dir": str(runs_dir), **arguments}
    return Launch(
        opaque.kwargs["function"](types.SimpleNamespace(launch_configurations=configurations))
    )


def launch_with(stub_launch, runs_dir: Path, workers: str, **arguments: str) -> list:
    """The node actions of the launch file run with its declared defaults and these values."""
    launch = launch_of(stub_launch, runs_dir, workers, **arguments)
    return launch.nodes + launch.bring_up()


def test_launch_file__the_runners_nodes_packages_and_executables(stub_launch, tmp_path):
    nodes = launch_with(stub_launch, tmp_path / "runs", "1")
    started = [(n.kwargs["package"], n.kwargs["executable"], n.kwargs["name"]) for n in nodes]
    assert started == [(n.package, n.executable, n.name) for n in DEFAULT_NODES]
    for spec in NODES:  # the console script launch starts runs the module the runner runs
        assert console_scripts(spec.package)[spec.executable] == spec.module


def test_launch_file__compose_workers__refused_and_the_worker_script_is_the_runners(
    stub_launch, tmp_path
):
    config = tmp_path / "composed.yaml"
    config.write_text(
        yaml.safe_dump({"asv_mission": {"ros__parameters": {"compose_workers": True}}})
    )
    with pytest.raises(RuntimeError, match="compose_workers: the launch file starts each node"):
        launch_with(stub_launch, tmp_path / "runs", "2", config=str(config))
    script = console_scripts(COMPOSED_WORKER.package)[COMPOSED_WORKER.executable]
    assert script == COMPOSED_WORKER.module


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
        managed = node.kwargs["name"] in {spec.name for spec in MANAGED_NODES}
        expected = [str(config), {"autostart": False}] if managed else [str(config)]
        assert node.kwargs["parameters"] == expected, node.kwargs["name"]
    params = read_params_file(config)
    assert params["asv_mission"]["preset"] == "quick"
    assert params["asv_recorder"]["run_dir"] == str(run / "episodes")
    assert params["asv_learner"]["checkpoint_path"] == str(run / "checkpoint.json")
    learner = nodes[-1]
    assert type(learner.kwargs["on_exit"]).__name__ == "Shutdown"


def test_launch_file__managed_bring_up__the_runners_bring_up_executable(stub_launch, tmp_path):
    """The managed nodes start unconfigured beside the bring-up executable, which is given
    their names and the start-up timeout; the learner once it exited 0 and the recorder
    records. No timer, no lifecycle event handler, no ChangeState."""
    text = LAUNCH_FILE.read_text()
    for gone in ("TimerAction", "OnStateTransition", "ChangeState", "EmitEvent", "LifecycleNode"):
        assert gone not in text, gone
    launch = launch_of(stub_launch, tmp_path / "runs", "2")
    assert {type(h).__name__ for h in launch.handlers} == {
        "OnProcessIO", "OnProcessExit", "OnExecutionComplete",
    }  # fmt: skip
    assert sorted(launch.managed) == sorted(
        f"/worker_{i}/{n}" for i in range(2) for n in ("asv_simulator", "asv_mpc_controller")
    )
    assert [n.kwargs["name"] for n in launch.nodes if n not in launch.managed.values()] == [
        "asv_recorder"
    ]  # the learner is not started with the others
    # the bring-up: this package's console script of asv_bringup.bring_up, started after the
    # nodes it brings up, with their names and the config's startup_timeout
    action = launch.bring_up_action
    assert console_scripts("asv_bringup")[BRING_UP[1]] == bring_up.__name__
    assert launch.actions.index(action) > max(launch.actions.index(n) for n in launch.nodes)
    args = bring_up.parse_args(action.kwargs["arguments"])  # what the executable reads
    assert args.nodes == list(launch.managed)
    (run,) = list((tmp_path / "runs").iterdir())
    assert args.timeout == read_params_file(run / "config.yaml")["asv_mission"]["startup_timeout"]
    # its progress and a clean exit: the graph first, then the learner
    up = launch.exited(action, returncode=0)
    assert [a for a in up if type(a).__name__ in NODE_ACTIONS] == []
    launch.graph.ready_after = 3  # the recorder subscribes a little later
    started = launch.graph_wait(up)
    assert launch.graph.looks == 4  # waited for it, looking at the graph
    (learner,) = [a for a in started if type(a).__name__ in NODE_ACTIONS]
    assert learner.kwargs["name"] == "asv_learner" and type(learner).__name__ == "Node"


def test_launch_file__a_configure_failure_shuts_down_with_the_nodes_reason(stub_launch, tmp_path):
    """The reason is the one the bring-up executable printed (its failure line, read back with
    ``bring_up.failure_in_output``, also when it arrives in pieces): the runner's wording."""
    launch = launch_of(stub_launch, tmp_path / "runs", "1")
    action = launch.bring_up_action
    reason = "bring-up stopped: /asv_mpc_controller failed to configure: bad.yaml: radius missing"
    line = (bring_up.failure_line(reason) + "\n").encode()
    log = b"[WARN] [1.0] [asv_bring_up]: /asv_mpc_controller: no outcome of configure after 3 s\n"
    assert launch.output(action, b"configured /asv_simulator in 0.4 s\n" + log) == []
    assert launch.output(action, line[:20]) == [] and launch.output(action, line[20:]) == []
    (shutdown,) = launch.exited(action, returncode=1)
    assert type(shutdown).__name__ == "Shutdown"
    assert shutdown.kwargs["reason"] == reason
    # without a failure line (killed): its exit code
    other = launch_of(stub_launch, tmp_path / "other", "1")
    (shutdown,) = other.exited(other.bring_up_action, returncode=-9)
    assert shutdown.kwargs["reason"] == "bring-up stopped: asv_bring_up exited with code -9"
    # stopped by the launch's own shutdown: nothing more asked for
    assert launch.exited(action, returncode=130, shutting_down=True) == []


# --- issue 26, item 6: the graph, not a log line; a node that exits ends it; every preset ---
def test_launch_file__preset_argument__choices_from_the_presets_module(stub_launch):
    actions = stub_launch.generate_launch_description().args[0]
    (preset,) = [
        a for a in actions if type(a).__name__ == "DeclareLaunchArgument" and a.args[0] == "preset"
    ]
    assert preset.kwargs["choices"] == preset_names()
    assert {"quick", "parameter_space", "paper", "paper_whitened"} <= set(preset.kwargs["choices"])
    assert preset.kwargs["default_value"] == mission_prepare.DEFAULT_PRESET
    # the runner's --preset takes the same names
    with pytest.raises(SystemExit):
        mission.parse_args(["--preset", "nonexistent"])
    assert mission.parse_args(["--preset", "paper_whitened"]).preset == "paper_whitened"


def test_launch_file__no_log_line_is_waited_for__the_graph_is(stub_launch, tmp_path):
    """The recorder's output is not read at all (any RCUTILS_CONSOLE_OUTPUT_FORMAT works);
    the learner waits for the graph the runner waits for (``mission_graph.graph_missing``)."""
    text = LAUNCH_FILE.read_text()
    assert "RECORDER_READY" not in text and "]: recording" not in text
    assert "graph_missing" in text
    launch = launch_of(stub_launch, tmp_path / "runs", "2")
    assert launch.of("OnProcessIO", launch.recorder) == []
    io_targets = {
        id(h.kwargs["target_action"]) for h in launch.handlers if type(h).__name__ == "OnProcessIO"
    }
    assert io_targets == {id(launch.bring_up_action)}  # only the bring-up's failure line


def test_launch_file__the_graph_never_ready__shuts_down_naming_what_is_missing(
    stub_launch, tmp_path
):
    config = tmp_path / "short.yaml"
    config.write_text(
        yaml.safe_dump({"asv_mission": {"ros__parameters": {"startup_timeout": 0.3}}})
    )
    launch = launch_of(stub_launch, tmp_path / "runs", "1", config=str(config))
    assert bring_up.parse_args(launch.bring_up_action.kwargs["arguments"]).timeout == 0.3
    up = launch.exited(launch.bring_up_action, returncode=0)
    launch.graph.ready_after = 10**6  # the recorder never subscribes
    (shutdown,) = launch.graph_wait(up)
    assert type(shutdown).__name__ == "Shutdown"
    reason = shutdown.kwargs["reason"]
    assert reason.startswith("startup: still waiting for asv_recorder on /vessel_state"), reason
    assert "/asv_simulator's /reset_episode service" in reason


def test_launch_file__a_node_that_exits_in_bring_up_ends_the_launch(stub_launch, tmp_path):
    launch = launch_of(stub_launch, tmp_path / "runs", "2")
    simulator = launch.managed["/worker_1/asv_simulator"]
    (shutdown,) = launch.exited(simulator, returncode=-11)
    assert type(shutdown).__name__ == "Shutdown"
    assert shutdown.kwargs["reason"] == (
        "bring-up stopped: /worker_1/asv_simulator exited with code -11"
    )
    (shutdown,) = launch.exited(launch.recorder, returncode=1)
    assert shutdown.kwargs["reason"] == "bring-up stopped: /asv_recorder exited with code 1"
    # stopped by the launch's own shutdown: nothing more asked for
    assert launch.exited(simulator, returncode=0, shutting_down=True) == []
    assert all(launch.of("OnProcessExit", n) for n in launch.nodes)  # every node watched
    assert launch.of("OnProcessExit", launch.bring_up_action)  # and the bring-up


@pytest.mark.parametrize("workers", ["1", "2"])
def test_launch_file__a_node_that_exits_after_bring_up(stub_launch, tmp_path, workers):
    launch = launch_of(stub_launch, tmp_path / "runs", workers)
    (learner,) = launch.bring_up()
    assert learner.kwargs["name"] == "asv_learner"
    controller = launch.managed[next(n for n in launch.managed if n.endswith("asv_mpc_controller"))]
    (action,) = launch.exited(controller, returncode=1)
    if workers == "1":  # the single stack: the run cannot go on
        assert type(action).__name__ == "Shutdown"
        assert action.kwargs["reason"] == "/asv_mpc_controller exited with code 1"
    else:  # one worker lost: the learner runs its episodes on the others
        assert type(action).__name__ == "LogInfo" and "worker is lost" in action.kwargs["msg"]
    (shutdown,) = launch.exited(launch.recorder, returncode=1)
    assert shutdown.kwargs["reason"] == "/asv_recorder exited with code 1"
