"""System-test fixtures: a probe node that watches the stack's topics and drives resets; the
stack's nodes as processes; a CPU hog for the load runs.

Load runs: a test that takes the ``load`` fixture runs once on the machine as it is ("idle",
whatever else runs on it) and, if marked ``@pytest.mark.hog_runs(n)``, ``n`` more times with a
CPU hog started by the fixture ("cpu-hog-1", ...): one busy-looping process per core, for at
most ``HOG_LIMIT`` s, stopped by PID when the test ends. With ``ASV_LOAD_REPEATS=N`` in the
environment every such test runs N times under the hog instead (docs/usage.md "Load tests")."""

from __future__ import annotations

import json
import os
import re
import subprocess
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml
from rcl_interfaces.msg import ParameterEvent
from rcl_interfaces.srv import SetParameters
from rclpy.node import Node
from rclpy.parameter import Parameter, parameter_value_to_python
from rclpy.qos import (
    qos_profile_parameter_events,
)

from asv_bringup.process_group import exit_with_parent
from asv_common.qos import reliable_qos
from asv_common.repeats import RepeatFilter
from asv_mpc_controller.theta import THETA
from asv_msgs.msg import LearningUpdate, PolicySensitivity, ThrusterCommand, VesselState
from asv_msgs.srv import ResetEpisode


class Probe(Node):
    """Records every VesselState, ThrusterCommand, PolicySensitivity and LearningUpdate, and
    the controller's theta parameter events; calls reset_episode and set_parameters.

    Like every consumer of the stack, it keeps an exact repeat of a stream's last message
    (the stack resends what a subscriber may have missed, ``asv_common.repeats``) once:
    ``repeats`` counts them per topic. A message of an (episode, step) already held with
    another content is kept, and shows up as a duplicate step in the tests' checks."""

    CONTROLLER = "/asv_mpc_controller"

    def __init__(self, context: Any) -> None:
        super().__init__("system_probe", context=context)
        self.lock = threading.Lock()
        self.states: list[VesselState] = []
        self.commands: list[ThrusterCommand] = []
        self.sensitivities: list[PolicySensitivity] = []
        self.updates: list[LearningUpdate] = []
        self.theta_events: list[tuple[float, dict[str, list[float]]]] = []  # (monotonic, set)
        self._repeats = RepeatFilter()
        self.create_subscription(
            LearningUpdate,
            "learning_update",
            self._add(self.updates),
            reliable_qos(100, latched=True),
        )
        self.create_subscription(
            ParameterEvent,
            "/parameter_events",
            self._on_parameter_event,
            qos_profile_parameter_events,
        )
        self.set_client = self.create_client(SetParameters, f"{self.CONTROLLER}/set_parameters")
        streams = (
            ("vessel_state", VesselState, self.states),
            ("thruster_command", ThrusterCommand, self.commands),
            ("policy_sensitivity", PolicySensitivity, self.sensitivities),
        )
        self._stream_subs = {
            topic: self.create_subscription(
                msg_type, topic, self._add_unique(topic, store), reliable_qos(1000)
            )
            for topic, msg_type, store in streams
        }
        self.reset_client = self.create_client(ResetEpisode, "reset_episode")

    def _add(self, store: list) -> Callable[[Any], None]:
        def callback(msg: Any) -> None:
            with self.lock:
                store.append(msg)

        return callback

    def _add_unique(self, topic: str, store: list) -> Callable[[Any], None]:
        def callback(msg: Any) -> None:
            with self.lock:
                if not self._repeats.is_repeat(topic, msg.episode, msg.step, msg):
                    store.append(msg)

        return callback

    @property
    def repeats(self) -> dict[str, int]:
        """Exact repeats received per topic (kept once)."""
        with self.lock:
            return dict(self._repeats.repeats)

    def _on_parameter_event(self, msg: ParameterEvent) -> None:
        if msg.node != self.CONTROLLER:
            return
        names = THETA.slices()
        changed = {
            p.name: list(parameter_value_to_python(p.value))
            for p in [*msg.new_parameters, *msg.changed_parameters]
            if p.name in names
        }
        if changed:
            with self.lock:
                self.theta_events.append((time.monotonic(), changed))

    def set_controller(self, wait_until: Callable[..., bool], *params: Parameter) -> list:
        """SetParameters on the controller; the results (one per parameter)."""
        assert wait_until(self.set_client.service_is_ready, timeout=30.0), "no set_parameters"
        request = SetParameters.Request(parameters=[p.to_parameter_msg() for p in params])
        future = self.set_client.call_async(request)
        assert wait_until(future.done, timeout=10.0), "no set_parameters response"
        return list(future.result().results)

    def matched_publishers(self, topic: str) -> int:
        """Publishers matched with the probe's own subscription of ``topic`` (a publisher seen
        in the graph may not be matched yet; only a matched one delivers)."""
        return self._stream_subs[topic].get_publisher_count()

    def sees(self, *topics: str) -> bool:
        """Every one of ``topics`` (default: state, command, sensitivity) has a publisher
        matched with the probe's subscription: what the probe needs to observe them."""
        return all(self.matched_publishers(t) >= 1 for t in topics or self._stream_subs)

    def snapshot(self) -> tuple[list, list, list]:
        with self.lock:
            return list(self.states), list(self.commands), list(self.sensitivities)

    def reset(self, wait_until: Callable[..., bool], seed: int = 0, attempts: int = 5) -> Any:
        """reset_episode with retries (a cross-process response can be lost under load)."""
        assert wait_until(self.reset_client.service_is_ready, timeout=30.0), "no reset_episode"
        request = ResetEpisode.Request(use_default_initial_state=True, seed=seed)
        for _ in range(attempts):
            future = self.reset_client.call_async(request)
            if wait_until(future.done, timeout=5.0):
                return future.result()
            self.reset_client.remove_pending_request(future)
        raise AssertionError("no reset_episode response")

    def episode_states(self, episode: int) -> list[VesselState]:
        return [m for m in self.snapshot()[0] if m.episode == episode]


