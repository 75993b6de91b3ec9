"""Workers on other hosts: network-namespace hosts on a private bridge (``netns_hosts``).

The mission runner (learner, recorder, monitor and the local workers) runs on host 0; remote
workers run on hosts 1, 2 as ``python -m asv_bringup.worker_process`` started by hand with the
run's config.yaml, domain and namespace (``--remote-workers``). Discovery as on real hosts:
LOCALHOST plus ``ROS_STATIC_PEERS`` (docs/scaling.md, "Workers on other hosts").

- ``test_hosts__...``: the fixture itself (cheap, in the default suite where root is
  available): two hosts' processes talk, a downed link silences them, teardown leaves nothing.
- the runs (opt-in, ``ASV_MULTI_HOST=1``: each is a whole mission, 40-90 s here): one local
  and two remote workers give the theta of three local workers bit for bit; a remote link
  down longer than an episode, then up again; a remote host's processes killed; a slow link;
  a partition longer than the stall timeout. Each counts what the learner and the recorder
  lost or duplicated: 0. Figures: docs/reliability.md §10.
"""

from __future__ import annotations

import contextlib
import importlib.util
import json
import os
import re
import signal
import subprocess
import sys
import textwrap
import time
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

from asv_bringup.process_group import node_preexec
from asv_bringup.run_folder import RunFolder


def _load_hosts_module() -> Any:
    """``netns_hosts`` beside this file (pytest's importlib mode puts no test folder on
    sys.path)."""
    path = Path(__file__).with_name("netns_hosts.py")
    spec = importlib.util.spec_from_file_location("asv_tests_netns_hosts", path)
    assert spec is not None and spec.loader is not None
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


netns_hosts = _load_hosts_module()
NamespaceHosts = netns_hosts.NamespaceHosts

MULTI_HOST = os.environ.get("ASV_MULTI_HOST") == "1"
RUN_TIMEOUT = 420.0  # s: a bound for one mission here
STEP_CAP = 60  # steps per episode (never docks: safe_updates off, as in test_mission_runs)
LEARNER = {
    "perturbation_pairs": 2,
    "evaluation_episodes": 1,
    "safe_updates": False,
    "updates": 2,
    "seed": 13,
    "worker_stall_timeout": 4.0,  # a cut-off worker is lost after 4 s without a message
    "service_timeout": 3.0,
    "startup_timeout": 20.0,  # also how long the learner waits with no worker left
}


def episodes(updates: int = LEARNER["updates"]) -> int:
    """Episodes of a run: the evaluation of theta_0, the batch and evaluation of each update,
    the final policy's episode."""
    return 1 + updates * (2 * LEARNER["perturbation_pairs"] + 1) + 1


def _skip_reason() -> str | None:
    reason = netns_hosts.unavailable()
    return None if reason is None else f"no network-namespace hosts here: {reason}"


def _require_hosts() -> None:
    reason = _skip_reason()
    if reason is not None:
        print(f"SKIPPED: {reason}")
        pytest.skip(reason)


def _require_opt_in() -> None:
    if not MULTI_HOST:
        reason = "multi-host missions are opt-in: ASV_MULTI_HOST=1 (docs/reliability.md §10)"
        print(f"SKIPPED: {reason}")
        pytest.skip(reason)
    _require_hosts()


@pytest.fixture
def make_hosts() -> Iterator[Callable[[int], NamespaceHosts]]:
    """``make_hosts(n)``: n namespace hosts, torn down after the test whatever happens (stale
    ones of killed runs first)."""
    netns_hosts.cleanup_stale()
    made: list[NamespaceHosts] = []

    def make(count: int) -> NamespaceHosts:
        hosts = NamespaceHosts(count, tag=f"t{len(made)}")
        made.append(hosts)
        return hosts

    try:
        yield make
    finally:
        for hosts in made:
            hosts.close()


