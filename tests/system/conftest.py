"""System-test fixtures: a probe node that watches the stack's topics and drives resets."""

from __future__ import annotations

import json
import subprocess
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

from asv_mpc_controller.theta import THETA
from asv_msgs.msg import LearningUpdate, PolicySensitivity, ThrusterCommand, VesselState
from asv_msgs.srv import ResetEpisode
from asv_sim.qos import reliable_qos


class Probe(Node):
    """Records every VesselState, ThrusterCommand, PolicySensitivity and LearningUpdate, and
    the controller's theta parameter events; calls reset_episode and set_parameters."""

    CONTROLLER = "/asv_mpc_controller"

    def __init__(self, context: Any) -> None:
        super().__init__("system_probe", context=context)
        self.lock = threading.Lock()
        self.states: list[VesselState] = []
        self.commands: list[ThrusterCommand] = []
        self.sensitivities: list[PolicySensitivity] = []
        self.updates: list[LearningUpdate] = []
        self.theta_events: list[tuple[float, dict[str, list[float]]]] = []  # (monotonic, set)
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
        self._stream_subs = {
            "vessel_state": self.create_subscription(
                VesselState, "vessel_state", self._add(self.states), reliable_qos(1000)
            ),
            "thruster_command": self.create_subscription(
                ThrusterCommand, "thruster_command", self._add(self.commands), reliable_qos(1000)
            ),
            "policy_sensitivity": self.create_subscription(
                PolicySensitivity,
                "policy_sensitivity",
                self._add(self.sensitivities),
                reliable_qos(1000),
            ),
        }
        self.reset_client = self.create_client(ResetEpisode, "reset_episode")

    def _add(self, store: list) -> Callable[[Any], None]:
        def callback(msg: Any) -> None:
            with self.lock:
                store.append(msg)

        return callback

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
    "asv_recorder": "asv_bringup.recorder_node",
}


def params_file(path: Path, node: str, params: dict[str, Any]) -> Path:
    """Write a ``--params-file`` YAML with one section for ``node``."""
    path.write_text(yaml.safe_dump({node: {"ros__parameters": params}}))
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

    def start(self, node: str, **params: Any) -> subprocess.Popen:
        """Start ``node`` (a key of NODE_MODULES) with ``params`` in its params file."""
        self._starts[node] += 1
        tag = f"{node}-{self._starts[node]}"
        pfile = params_file(self.folder / f"{tag}.yaml", node, params)
        log_path = self.folder / f"{tag}.log"
        with open(log_path, "w") as log:  # the child keeps its own descriptor
            proc = self._ros_process(
                "-m",
                NODE_MODULES[node],
                "--ros-args",
                "--params-file",
                str(pfile),
                stdout=log,
                stderr=subprocess.STDOUT,
            )
        self.procs[node], self.logs[node] = proc, log_path
        return proc

    def log(self, node: str, tail: int = 3000) -> str:
        """The newest start's output of ``node`` (its last ``tail`` characters)."""
        return self.logs[node].read_text(errors="replace")[-tail:]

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
        assert entry["step_gaps"] == entry["step_repeats"] == entry["late_not_written"] == {}
        got = rosbags_messages(run_dir / entry["file"])
        counts = {topic: len(msgs) for topic, msgs in seen.items()}
        assert {topic: len(msgs) for topic, msgs in got.items()} == counts == entry["counts"]
        for topic in EPISODE_TOPICS:
            assert [m.step for m in got[topic]] == [m.step for m in seen[topic]], topic
        for bag, mine in zip(got["/vessel_state"], seen["/vessel_state"], strict=True):
            assert list(bag.eta) == list(mine.eta) and bag.stage_cost == mine.stage_cost
        for bag, mine in zip(got["/policy_sensitivity"], seen["/policy_sensitivity"], strict=True):
            assert np.array_equal(bag.policy_sensitivity, mine.policy_sensitivity, equal_nan=True)
    assert summary["late_not_written"] == summary["lost_in_middleware"] == {}, summary
    assert summary["errors"] == {}, summary
    return summary


@pytest.fixture
def recorded_as_probed() -> Callable[[Path, Probe, list[int]], dict]:
    return assert_recorded_as_probed


@pytest.fixture
def read_bag() -> Callable[[Path], dict[str, list[Any]]]:
    return rosbags_messages