def steps_of(messages: list, episode: int) -> list[int]:
    return [m.step for m in messages if m.episode == episode]


@pytest.fixture
def probe(ros_context: Any, spin: Callable[..., Any]) -> Probe:
    """A spinning Probe on the test's context (destroyed by the spin fixture)."""
    node = Probe(ros_context)
    spin(node)
    return node


@pytest.fixture
def steps() -> Callable[[list, int], list[int]]:
    return steps_of


# --- stacks of node processes -----------------------------------------------------------------
NODE_MODULES = {
    "asv_simulator": "asv_sim.simulator_node",
    "asv_mpc_controller": "asv_mpc_controller.controller_node",
    "asv_learner": "asv_learner.learner_node",
    "asv_recorder": "asv_recording.recorder_node",
}


def params_file(path: Path, node: str, params: dict[str, Any], key: str | None = None) -> Path:
    """Write a ``--params-file`` YAML with one section for ``node`` (under ``key``, e.g.
    ``/**/node`` for a node in a namespace: a plain key applies to the root one only)."""
    path.write_text(yaml.safe_dump({key or node: {"ros__parameters": params}}))
    return path


def scenario_file(path: Path, **fields: Any) -> str:
    """A scenario YAML overriding ``fields`` of the shipped default scenario."""
    path.write_text(yaml.safe_dump(fields))
    return str(path)