def _stop(process: subprocess.Popen[Any]) -> None:
    for sig, grace in ((signal.SIGINT, 10.0), (signal.SIGTERM, 5.0), (signal.SIGKILL, 5.0)):
        if process.poll() is not None:
            return
        with contextlib.suppress(ProcessLookupError):
            process.send_signal(sig)
        with contextlib.suppress(subprocess.TimeoutExpired):
            process.wait(timeout=grace)


@pytest.fixture
def started() -> Iterator[list[subprocess.Popen[Any]]]:
    """Processes a test starts; each stopped by its PID afterwards."""
    processes: list[subprocess.Popen[Any]] = []
    try:
        yield processes
    finally:
        for process in reversed(processes):
            _stop(process)


def _base_env(domain_id: int, log_dir: Path) -> dict[str, str]:
    env = dict(os.environ)
    env["PATH"] = os.pathsep.join([str(Path(sys.executable).parent), env.get("PATH", "")])
    env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_LOG_DIR"] = str(log_dir)
    env["PYTHONUNBUFFERED"] = "1"
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env.pop("ROS_STATIC_PEERS", None)
    return env


# --- the fixture itself ------------------------------------------------------------------------
TALKER = textwrap.dedent(
    """
    import sys, time
    import rclpy
    from rclpy.node import Node
    from std_msgs.msg import String
    rclpy.init()
    node = Node(sys.argv[1])
    if sys.argv[2] == "pub":
        pub = node.create_publisher(String, "hosts_chat", 10)
        end, i = time.monotonic() + float(sys.argv[3]), 0
        while time.monotonic() < end:
            pub.publish(String(data=str(i)))
            i += 1
            rclpy.spin_once(node, timeout_sec=0.05)
    else:
        def got(msg):
            print(f"{time.monotonic():.3f} {msg.data}", flush=True)
        node.create_subscription(String, "hosts_chat", got, 10)
        end = time.monotonic() + float(sys.argv[3])
        while time.monotonic() < end:
            rclpy.spin_once(node, timeout_sec=0.05)
    """
)


def _received(log: Path) -> list[tuple[float, int]]:
    out = []
    for line in log.read_text().splitlines():
        parts = line.split()
        if len(parts) == 2 and parts[1].isdigit():
            out.append((float(parts[0]), int(parts[1])))
    return out


def test_hosts__two_hosts_talk__a_downed_link_silences_them__teardown_leaves_none(
    make_hosts, started, ros_domain_id, tmp_path
):
    _require_hosts()
    hosts = make_hosts(2)
    assert set(hosts.names) | {hosts.hub} <= set(netns_hosts.namespaces())
    script = tmp_path / "talker.py"
    script.write_text(TALKER)
    env = _base_env(ros_domain_id, tmp_path / "ros")
    logs = {}
    for i, (role, seconds) in enumerate((("sub", "11"), ("pub", "9"))):
        logs[role] = tmp_path / f"{role}.log"
        with open(logs[role], "w") as log:
            started.append(
                subprocess.Popen(
                    hosts.argv(i, [sys.executable, str(script), f"n_{role}", role, seconds]),
                    env=hosts.env(i, env),
                    stdout=log,
                    stderr=subprocess.STDOUT,
                    preexec_fn=node_preexec(),
                )
            )
    deadline = time.monotonic() + 12.0
    while not _received(logs["sub"]):
        assert time.monotonic() < deadline, logs["sub"].read_text()
        time.sleep(0.05)
    hosts.link_down(1)
    time.sleep(0.5)  # what was in flight arrives
    cut = time.monotonic()
    time.sleep(2.0)
    during = [r for r in _received(logs["sub"]) if r[0] > cut]
    hosts.link_up(1)
    for p in started:
        p.wait(timeout=30)
    got = _received(logs["sub"])
    assert during == [], "messages crossed a downed link"
    assert got[-1][0] > cut + 2.0, "nothing arrived after the link came back"
    pids = hosts.pids(0) + hosts.pids(1)
    hosts.close()
    assert not set(hosts.names) & set(netns_hosts.namespaces())
    assert all(not netns_hosts._exists(p) for p in pids)


