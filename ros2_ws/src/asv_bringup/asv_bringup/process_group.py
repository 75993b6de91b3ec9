"""Child processes of a mission: start with logs to files, watch, stop by PID.

Every child runs in its own session (``start_new_session``), so a Ctrl-C in the terminal
reaches the runner only and the runner stops the children in its order. A child never
outlives its parent: it gets SIGTERM from the kernel when the parent dies, however it dies
(SIGKILL included; Linux ``PR_SET_PDEATHSIG``, see ``exit_with_parent``). Stopping one child:
SIGINT, wait; SIGTERM, wait; SIGKILL, wait (each ``timeout`` s) — always by its PID, never by
name. ``claim_domain_id`` picks a ROS domain no other mission or test on the machine holds
(the same lock files as the test suite's ``conftest.py``).
"""

from __future__ import annotations

import contextlib
import ctypes
import fcntl
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections import deque
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

DOMAIN_LOCK_DIR = Path(tempfile.gettempdir()) / "asv-ros-domain-locks"
DOMAIN_RANGE = (1, 100)
STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGKILL)


def claim_domain_id(preferred: int | None = None, start: int | None = None) -> tuple[int, IO[str]]:
    """A ROS domain id and the open lock file that holds it (close it to release).

    ``preferred``: take that id (even if locked elsewhere: the caller chose it). ``start``:
    where the search for a free id begins (default: from the process id)."""
    DOMAIN_LOCK_DIR.mkdir(parents=True, exist_ok=True)
    lo, hi = DOMAIN_RANGE
    if preferred is not None:
        if not 0 <= preferred <= 232:
            raise ValueError(f"ROS domain id must be in [0, 232], got {preferred}")
        lock = open(DOMAIN_LOCK_DIR / f"{preferred}.lock", "w")
        with contextlib.suppress(OSError):
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        return preferred, lock
    if start is None:
        start = os.getpid()
    for offset in range(hi - lo + 1):
        domain_id = lo + (start + offset) % (hi - lo + 1)
        lock = open(DOMAIN_LOCK_DIR / f"{domain_id}.lock", "w")
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            lock.close()
            continue
        return domain_id, lock
    raise RuntimeError(f"every ROS domain id {lo}-{hi} is in use")


PR_SET_PDEATHSIG = 1  # <linux/prctl.h>


def exit_with_parent(sig: signal.Signals = signal.SIGTERM) -> Callable[[], None] | None:
    """A ``preexec_fn`` for ``subprocess.Popen``: the child gets ``sig`` when its parent dies
    (also by SIGKILL, when nothing of the parent can stop it). None where the OS has no such
    signal (not Linux). The kernel sends it when the *thread* that started the child ends:
    start children from a thread that lives as long as they should (the main thread). If the
    parent died before the child set it up, the child exits at once."""
    if not sys.platform.startswith("linux"):
        return None
    prctl = ctypes.CDLL(None, use_errno=True).prctl  # looked up here, not in the forked child
    parent = os.getpid()

    def preexec() -> None:
        if prctl(PR_SET_PDEATHSIG, int(sig), 0, 0, 0) != 0:
            os._exit(125)
        if os.getppid() != parent:  # the parent is gone already: no signal will come
            os._exit(125)

    return preexec


SIG_DFL = 0  # <signal.h>: the default action


def node_preexec() -> Callable[[], None] | None:
    """The ``preexec_fn`` of a node process: SIGINT and SIGTERM back to their default action
    (a runner started with SIGINT ignored — ``nohup``, ``cmd &`` in a script — would pass
    that on, and a Python child then never sees the SIGINT that stops it), then
    ``exit_with_parent``."""
    on_parent_death = exit_with_parent()
    if on_parent_death is None:
        return None
    libc_signal = ctypes.CDLL(None, use_errno=True).signal  # looked up here, not in the child
    libc_signal.restype = ctypes.c_void_p
    libc_signal.argtypes = (ctypes.c_int, ctypes.c_void_p)

    def preexec() -> None:
        for sig in (signal.SIGINT, signal.SIGTERM):
            libc_signal(int(sig), SIG_DFL)
        on_parent_death()

    return preexec


DISCOVERY_RANGES = ("LOCALHOST", "SUBNET", "SYSTEM_DEFAULT")


