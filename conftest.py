"""Shared pytest setup for every test of the repository (package tests and tests/).

Importing this file (pytest does it before collecting any test) sets, for this process and
every child it starts:

- ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``: default DDS discovery multicasts off the
  machine, which is not allowed here;
- ``ROS_LOG_DIR`` (default ``<repo>/.cache/ros_log``) and ``AMENT_PREFIX_PATH`` (default: the
  running venv);
- a session-wide ``ROS_DOMAIN_ID`` claimed for this pytest process, so a test that forgets the
  fixtures below still does not talk to other test runs on the machine.

Fixtures (use them; do not call ``rclpy.init()`` on the global context in tests):

``ros_domain_id``
    A ROS domain id (1-100) claimed for this test only: no other test of this or any concurrent
    pytest run on the machine uses it meanwhile (lock files in the temp dir). Also exported as
    ``os.environ["ROS_DOMAIN_ID"]`` during the test, for child processes.
``ros_context``
    A fresh ``rclpy.context.Context`` initialised on ``ros_domain_id``; shut down after the
    test. Create nodes with ``Node(name, context=ros_context)``.
``spin``
    ``spin(*nodes) -> executor``: spins a ``SingleThreadedExecutor`` over the nodes in a
    background thread; after the test the executor is shut down, the thread joined (the test
    fails if it does not stop) and the nodes destroyed.
``wait_until``
    ``wait_until(predicate, timeout=10.0, interval=0.01) -> bool``: polls until the predicate is
    true or the timeout passes (use with ``spin``: callbacks run in the spin thread).
``subprocess_env``
    ``subprocess_env(**extra) -> dict``: the environment for a child process: this venv's
    python first on PATH, LOCALHOST discovery, ROS_LOG_DIR, AMENT_PREFIX_PATH and the test's
    ROS_DOMAIN_ID, plus ``extra``.
``ros_process``
    ``ros_process(*args, **popen_kwargs) -> Popen``: starts ``[sys.executable, *args]`` (e.g.
    ``ros_process("-m", "asv_sim.simulator_node")``) with ``subprocess_env()``; after the test
    it is stopped by its PID (SIGINT, then SIGTERM, then SIGKILL). It gets SIGTERM if this
    pytest process dies, and the default SIGINT and SIGTERM actions whatever this process
    ignores (``asv_bringup.process_group.node_preexec``): a killed test run leaves no node
    behind.
"""

from __future__ import annotations

import contextlib
import itertools
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import IO, Any

import pytest

from asv_bringup.process_group import claim_domain_id, node_preexec

REPO_ROOT = Path(__file__).resolve().parent

os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
os.environ.setdefault("ROS_LOG_DIR", str(REPO_ROOT / ".cache" / "ros_log"))
os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)
Path(os.environ["ROS_LOG_DIR"]).mkdir(parents=True, exist_ok=True)

_domain_counter = itertools.count()


def _claim_domain_id() -> tuple[int, IO[str]]:
    """Claim a domain id no other process holds (the runner's lock files); the search start
    rotates so that consecutive tests do not reuse an id at once."""
    return claim_domain_id(start=os.getpid() * 7 + next(_domain_counter))


# Session-wide default for code that does not use the fixtures (held until the process exits).
_SESSION_DOMAIN_ID, _SESSION_DOMAIN_LOCK = _claim_domain_id()
os.environ["ROS_DOMAIN_ID"] = str(_SESSION_DOMAIN_ID)


@pytest.fixture
def ros_domain_id(monkeypatch: pytest.MonkeyPatch) -> Iterator[int]:
    domain_id, lock = _claim_domain_id()
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain_id))
    try:
        yield domain_id
    finally:
        lock.close()


@pytest.fixture
def ros_context(ros_domain_id: int) -> Iterator[Any]:
    import rclpy
    from rclpy.context import Context

    context = Context()
    rclpy.init(context=context, domain_id=ros_domain_id)
    try:
        yield context
    finally:
        rclpy.try_shutdown(context=context)