# --- missions across hosts ---------------------------------------------------------------------
def run_config(folder: Path, workers: int, remote: int, **learner: Any) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    scenario = folder / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({"step_cap": STEP_CAP}))
    mission = {
        "preset": "multihost",
        "workers": workers,
        "remote_workers": remote,
        "stall_timeout": 60.0,
        "figures": False,
    }
    doc = {
        "asv_mission": {"ros__parameters": mission},
        "asv_simulator": {"ros__parameters": {"scenario_file": str(scenario)}},
        "asv_mpc_controller": {"ros__parameters": {"scenario_file": str(scenario)}},
        "asv_learner": {"ros__parameters": LEARNER | learner},
    }
    path = folder / "multihost.yaml"
    path.write_text(yaml.safe_dump(doc))
    return path


class Mission:
    """One mission run: the runner (on host 0, or on the machine when ``hosts`` is None)."""

    def __init__(
        self,
        base: Path,
        config: Path,
        domain_id: int,
        started: list[subprocess.Popen[Any]],
        hosts: NamespaceHosts | None = None,
    ) -> None:
        self.base, self.hosts, self.started = base, hosts, started
        self.runs = base / "runs"
        self.env = _base_env(domain_id, base / "ros")
        self.domain_id = domain_id
        self.t0 = time.monotonic()
        argv = [
            sys.executable, "-m", "asv_bringup.mission", "--config", str(config),
            "--runs-dir", str(self.runs), "--domain-id", str(domain_id), "--no-progress",
        ]  # fmt: skip
        self.runner = self._start("runner", 0, argv)
        self.workers: dict[str, subprocess.Popen[Any]] = {}

    def _start(self, name: str, host: int, argv: list[str]) -> subprocess.Popen[Any]:
        log = open(self.base / f"{name}.log", "w")  # noqa: SIM115 - the child keeps it
        if self.hosts is not None:
            argv, env = self.hosts.argv(host, argv), self.hosts.env(host, self.env)
        else:
            env = self.env
        process = subprocess.Popen(
            argv, env=env, stdout=log, stderr=subprocess.STDOUT, preexec_fn=node_preexec()
        )
        log.close()
        self.started.append(process)
        return process

    def folder(self, timeout: float = 60.0) -> RunFolder:
        deadline = time.monotonic() + timeout
        while True:
            found = sorted(self.runs.glob("*/config.yaml")) if self.runs.is_dir() else []
            if found:
                return RunFolder(found[0].parent)
            assert self.runner.poll() is None, self.log("runner")
            assert time.monotonic() < deadline, "no run folder"
            time.sleep(0.1)

    def start_worker(self, host: int, namespace: str) -> None:
        """A remote worker as a user starts it on its host (the runner's printed command)."""
        config = self.folder().config
        argv = [
            sys.executable, "-m", "asv_bringup.worker_process", "--ros-args",
            "--params-file", str(config), "-r", f"__ns:={namespace}",
        ]  # fmt: skip
        self.workers[namespace] = self._start(f"worker{namespace.replace('/', '_')}", host, argv)

    def log(self, name: str) -> str:
        path = self.base / f"{name}.log"
        return path.read_text(errors="replace")[-4000:] if path.exists() else ""

    def learner_log(self) -> str:
        path = self.folder().logs / "asv_learner.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def wait_learner(self, pattern: str, timeout: float = 120.0) -> float:
        deadline = time.monotonic() + timeout
        while not re.search(pattern, self.learner_log()):
            assert self.runner.poll() is None, self.log("runner")
            assert time.monotonic() < deadline, f"{pattern!r} not in the learner's log"
            time.sleep(0.05)
        return time.monotonic()

    def wait_episode_file(self, worker: str, index: int = 1, timeout: float = 180.0) -> None:
        """Until the recorder opened the ``index``-th episode file of ``worker``: it runs."""
        folder = self.folder().episodes / worker.strip("/")
        name = f"episode_{index:04d}.mcap"
        deadline = time.monotonic() + timeout
        while not (folder / name).exists():
            assert self.runner.poll() is None, self.log("runner")
            assert time.monotonic() < deadline, f"{worker} never ran episode {index}"
            time.sleep(0.02)

    def finish(self) -> tuple[int, float]:
        try:
            code = self.runner.wait(timeout=RUN_TIMEOUT)
        except subprocess.TimeoutExpired:
            raise AssertionError(f"runner still running:\n{self.log('runner')}") from None
        return code, time.monotonic() - self.t0