class Stack:
    """Starts the stack's nodes as OS processes (through the root ``ros_process`` fixture, so
    each is stopped by its PID after the test), one log file per start."""

    def __init__(self, ros_process: Callable[..., subprocess.Popen], folder: Path) -> None:
        self._ros_process = ros_process
        self.folder = folder
        self.procs: dict[str, subprocess.Popen] = {}
        self.logs: dict[str, Path] = {}
        self._starts: Counter[str] = Counter()

    def start(self, node: str, namespace: str | None = None, **params: Any) -> subprocess.Popen:
        """Start ``node`` (a key of NODE_MODULES) with ``params`` in its params file, in
        ``namespace`` if given (``-r __ns:=``; then known as ``<namespace>/<node>``, e.g.
        ``/worker_1/asv_simulator``, in ``procs`` and ``logs``)."""
        key = node if namespace is None else f"{namespace}/{node}"
        self._starts[key] += 1
        tag = f"{key.strip('/').replace('/', '.')}-{self._starts[key]}"
        section = None if namespace is None else f"/**/{node}"
        pfile = params_file(self.folder / f"{tag}.yaml", node, params, section)
        log_path = self.folder / f"{tag}.log"
        remap = [] if namespace is None else ["-r", f"__ns:={namespace}"]
        with open(log_path, "w") as log:  # the child keeps its own descriptor
            proc = self._ros_process(
                "-m",
                NODE_MODULES[node],
                "--ros-args",
                "--params-file",
                str(pfile),
                *remap,
                stdout=log,
                stderr=subprocess.STDOUT,
            )
        self.procs[key], self.logs[key] = proc, log_path
        return proc

    def log(self, node: str, tail: int = 3000) -> str:
        """The newest start's output of ``node`` (its last ``tail`` characters)."""
        return self.logs[node].read_text(errors="replace")[-tail:]

    def wait_log(self, node: str, *patterns: str, timeout: float = 60.0) -> None:
        """Wait until the newest start's output of ``node`` matches every regex of
        ``patterns`` (what a node prints when something happened: it is up, a subscription
        matched); fails with the logs otherwise, or at once if the process exited."""
        deadline = time.monotonic() + timeout
        while True:
            text = self.logs[node].read_text(errors="replace")
            missing = [p for p in patterns if not re.search(p, text)]
            if not missing:
                return
            exited = self.procs[node].poll() is not None
            if exited or time.monotonic() > deadline:
                state = "exited" if exited else f"not within {timeout} s"
                raise AssertionError(f"{node}: {missing} {state}:\n{self.logs_text()}")
            time.sleep(0.05)

    def logs_text(self) -> str:
        return "\n".join(f"--- {n}:\n{self.log(n, 1500)}" for n in self.logs)


@pytest.fixture
def stack(ros_process: Callable[..., subprocess.Popen], tmp_path: Path) -> Stack:
    return Stack(ros_process, tmp_path)


@pytest.fixture
def make_scenario(tmp_path: Path) -> Callable[..., str]:
    """``make_scenario(**fields) -> path``: a scenario YAML overriding the default's fields."""
    count = Counter[str]()

    def make(**fields: Any) -> str:
        count["n"] += 1
        return scenario_file(tmp_path / f"scenario-{count['n']}.yaml", **fields)

    return make


# --- recordings -------------------------------------------------------------------------------
EPISODE_TOPICS = ("/vessel_state", "/thruster_command", "/policy_sensitivity")


def rosbags_messages(path: Path) -> dict[str, list[Any]]:
    """Every message of an MCAP file decoded by the independent ``rosbags`` reader."""
    from rosbags.highlevel import AnyReader

    out: dict[str, list[Any]] = {}
    with AnyReader([path]) as reader:
        for connection in reader.connections:
            out.setdefault(connection.topic, [])
        for connection, _, raw in reader.messages():
            out[connection.topic].append(reader.deserialize(raw, connection.msgtype))
    return out