@pytest.fixture
def spin(ros_context: Any) -> Iterator[Callable[..., Any]]:
    from rclpy.executors import SingleThreadedExecutor

    started: list[tuple[Any, threading.Thread, tuple[Any, ...]]] = []

    def start(*nodes: Any) -> Any:
        executor = SingleThreadedExecutor(context=ros_context)
        for node in nodes:
            executor.add_node(node)
        thread = threading.Thread(target=executor.spin, name="ros-spin", daemon=True)
        thread.start()
        started.append((executor, thread, nodes))
        return executor

    yield start

    stuck = []
    for executor, thread, nodes in started:
        executor.shutdown(timeout_sec=5.0)
        thread.join(timeout=5.0)
        if thread.is_alive():
            stuck.append(thread.name)
        for node in nodes:
            node.destroy_node()
    assert not stuck, f"spin threads did not stop: {stuck}"


@pytest.fixture
def wait_until() -> Callable[..., bool]:
    def wait(predicate: Callable[[], bool], timeout: float = 10.0, interval: float = 0.01) -> bool:
        deadline = time.monotonic() + timeout
        while True:
            if predicate():
                return True
            if time.monotonic() >= deadline:
                return False
            time.sleep(interval)

    return wait


@pytest.fixture
def subprocess_env(ros_domain_id: int) -> Callable[..., dict[str, str]]:
    def make(**extra: str) -> dict[str, str]:
        env = dict(os.environ)
        env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        env["ROS_DOMAIN_ID"] = str(ros_domain_id)
        env["PYTHONUNBUFFERED"] = "1"
        env.update(extra)
        return env

    return make


def _stop(process: subprocess.Popen[Any]) -> None:
    for sig, grace in ((signal.SIGINT, 5.0), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
        if process.poll() is not None:
            return
        with contextlib.suppress(ProcessLookupError):
            process.send_signal(sig)
        with contextlib.suppress(subprocess.TimeoutExpired):
            process.wait(timeout=grace)


@pytest.fixture
def ros_process(
    subprocess_env: Callable[..., dict[str, str]],
) -> Iterator[Callable[..., subprocess.Popen[Any]]]:
    processes: list[subprocess.Popen[Any]] = []

    def start(*args: str, **popen_kwargs: Any) -> subprocess.Popen[Any]:
        popen_kwargs.setdefault("env", subprocess_env())
        popen_kwargs.setdefault("preexec_fn", node_preexec())
        process = subprocess.Popen([sys.executable, *args], **popen_kwargs)
        processes.append(process)
        return process

    yield start

    for process in processes:
        _stop(process)


# --- test kinds ------------------------------------------------------------------------------
#: ``-m unit`` is the fast loop (ROS-free, in-process); ``integration`` starts rclpy in this
#: process (or builds/imports the interfaces); ``system`` starts node processes.
_PROCESS_FIXTURES = {"ros_process", "subprocess_env", "stack", "load"}
_ROS_FIXTURES = {"ros_context", "spin", "ros_domain_id"}
_starts_processes: dict[Path, bool] = {}


def kind_of_test(path: Path, fixtures: set[str]) -> str:
    """The kind of a test (unit, integration or system) from where it lives and what it uses."""
    rel = path.resolve().relative_to(REPO_ROOT).parts
    if rel[:2] == ("tests", "system") or fixtures & _PROCESS_FIXTURES:
        return "system"
    if path not in _starts_processes:  # a test module that runs processes itself
        _starts_processes[path] = "import subprocess" in path.read_text(encoding="utf-8")
    if _starts_processes[path]:
        return "system"
    if rel[:2] == ("tests", "integration") or fixtures & _ROS_FIXTURES:
        return "integration"
    return "unit"


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    for item in items:
        kind = kind_of_test(Path(str(item.fspath)), set(getattr(item, "fixturenames", ())))
        item.add_marker(getattr(pytest.mark, kind))