def ros_environment(
    domain_id: int, log_dir: Path, base: Mapping[str, str], discovery_range: str = "LOCALHOST"
) -> dict[str, str]:
    """The environment of a process that starts rclpy: loopback discovery (or the range
    asked for: a multi-host run's ``SUBNET``), its domain, logs."""
    if discovery_range not in DISCOVERY_RANGES:
        raise ValueError(f"discovery range must be one of {DISCOVERY_RANGES}")
    env = dict(base)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery_range
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_LOG_DIR"] = str(log_dir)
    env["PYTHONUNBUFFERED"] = "1"
    return env


def log_tail(path: Path, lines: int = 20) -> str:
    """The last ``lines`` lines of a log file ('' if it does not exist)."""
    try:
        with path.open(errors="replace") as handle:
            return "".join(deque(handle, maxlen=lines)).rstrip("\n")
    except OSError:
        return ""


@dataclass
class Child:
    name: str
    argv: list[str]
    log_path: Path
    process: subprocess.Popen[bytes]
    started: float = field(default_factory=time.monotonic)
    stopped_by: str | None = None  # the signal that ended it when the runner stopped it

    @property
    def pid(self) -> int:
        return self.process.pid

    cpu_s: float | None = None  # user + system CPU time, known once the runner reaped it

    @property
    def returncode(self) -> int | None:
        self._reap()
        return self.process.returncode

    def _reap(self) -> None:
        """Reap the child if it exited, with its CPU time (``wait4``: its own and its
        threads', and of the children it reaped)."""
        if self.process.returncode is not None:
            return
        try:
            pid, status, usage = os.wait4(self.pid, os.WNOHANG)
        except ChildProcessError:  # reaped elsewhere (Popen.wait): its code, no CPU time
            self.process.poll()
            return
        if pid == self.pid:
            self.process.returncode = os.waitstatus_to_exitcode(status)
            self.cpu_s = usage.ru_utime + usage.ru_stime

    def wait(self, timeout: float) -> int | None:
        """The exit code once the child exited within ``timeout`` s, else None."""
        deadline = time.monotonic() + timeout
        while self.returncode is None and time.monotonic() < deadline:
            time.sleep(0.01)
        return self.returncode

    def describe_exit(self) -> str:
        code = self.returncode
        if code is None:
            return "running"
        how = f"signal {signal.Signals(-code).name}" if code < 0 else f"exit code {code}"
        return f"{how} after {self.stopped_by}" if self.stopped_by else how


class ProcessGroup:
    """The children of one run; ``stop_all()`` (also on ``__exit__``) leaves none running."""

    def __init__(self, env: Mapping[str, str], log_dir: Path, stop_timeout: float = 5.0) -> None:
        self.env = dict(env)
        self.log_dir = log_dir
        self.stop_timeout = stop_timeout
        self.children: dict[str, Child] = {}
        log_dir.mkdir(parents=True, exist_ok=True)

    def start(self, name: str, argv: list[str], cwd: Path | None = None) -> Child:
        if name in self.children:
            raise ValueError(f"a child named {name!r} was started already")
        log_path = self.log_dir / f"{name}.log"  # a name "worker_3/x": logs/worker_3/x.log
        log_path.parent.mkdir(parents=True, exist_ok=True)
        with log_path.open("ab") as log:
            process = subprocess.Popen(
                argv,
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                env=self.env,
                cwd=cwd,
                start_new_session=True,
                preexec_fn=node_preexec(),
            )
        child = Child(name, list(argv), log_path, process)
        self.children[name] = child
        return child

    def exited(self) -> list[Child]:
        """Children that have exited without being stopped by the runner."""
        return [
            c for c in self.children.values() if c.returncode is not None and c.stopped_by is None
        ]

    def running(self) -> list[Child]:
        return [c for c in self.children.values() if c.returncode is None]

    def stop(self, name: str) -> Child:
        """Stop one child: SIGINT, then SIGTERM, then SIGKILL, by PID."""
        child = self.children[name]
        for sig in STOP_SIGNALS:
            if child.returncode is not None:
                break
            child.stopped_by = sig.name
            with contextlib.suppress(ProcessLookupError):
                os.kill(child.pid, sig)
            child.wait(self.stop_timeout)
        return child

    def stop_all(self) -> list[Child]:
        """Stop every child still running, the last started first."""
        for name in reversed(list(self.children)):
            self.stop(name)
        return list(self.children.values())

    def __enter__(self) -> ProcessGroup:
        return self

    def __exit__(self, *exc: object) -> None:
        self.stop_all()


__all__ = [
    "DISCOVERY_RANGES",
    "Child",
    "ProcessGroup",
    "claim_domain_id",
    "exit_with_parent",
    "log_tail",
    "node_preexec",
    "ros_environment",
]
