"""Stand-in hosts for multi-host tests: Linux network namespaces on a private bridge.

``NamespaceHosts(n)`` makes ``n`` network namespaces ("hosts") ``<prefix>-h0`` ... and a hub
namespace ``<prefix>-hub`` holding a bridge; each host has one veth link ``eth0`` to a port
of that bridge, address ``10.231.0.<i+1>/24`` on that link only, and ``lo`` up. Nothing is
added to the root namespace (the veth pairs are created inside the namespaces), and no
namespace has a route beyond its own /24: the hosts reach each other and nothing else. Every
rclpy process of a host runs ``ip netns exec <host> ...`` with the discovery a user would
give real hosts: ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST`` plus ``ROS_STATIC_PEERS`` = the
other hosts' addresses (Jazzy's rmw_fastrtps adds the static peers as unicast discovery
peers; measured here: a publisher and a subscriber in two such hosts match and exchange).

Faults, on the hub's side of a host's link (so the host's own processes see nothing but a
silent network): ``link_down``/``link_up`` (a cut cable; both directions), ``rate_limit``
(``tc tbf`` on both ends: this kernel has no ``netem``, so no delay or loss emulation),
``kill_processes`` (every process in the host's namespace, by PID: a host that dies).

``close()`` (also on ``with``-exit and from the test fixtures' finalizers) stops every process
still in the hosts' namespaces (SIGTERM, then SIGKILL, by PID from ``ip netns pids``) and
deletes the namespaces, which deletes their links. ``cleanup_stale()`` deletes namespaces of
this prefix whose creating process (the PID in their name) is gone: what a killed test run
left behind. ``unavailable()`` says why namespaces cannot be made here (not root, no ``ip``,
no netns support), or None.
"""

from __future__ import annotations

import os
import re
import shutil
import signal
import subprocess
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

PREFIX = "asvmh"  # every namespace these tests make starts with it (then the creating PID)
SUBNET = "10.231.0"
_NAME = re.compile(rf"{PREFIX}(\d+)-")


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["ip", *args], capture_output=True, text=True, check=check, timeout=20)


def _tc(*args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["tc", *args], capture_output=True, text=True, check=True, timeout=20)


def unavailable() -> str | None:
    """Why network-namespace hosts cannot be made on this machine, or None."""
    if os.name != "posix" or not hasattr(os, "geteuid"):
        return "network namespaces need Linux"
    if os.geteuid() != 0:
        return "network namespaces need root (ip netns add)"
    if shutil.which("ip") is None:
        return "no `ip` command (iproute2)"
    probe = f"{PREFIX}{os.getpid()}-probe"
    try:
        made = _ip("netns", "add", probe, check=False)
        if made.returncode != 0:
            return f"ip netns add failed: {made.stderr.strip()}"
    finally:
        _ip("netns", "delete", probe, check=False)
    return None


def namespaces() -> list[str]:
    """Every network namespace of this module's prefix on the machine."""
    out = _ip("netns", "list", check=False).stdout
    return [line.split()[0] for line in out.splitlines() if line.startswith(PREFIX)]


def _pids_in(namespace: str) -> list[int]:
    out = _ip("netns", "pids", namespace, check=False).stdout
    return [int(p) for p in out.split()]


def _stop_pids(pids: Sequence[int], grace: float = 5.0) -> None:
    """SIGTERM, then SIGKILL after ``grace`` s, by PID."""
    for sig in (signal.SIGTERM, signal.SIGKILL):
        alive = []
        for pid in pids:
            try:
                os.kill(pid, sig)
                alive.append(pid)
            except ProcessLookupError:
                pass
        deadline = time.monotonic() + grace
        while alive and time.monotonic() < deadline:
            alive = [p for p in alive if _exists(p)]
            time.sleep(0.05)
        pids = alive
        if not pids:
            return