def cross_host_mission(
    base: Path, hosts: NamespaceHosts, domain_id: int, started: list, remote_hosts: dict
) -> Mission:
    """The runner on host 0 and a worker on each of ``remote_hosts`` (host -> namespace),
    started once the run folder (its config.yaml) exists."""
    run = Mission(base, base / "multihost.yaml", domain_id, started, hosts)
    for host, namespace in remote_hosts.items():
        run.start_worker(host, namespace)
    return run


def checkpoint(folder: RunFolder) -> dict[str, Any]:
    return json.loads(folder.checkpoint.read_text())


def integrity(folder: RunFolder) -> dict[str, Any]:
    """What the learner used and the recorder recorded, counted: lost and duplicated
    transitions (learner) and states (recording); every spec used exactly once."""
    ckpt = checkpoint(folder)
    recording = json.loads(folder.recording.read_text())
    recorded: dict[tuple[str, int], dict[str, Any]] = {}
    for entry in recording["episodes"].values():
        key = (entry["worker"], int(entry["episode"]))
        assert key not in recorded, f"{key} recorded in two files"
        recorded[key] = entry
    records = []
    for update in ckpt["history"]:
        records += [(update["update_index"], r) for r in update["episodes"]]
        records += [(update["update_index"], r) for r in update["evaluation_episodes"]]
    final = ckpt["metadata"]["final_evaluation"]
    records.append(("final", final))
    used = [(u, r) for u, r in records if r["used"]]
    tags = [(u, r["tag"]) for u, r in used]
    lost_transitions = sum(r["length"] - r["transitions"] for _, r in used)
    lost_transitions += sum(sum(r["slots_excluded"].values()) for _, r in used)
    duplicated_transitions = sum(r["duplicates"] for _, r in used)
    lost_states = duplicated_states = 0
    for _, r in used:  # the learner's episodes, each exactly once in the recording
        entry = recorded[(r["worker"], int(r["episode"]))]
        states = entry["counts"][f"{r['worker']}/vessel_state"]
        lost_states += max(0, r["length"] + 1 - states)
        duplicated_states += max(0, states - (r["length"] + 1))
    for entry in recorded.values():  # and nothing recorded twice or with a hole
        duplicated_states += sum(int(v) for v in (entry.get("step_repeats") or {}).values())
        lost_states += sum(int(v) for v in (entry.get("step_gaps") or {}).values())
    ids: dict[str, list[int]] = {}
    for worker, episode in recorded:
        ids.setdefault(worker, []).append(episode)
    missing_ids = {w: sorted(set(range(1, max(e) + 1)) - set(e)) for w, e in ids.items()}
    return {
        "used": len(used),
        "used_per_worker": {w: sum(r["worker"] == w for _, r in used) for w in ids},
        "excluded": [
            (r["worker"], r["episode"], r["excluded_reason"]) for _, r in records if not r["used"]
        ],  # fmt: skip
        "specs_used_twice": len(tags) - len(set(tags)),
        "lost_transitions": lost_transitions,
        "duplicated_transitions": duplicated_transitions,
        "lost_states": lost_states,
        "duplicated_states": duplicated_states,
        "recorded_episodes": len(recorded),
        # the evaluation of theta_0, cut episodes, and those a late reset request started
        "recorded_not_used": sorted(
            f"{w}/{e}"
            for w, e in set(recorded) - {(r["worker"], int(r["episode"])) for _, r in used}
        ),
        "missing_episode_ids": {w: m for w, m in missing_ids.items() if m},
        "late_written_apart": recording.get("late_written_apart"),
        "workers_lost": ckpt["metadata"]["workers_lost"],
        "workers": ckpt["metadata"]["workers"],
    }