def assert_recorded_as_probed(run_dir: Path, probe: Probe, episodes: list[int]) -> dict:
    """The recorder's files of ``episodes`` decode with rosbags and hold exactly what the
    probe received (same counts, steps and values, no gap, repeat, late, lost message or
    error); returns recording.json."""
    summary = json.loads((run_dir / "recording.json").read_text())
    states, commands, sens = probe.snapshot()
    for ep in episodes:
        seen = {
            topic: [m for m in msgs if m.episode == ep]
            for topic, msgs in zip(EPISODE_TOPICS, (states, commands, sens), strict=True)
        }
        entry = summary["episodes"][str(ep)]
        assert entry["closed"] and entry["done_recorded"], entry
        assert entry["step_gaps"] == entry["step_repeats"] == entry["late_written_apart"] == {}
        got = rosbags_messages(run_dir / entry["file"])
        counts = {topic: len(msgs) for topic, msgs in seen.items()}
        recorded = {topic: len(msgs) for topic, msgs in got.items() if topic in EPISODE_TOPICS}
        assert recorded == counts == entry["counts"]
        # the standard view topics beside them (docs/standard-topics.md), as counted
        view = {topic: len(msgs) for topic, msgs in got.items() if topic not in EPISODE_TOPICS}
        assert view == entry["view_counts"]
        for topic in EPISODE_TOPICS:
            assert [m.step for m in got[topic]] == [m.step for m in seen[topic]], topic
        for bag, mine in zip(got["/vessel_state"], seen["/vessel_state"], strict=True):
            assert list(bag.eta) == list(mine.eta) and bag.stage_cost == mine.stage_cost
        for bag, mine in zip(got["/policy_sensitivity"], seen["/policy_sensitivity"], strict=True):
            assert np.array_equal(bag.policy_sensitivity, mine.policy_sensitivity, equal_nan=True)
    assert summary["late_written_apart"] == summary["lost_in_middleware"] == {}, summary
    assert summary["errors"] == {}, summary
    return summary


@pytest.fixture
def recorded_as_probed() -> Callable[[Path, Probe, list[int]], dict]:
    return assert_recorded_as_probed


@pytest.fixture
def read_bag() -> Callable[[Path], dict[str, list[Any]]]:
    return rosbags_messages


# --- load --------------------------------------------------------------------------------------
HOG_LIMIT = 900.0  # s: a hog process ends by itself after this, whatever happens to the test
HOG = (
    "import sys, time\n"
    "end = time.monotonic() + float(sys.argv[1])\n"
    "while time.monotonic() < end:\n"
    "    pass\n"
)


def load_repeats() -> int:
    """ASV_LOAD_REPEATS: how many runs under the CPU hog each load test makes (0: default)."""
    text = os.environ.get("ASV_LOAD_REPEATS", "").strip()
    try:
        repeats = int(text or 0)
    except ValueError:
        raise pytest.UsageError(f"ASV_LOAD_REPEATS must be a whole number, got {text!r}") from None
    if repeats < 0:
        raise pytest.UsageError(f"ASV_LOAD_REPEATS must be >= 0, got {repeats}")
    return repeats


def pytest_generate_tests(metafunc: pytest.Metafunc) -> None:
    if "load" not in metafunc.fixturenames:
        return
    repeats = load_repeats()
    if repeats:
        runs = [f"cpu-hog-{i}" for i in range(1, repeats + 1)]
    else:
        marker = metafunc.definition.get_closest_marker("hog_runs")
        hog_runs = int(marker.args[0]) if marker else 0
        runs = ["idle", *(f"cpu-hog-{i}" for i in range(1, hog_runs + 1))]
    metafunc.parametrize("load", runs, indirect=True)


class CpuHog:
    """One busy-looping process per core (bounded to ``seconds``); ``stop()`` by PID."""

    def __init__(self, seconds: float = HOG_LIMIT) -> None:
        self.procs = [
            subprocess.Popen(
                [sys.executable, "-c", HOG, str(seconds)],
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                preexec_fn=exit_with_parent(),
            )
            for _ in range(os.cpu_count() or 1)
        ]

    def running(self) -> bool:
        return all(p.poll() is None for p in self.procs)

    def stop(self) -> None:
        for p in self.procs:
            if p.poll() is None:
                p.kill()
            p.wait(timeout=10.0)


@pytest.fixture
def load(request: pytest.FixtureRequest) -> Any:
    """The machine's load for this run of the test: "idle" (as it is) or "cpu-hog-N"."""
    if not request.param.startswith("cpu-hog"):
        yield request.param
        return
    hog = CpuHog()
    try:
        yield request.param
        assert hog.running(), "the CPU hog ended before the test did"
    finally:
        hog.stop()
        print(f"\n{request.param}: load average {os.getloadavg()} ({os.cpu_count()} cores)")