def _exists(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:  # a zombie (exited, not yet reaped by its parent) counts as gone
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().split(") ", 1)[1][:1] != "Z"
    except (OSError, IndexError):
        return False


def delete_namespace(namespace: str) -> None:
    """Stop every process in ``namespace`` (by PID), then delete it."""
    _stop_pids(_pids_in(namespace))
    _ip("netns", "delete", namespace, check=False)


def cleanup_stale() -> list[str]:
    """Delete this prefix's namespaces whose creating process is gone; their names."""
    stale = []
    for ns in namespaces():
        match = _NAME.match(ns)
        if match is None or not _exists(int(match.group(1))):
            delete_namespace(ns)
            stale.append(ns)
    return stale


@dataclass
class NamespaceHosts:
    """``count`` namespace hosts on one private bridge (see the module docstring)."""

    count: int
    tag: str = ""
    names: list[str] = field(default_factory=list)
    hub: str = ""
    _closed: bool = False

    def __post_init__(self) -> None:
        if not 1 <= self.count <= 200:
            raise ValueError(f"hosts: count must be in [1, 200], got {self.count}")
        base = f"{PREFIX}{os.getpid()}-{self.tag}" if self.tag else f"{PREFIX}{os.getpid()}-"
        self.hub = f"{base}hub"
        self.names = [f"{base}h{i}" for i in range(self.count)]
        try:
            self._make()
        except BaseException:
            self.close()
            raise

    def _make(self) -> None:
        _ip("netns", "add", self.hub)
        _ip("-n", self.hub, "link", "set", "lo", "up")
        _ip("-n", self.hub, "link", "add", "br0", "type", "bridge")
        _ip("-n", self.hub, "link", "set", "br0", "up")
        for i, host in enumerate(self.names):
            _ip("netns", "add", host)
            _ip("-n", host, "link", "set", "lo", "up")
            # both ends made inside the namespaces: nothing ever appears in the root one
            _ip("-n", host, "link", "add", "eth0", "type", "veth", "peer", "name", self.port(i),
                "netns", self.hub)  # fmt: skip
            _ip("-n", host, "addr", "add", f"{self.address(i)}/24", "dev", "eth0")
            _ip("-n", host, "link", "set", "eth0", "up")
            _ip("-n", self.hub, "link", "set", self.port(i), "master", "br0")
            _ip("-n", self.hub, "link", "set", self.port(i), "up")

    # --- addresses and processes ------------------------------------------------------------
    @staticmethod
    def address(index: int) -> str:
        return f"{SUBNET}.{index + 1}"

    @staticmethod
    def port(index: int) -> str:
        return f"port{index}"

    def static_peers(self, index: int) -> str:
        """``ROS_STATIC_PEERS`` of host ``index``: every other host's address."""
        return ";".join(self.address(j) for j in range(self.count) if j != index)

    def env(self, index: int, base: Mapping[str, str], **extra: str) -> dict[str, str]:
        """The environment of an rclpy process on host ``index``: ``base`` with LOCALHOST
        discovery plus the other hosts as static peers."""
        env = dict(base)
        env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
        env["ROS_STATIC_PEERS"] = self.static_peers(index)
        env.update(extra)
        return env

    def argv(self, index: int, argv: Sequence[str]) -> list[str]:
        """``argv`` run on host ``index`` (``ip netns exec``; the process keeps its PID)."""
        return ["ip", "netns", "exec", self.names[index], *argv]

    def pids(self, index: int) -> list[int]:
        return _pids_in(self.names[index])

    # --- faults --------------------------------------------------------------------------------
    def link_down(self, index: int) -> None:
        """Cut host ``index`` off the bridge (its own link stays up: it sees a silent net)."""
        _ip("-n", self.hub, "link", "set", self.port(index), "down")

    def link_up(self, index: int) -> None:
        _ip("-n", self.hub, "link", "set", self.port(index), "up")

    def rate_limit(self, index: int, rate: str, burst: str = "32kbit", latency: str = "400ms"):
        """A token bucket of ``rate`` (tc syntax, e.g. ``1mbit``) on both ends of the link."""
        for ns, dev in ((self.names[index], "eth0"), (self.hub, self.port(index))):
            _tc("-n", ns, "qdisc", "replace", "dev", dev, "root", "tbf", "rate", rate,
                "burst", burst, "latency", latency)  # fmt: skip

    def clear_rate_limit(self, index: int) -> None:
        for ns, dev in ((self.names[index], "eth0"), (self.hub, self.port(index))):
            subprocess.run(["tc", "-n", ns, "qdisc", "del", "dev", dev, "root"],
                           capture_output=True, check=False, timeout=20)  # fmt: skip

    def kill_processes(self, index: int) -> list[int]:
        """SIGKILL every process on host ``index`` (by PID): the host died. Their PIDs."""
        pids = self.pids(index)
        for pid in pids:
            try:
                os.kill(pid, signal.SIGKILL)
            except ProcessLookupError:
                pass
        return pids

    # --- teardown ------------------------------------------------------------------------------
    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        for ns in [*self.names, self.hub]:
            delete_namespace(ns)

    def __enter__(self) -> NamespaceHosts:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


__all__ = [
    "PREFIX",
    "NamespaceHosts",
    "cleanup_stale",
    "delete_namespace",
    "namespaces",
    "unavailable",
]