def assert_nothing_lost(counts: dict[str, Any], updates: int = LEARNER["updates"]) -> None:
    # the evaluation of theta_0 has outcomes only in the checkpoint (no record naming its
    # worker and episode): every other episode the learner used has its record
    assert counts["used"] == episodes(updates) - 1, counts
    assert counts["recorded_episodes"] >= episodes(updates), counts
    for key in (
        "specs_used_twice",
        "lost_transitions",
        "duplicated_transitions",
        "lost_states",
        "duplicated_states",
    ):
        assert counts[key] == 0, (key, counts)
    assert counts["missing_episode_ids"] == {}, counts


def report(name: str, wall: float, counts: dict[str, Any]) -> None:
    """The figures docs/reliability.md quotes (run with -s to see them)."""
    shown = {k: v for k, v in counts.items() if k not in ("workers",)}
    per_step = {w: v["s_per_step"] for w, v in counts["workers"].items()}
    print(f"\n[multi-host] {name}: wall {wall:.1f} s; {json.dumps(shown)}; s/step {per_step}")


REMOTE = {1: "/worker_1", 2: "/worker_2"}


@pytest.mark.slow
def test_cross_host__one_local_two_remote__theta_bit_identical_to_three_local(
    make_hosts, started, ros_domain_id, tmp_path
):
    _require_opt_in()
    local = tmp_path / "local"
    run_config(local, workers=3, remote=0)
    reference = Mission(local, local / "multihost.yaml", ros_domain_id, started)
    code, wall_local = reference.finish()
    assert code == 0, reference.log("runner")
    hosts = make_hosts(3)
    base = tmp_path / "hosts"
    run_config(base, workers=3, remote=2)
    run = cross_host_mission(base, hosts, ros_domain_id, started, REMOTE)
    code, wall = run.finish()
    assert code == 0, run.log("runner") + run.log("worker_worker_1")
    folder, ref = run.folder(), reference.folder()
    status = folder.read_status()
    assert status["status"] == "completed" and status["remote_workers"] == list(REMOTE.values())
    mine, theirs = checkpoint(folder), checkpoint(ref)
    assert mine["theta"] == theirs["theta"]  # JSON floats round-trip: bit for bit
    assert mine["theta"] != mine["history"][0]["theta_before"]  # it learned something
    for a, b in zip(mine["history"], theirs["history"], strict=True):
        assert a["gradient"] == b["gradient"] and a["J"] == b["J"]
        assert a["evaluation"]["J"] == b["evaluation"]["J"]
    assert mine["metadata"]["final_evaluation"]["J"] == theirs["metadata"]["final_evaluation"]["J"]
    counts = integrity(folder)
    assert_nothing_lost(counts)
    assert all(counts["used_per_worker"].get(w, 0) >= 1 for w in REMOTE.values()), counts
    report("3 local workers", wall_local, integrity(ref))
    report("1 local + 2 remote workers", wall, counts)


@pytest.mark.slow
def test_cross_host__remote_link_down_longer_than_an_episode_then_up__rerun_and_rejoined(
    make_hosts, started, ros_domain_id, tmp_path
):
    _require_opt_in()
    hosts = make_hosts(3)
    updates = 3  # batches after the rejoin for the worker to be used in
    run_config(tmp_path, workers=3, remote=2, updates=updates)
    run = cross_host_mission(tmp_path, hosts, ros_domain_id, started, REMOTE)
    run.wait_episode_file("/worker_1", 1)  # its first episode runs (update 1's batch) ...
    time.sleep(1.5)  # ... past its reset's response
    hosts.link_down(1)
    cut = time.monotonic()
    lost_at = run.wait_learner(r"worker /worker_1 lost", timeout=60.0)
    time.sleep(12.0)  # with the stall: longer than an episode (60 steps, 6-15 s here)
    hosts.link_up(1)
    down = time.monotonic() - cut
    run.wait_learner(r"worker /worker_1 (delivers messages again|is back in the graph)", 60.0)
    code, wall = run.finish()
    assert code == 0, run.log("runner")
    counts = integrity(run.folder())
    assert_nothing_lost(counts, updates)
    lost = [w for w in counts["workers_lost"] if w["worker"] == "/worker_1"]
    assert lost and lost[0]["rejoined"], counts["workers_lost"]
    excluded = [e for e in counts["excluded"] if e[0] == "/worker_1"]  # the cut episode
    assert excluded and "worker lost" in excluded[0][2], counts["excluded"]
    # used again after it rejoined: an episode of /worker_1 with a higher id than the cut one
    cut_episode = excluded[0][1]
    ckpt = checkpoint(run.folder())
    later = [
        r for u in ckpt["history"] for r in u["episodes"] + u["evaluation_episodes"]
        if r["worker"] == "/worker_1" and r["used"] and r["episode"] > cut_episode
    ] + [r for r in [ckpt["metadata"]["final_evaluation"]]
         if r["worker"] == "/worker_1" and r["episode"] > cut_episode]  # fmt: skip
    assert later, "the rejoined worker was not used again"
    report(f"link down {down:.1f} s (lost after {lost_at - cut:.1f} s), up again", wall, counts)


@pytest.mark.slow
def test_cross_host__remote_host_processes_killed__episode_reruns_elsewhere(
    make_hosts, started, ros_domain_id, tmp_path
):
    _require_opt_in()
    hosts = make_hosts(3)
    run_config(tmp_path, workers=3, remote=2)
    run = cross_host_mission(tmp_path, hosts, ros_domain_id, started, REMOTE)
    run.wait_episode_file("/worker_2", 2)
    time.sleep(1.5)  # mid-episode, past its reset's response
    killed = hosts.kill_processes(2)
    assert killed
    code, wall = run.finish()
    assert code == 0, run.log("runner")
    counts = integrity(run.folder())
    assert_nothing_lost(counts)
    assert any(w["worker"] == "/worker_2" for w in counts["workers_lost"]), counts
    assert any(e[0] == "/worker_2" for e in counts["excluded"]), counts
    report(f"host 2's {len(killed)} processes SIGKILLed", wall, counts)


@pytest.mark.slow
def test_cross_host__slow_link__run_completes_nothing_lost(
    make_hosts, started, ros_domain_id, tmp_path
):
    _require_opt_in()
    hosts = make_hosts(3)
    hosts.rate_limit(1, "1mbit")
    run_config(tmp_path, workers=3, remote=2)
    run = cross_host_mission(tmp_path, hosts, ros_domain_id, started, REMOTE)
    code, wall = run.finish()
    assert code == 0, run.log("runner")
    counts = integrity(run.folder())
    assert_nothing_lost(counts)
    assert counts["used_per_worker"].get("/worker_1", 0) >= 1, counts
    report("host 1's link at 1 Mbit/s (tbf)", wall, counts)


@pytest.mark.slow
def test_cross_host__partition_longer_than_the_stall_timeout__fails_naming_the_lost_workers(
    make_hosts, started, ros_domain_id, tmp_path
):
    _require_opt_in()
    hosts = make_hosts(3)
    run_config(tmp_path, workers=2, remote=2)  # every worker remote: the partition stops all
    run = cross_host_mission(
        tmp_path, hosts, ros_domain_id, started, {1: "/worker_0", 2: "/worker_1"}
    )
    run.wait_episode_file("/worker_0", 2)
    hosts.link_down(1)
    hosts.link_down(2)
    cut = time.monotonic()
    code, wall = run.finish()
    failed_after = time.monotonic() - cut
    assert code == 1, run.log("runner")
    status = run.folder().read_status()
    assert status["status"] == "failed"
    lost = {w["worker"] for w in status["learner_workers_lost"]}
    assert lost == {"/worker_0", "/worker_1"}, status
    assert "/worker_0" in status["reason"] and "/worker_1" in status["reason"], status["reason"]
    print(
        f"\n[multi-host] partition: failed {failed_after:.1f} s after the cut: {status['reason']}"
    )
