"""The mission runner: ``./asv mission`` (docs/mission.md).

One run = one run folder (``asv_bringup.run_folder``): the preset is resolved to every node's
parameters and written to ``config.yaml`` (``asv_bringup.presets``); the recorder and W workers
-- a simulator and an MPC controller each, in the worker's namespace (``/worker_i``; the root
namespace when W = 1) -- start as separate OS processes (``python -m <module> --ros-args
--params-file config.yaml [-r __ns:=/worker_i]``, logs in ``logs/``); the simulators and
controllers are lifecycle nodes started unconfigured (``-p autostart:=false``) and brought up
over their lifecycle services, on events (``asv_bringup.managed``): every one configured (the
scenario, the vessel, the compiled MPC loaded), then every one activated; a node that fails to
configure stops the run with its reason (exit status 1). Once they are active and the graph is
ready (the recorder subscribed to every topic it records, each controller to its state, each
simulator's reset service offered) the learner starts and hands episodes to idle workers. A
worker node that dies while another worker is whole is reported (``run.json`` ``workers_lost``)
and its partner stopped; the learner runs its episode again elsewhere. With W = 1 (or the last
worker gone) a dying node fails the run as before. A monitor node in this process shows the
progress (``asv_bringup.progress``) and watches for a stall. The run ends when the learner
exits (completed if it reported phase "done"), when a node dies (the others are stopped; which
one, its exit code and its log tail are reported), on a stall (no state or learner status for
``stall_timeout`` s) or on SIGINT/SIGTERM/SIGHUP of the runner. In every case the children are
stopped by PID (SIGINT, SIGTERM, SIGKILL; recorder last, so it closes its files), ``run.json``
gets the outcome, then ``summary.json`` and the figures are written from what was recorded
(``asv_bringup.report``) and a one-screen summary printed.

``--live`` (``asv_mission.live``) also starts the live view: the Foxglove bridge
(``asv_live``, node ``asv_foxglove_bridge``) serves the run's topics on a WebSocket
(ws://127.0.0.1:8765 by default), and ``foxglove_layout.json`` in the run folder is the
shipped Foxglove layout for the run's workers. The bridge counts as up once it forwards every
worker's state; dying before that fails the run (e.g. its port is in use), later it only
loses the live view (reported, ``run.json`` ``live_view_lost``).

``--in-process`` runs the same nodes in this process on a MultiThreadedExecutor (tests),
brought up the same way.
Exit status: 0 completed, 1 failed, 2 bad configuration, 130 interrupted.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import signal
import sys
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from asv_bringup.managed import BringUp, BringUpFailure
from asv_bringup.presets import (
    COMPOSED_WORKER,
    MANAGED_NODES,
    MISSION_NODE,
    NODE_BY_ROLE,
    WORKER_NODES,
    MissionConfig,
    NodeSpec,
    ResolvedConfig,
    given_values,
    parse_override,
    preset_names,
    preset_path,
    resolve,
    start_order,
    write_params_file,
)
from asv_bringup.process_group import (
    DISCOVERY_RANGES,
    ProcessGroup,
    claim_domain_id,
    log_tail,
    ros_environment,
)
from asv_bringup.run_folder import RunFolder, create_run_folder, utc_now
from asv_common.config_io import ConfigError
from asv_common.lifecycle import failure_in_log
from asv_common.workers import ROOT, join_name, worker_label
from asv_learner.learner_node_config import LearnerNodeConfig
from asv_learner.learner_phase import LearnerPhase

DEFAULT_PRESET = "quick"
BRIDGE = NODE_BY_ROLE["bridge"]
EXIT_CODES = {"completed": 0, "failed": 1, "interrupted": 130}
POLL = 0.2  # s between two looks at the children and the monitor


# --- configuration -----------------------------------------------------------------------------
def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="asv mission",
        description="Run the freight mission end to end: simulator, MPC controller, recorder "
        "and learner; a run folder with the config, episode MCAPs, summary.json and figures.",
    )
    source = parser.add_mutually_exclusive_group()
    source.add_argument(
        "--preset",
        choices=preset_names(),
        help="preset name: quick (default), paper (13 updates) or paper_lstd",
    )
    source.add_argument(
        "--config", type=Path, help="a params file to run: a preset or a run's config.yaml"
    )
    parser.add_argument(
        "--set",
        dest="overrides",
        action="append",
        default=[],
        metavar="NODE.PARAM=VALUE",
        help="override one parameter (VALUE is YAML), e.g. asv_learner.updates=1; repeatable",
    )
    parser.add_argument(
        "--workers",
        type=int,
        metavar="W",
        help="simulator + controller pairs the episodes run on (default: the machine's cores)",
    )
    parser.add_argument("--seed", type=int, help="seed of the simulator and the learner")
    parser.add_argument("--scenario", help="scenario YAML for the simulator and the controller")
    parser.add_argument(
        "--runs-dir", type=Path, default=Path("runs"), help="parent of the run folder (./runs)"
    )
    parser.add_argument(
        "--in-process", action="store_true", help="all nodes in this process (for tests)"
    )
    parser.add_argument(
        "--domain-id", type=int, help="ROS_DOMAIN_ID to use (default: a free one is claimed)"
    )
    parser.add_argument(
        "--discovery-range",
        choices=DISCOVERY_RANGES,
        default="LOCALHOST",
        help="ROS_AUTOMATIC_DISCOVERY_RANGE of the runner and its nodes (default LOCALHOST; "
        "SUBNET for workers on other hosts, see README 'Workers')",
    )
    parser.add_argument(
        "--live",
        action="store_true",
        help="the live view: also serve the run's topics to Foxglove over a WebSocket "
        "(ws://127.0.0.1:8765; another port: --set asv_foxglove_bridge.port=N)",
    )
    parser.add_argument(
        "--remote-workers",
        type=int,
        metavar="R",
        help="of the W workers, the last R are started by hand on other hosts (the runner "
        "prints their command and waits for them; docs/scaling.md)",
    )
    parser.add_argument(
        "--compose-workers",
        action="store_true",
        help="each worker's simulator and controller in one process (~2 ms less per step)",
    )
    parser.add_argument("--stall-timeout", type=float, help="s without progress before stopping")
    parser.add_argument("--no-figures", action="store_true", help="skip the PNG figures")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    return parser.parse_args(argv)


def _overrides(args: argparse.Namespace) -> list[tuple[str, str, Any]]:
    out = [parse_override(text) for text in args.overrides]
    if args.seed is not None:
        out += [("asv_simulator", "seed", args.seed), ("asv_learner", "seed", args.seed)]
    if args.scenario is not None:
        scenario = str(Path(args.scenario).expanduser().resolve())
        out += [
            ("asv_simulator", "scenario_file", scenario),
            ("asv_mpc_controller", "scenario_file", scenario),
        ]
    if args.stall_timeout is not None:
        out.append((MISSION_NODE, "stall_timeout", args.stall_timeout))
    if args.workers is not None:
        out.append((MISSION_NODE, "workers", args.workers))
    if args.no_figures:
        out.append((MISSION_NODE, "figures", False))
    if args.live:
        out.append((MISSION_NODE, "live", True))
    if args.compose_workers:
        out.append((MISSION_NODE, "compose_workers", True))
    if args.remote_workers is not None:
        out.append((MISSION_NODE, "remote_workers", args.remote_workers))
    return out


def live_url(resolved: ResolvedConfig) -> str:
    """The WebSocket URL of the run's live view (its bridge's host and port)."""
    from asv_live.bridge_config import ws_url

    return ws_url(resolved.bridge.host, resolved.bridge.port)


def write_live_layout(folder: RunFolder, resolved: ResolvedConfig) -> Path:
    """``<run>/foxglove_layout.json``: the shipped layout for the run's workers."""
    from asv_live.layout import LAYOUT_NAME, write_layout

    worker_topics = list(resolved.bridge.worker_topics)
    return write_layout(folder.path / LAYOUT_NAME, resolved.mission.namespaces, worker_topics)


def run_specific(folder: RunFolder) -> dict[str, dict[str, Any]]:
    """What every run sets for itself: where the recorder and the learner write."""
    return {
        # the recorder expands strftime codes in run_dir: a literal % must be doubled
        "asv_recorder": {"run_dir": str(folder.episodes).replace("%", "%%")},
        "asv_learner": {"checkpoint_path": str(folder.checkpoint), "exit_when_done": True},
    }


def prepare_run(
    *,
    preset: str | None = None,
    config: str | Path | None = None,
    runs_dir: str | Path = "runs",
    overrides: list[tuple[str, str, Any]] | None = None,
) -> tuple[RunFolder, ResolvedConfig]:
    """Resolve a preset (default quick) or a params file with ``overrides``, then create the
    run folder with its config.yaml and copied inputs. A bad configuration raises
    ConfigError before anything is created. Used by the runner and the launch file."""
    if preset is not None and config is not None:
        raise ConfigError("give a preset or a config file, not both")
    name = preset or DEFAULT_PRESET
    config_file = Path(config if config is not None else preset_path(name)).expanduser().resolve()
    given = given_values(config_file, list(overrides or []))
    if config is None:
        given.setdefault(MISSION_NODE, {}).setdefault("preset", name)
    probe = RunFolder(Path("/nonexistent-run-folder"))
    checked = resolve(
        given, base=config_file.parent, run_specific=run_specific(probe), inputs_dir=None
    )
    folder = create_run_folder(Path(runs_dir), checked.mission.preset)
    resolved = resolve(
        given, base=config_file.parent, run_specific=run_specific(folder), inputs_dir=folder.inputs
    )
    write_params_file(
        folder.config,
        resolved.params,
        f"Exact parameters of run {folder.path.name} (from {config_file}).\n"
        "Every node reads its section (--ros-args --params-file this file); rerun with\n"
        "  ./asv mission --config <this file>",
    )
    return folder, resolved


def prepare(args: argparse.Namespace) -> tuple[RunFolder, ResolvedConfig]:
    return prepare_run(
        preset=args.preset, config=args.config, runs_dir=args.runs_dir, overrides=_overrides(args)
    )


# --- signals -------------------------------------------------------------------------------
class Interrupts:
    """SIGINT/SIGTERM/SIGHUP set a flag the runner polls (installed in the main thread)."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)

    def __init__(self) -> None:
        self.received: str | None = None
        self._previous: dict[int, Any] = {}

    def _handler(self, signum: int, frame: Any) -> None:
        if self.received is None:
            self.received = signal.Signals(signum).name

    @contextlib.contextmanager
    def installed(self) -> Iterator[Interrupts]:
        if threading.current_thread() is threading.main_thread():
            for sig in self.SIGNALS:
                self._previous[sig] = signal.signal(sig, self._handler)
        try:
            yield self
        finally:
            for sig, handler in self._previous.items():
                signal.signal(sig, handler)


# --- supervision ---------------------------------------------------------------------------
@dataclass
class Outcome:
    status: str  # completed, failed, interrupted
    reason: str
    details: list[str] = field(default_factory=list)
    learner_lost: list[dict[str, Any]] = field(default_factory=list)  # at the run's end


def _ros_env_for_this_process(folder: RunFolder, domain_id: int, discovery: str) -> None:
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    os.environ.setdefault("ROS_LOG_DIR", str(folder.ros_logs))


def _total_episodes(cfg: LearnerNodeConfig) -> tuple[int, int]:
    """Episodes the learner runs when no step needs shortening (each halving of an unsafe
    step adds one evaluation), and its updates."""
    per_update = cfg.batch_episodes() + cfg.evaluation_episodes
    total = cfg.updates * per_update + cfg.evaluation_episodes + int(cfg.final_evaluation)
    return total, cfg.updates


class Supervisor:
    """The loop both modes share: progress, stall detection, interrupts, node checks."""

    def __init__(
        self, monitor: Any, mission: MissionConfig, interrupts: Interrupts, display: Any
    ) -> None:
        self.monitor = monitor
        self.mission = mission
        self.interrupts = interrupts
        self.display = display
        self.started = time.monotonic()
        self.learner_lost: dict[str, dict[str, Any]] = {}  # worker -> the learner's last word

    def stalled(self) -> Outcome | None:
        snap = self.monitor.snapshot()
        now = time.monotonic()
        if snap.first_state is None and now - self.started > self.mission.startup_timeout:
            return Outcome(
                "failed",
                f"stall: no vessel state within startup_timeout = {self.mission.startup_timeout} s",
            )
        if snap.first_state is not None and snap.idle(now) > self.mission.stall_timeout:
            where = f"episode {snap.episode} step {snap.step}, learner {snap.status}"
            lost = learner_lost_workers(snap.status)
            named = "; workers lost: " + ", ".join(f"{w['worker']} ({w['reason']})" for w in lost)
            return Outcome(
                "failed",
                f"stall: no vessel state or learner status for {self.mission.stall_timeout} s "
                f"({where})" + (named if lost else ""),
            )
        return None

    def run(self, check: Callable[[], Outcome | None]) -> Outcome:
        while True:
            for lost in learner_lost_workers(self.monitor.snapshot().status):
                self.learner_lost[lost["worker"]] = lost  # every one lost during the run
            if self.interrupts.received:
                return Outcome("interrupted", f"{self.interrupts.received} received by the runner")
            outcome = check()
            if outcome is not None:
                return outcome
            self.display.refresh(self.monitor.snapshot())
            outcome = self.stalled()
            if outcome is not None:
                return outcome
            time.sleep(POLL)


def learner_lost_workers(status: dict[str, Any]) -> list[dict[str, Any]]:
    """The workers a learner status names as lost, with why and in which update (the runner
    collects them over the run into run.json ``learner_workers_lost``): a worker cut off by
    the network is lost to the learner, not to the runner, whose processes of it (if any) are
    still alive."""
    workers = status.get("lost_workers") or []
    reasons = status.get("lost_reasons") or []
    updates = status.get("lost_in_update") or []
    return [
        {
            "worker": str(w),
            "reason": str(reasons[i]) if i < len(reasons) else "",
            "update": int(updates[i]) if i < len(updates) else None,
        }
        for i, w in enumerate(workers)
    ]


_READY = Outcome("ready", "every node is up")  # ends the start-up wait, not the run


def _learner_outcome(phase: str | None, error: str | None, code: int | None) -> Outcome:
    if phase == LearnerPhase.DONE and code in (0, None):
        return Outcome("completed", "the learner completed every update")
    reason = f"the learner stopped in phase {phase!r}"
    if code not in (None, 0):
        reason += f" with exit code {code}"
    return Outcome("failed", reason + (f": {error}" if error else ""))


def _spin_in_thread(executor: Any) -> tuple[threading.Thread, list[BaseException]]:
    errors: list[BaseException] = []

    def spin() -> None:
        try:
            executor.spin()
        except BaseException as exc:  # reported by the supervisor
            errors.append(exc)

    thread = threading.Thread(target=spin, name="asv-mission-spin", daemon=True)
    thread.start()
    return thread, errors


def graph_missing(
    monitor: Any,
    resolved: ResolvedConfig,
    namespaces: tuple[str, ...],
    live: bool = False,
) -> list[str]:
    """What is still missing before the learner may start (empty: ready), read from the ROS
    graph as ``monitor`` (any node) sees it: the recorder subscribed to every topic it records,
    each controller to its state, each simulator's reset service offered; with ``live``, the
    bridge forwarding every worker's state too (it subscribes once the state is published).
    The runner and the launch file wait on it."""
    missing = []
    state_topic = resolved.simulator.state_topic.lstrip("/")
    # (a bridge told not to forward the state is up once started)
    live = live and state_topic in resolved.bridge.worker_topics

    def subscribed(namespace: str, node: str, topic: str) -> bool:
        name = join_name(namespace, topic.lstrip("/"))
        return any(
            i.node_name == node and i.node_namespace == namespace
            for i in monitor.get_subscriptions_info_by_topic(name)
        )

    from asv_recording.msg_definitions import carries_episodes, import_type

    recorder = resolved.recorder
    services = {name for name, _ in monitor.get_service_names_and_types()}
    for topic, type_name in zip(recorder.topics, recorder.types, strict=True):
        # the recorder records a topic of episodes in every worker's namespace
        spaces = namespaces if carries_episodes(import_type(type_name)) else (ROOT,)
        for ns in spaces:
            if not subscribed(ROOT, "asv_recorder", join_name(ns, topic.lstrip("/"))):
                missing.append(f"asv_recorder on {join_name(ns, topic.lstrip('/'))}")
    for ns in namespaces:
        if not subscribed(ns, "asv_mpc_controller", resolved.controller.state_topic):
            missing.append(f"{join_name(ns, 'asv_mpc_controller')} on the state")
        if live and not subscribed(ROOT, BRIDGE.name, join_name(ns, state_topic)):
            missing.append(f"{BRIDGE.name} on {join_name(ns, state_topic)}")
        reset = join_name(ns, resolved.simulator.reset_service.lstrip("/"))
        if reset not in services:
            missing.append(f"{join_name(ns, 'asv_simulator')}'s {reset} service")
    return missing


def _managed_targets(namespaces: tuple[str, ...]) -> dict[str, str]:
    """Fully qualified name of every managed node -> its name in the process group."""
    return {
        join_name(ns, spec.name): worker_process_name(spec, ns)
        for ns in namespaces
        for spec in MANAGED_NODES
    }


def _failed(failure: BringUpFailure) -> Outcome:
    return Outcome("failed", failure.reason, failure.details)


def worker_process_name(spec: NodeSpec, namespace: str) -> str:
    """A worker node's name in the process group, run.json and logs/: ``asv_simulator`` in
    the root namespace (W = 1), ``worker_3/asv_simulator`` (log ``logs/worker_3/...``)."""
    return spec.name if namespace == ROOT else f"{worker_label(namespace)}/{spec.name}"


def remote_command(folder: RunFolder, namespace: str, domain_id: int) -> str:
    """The shell command that starts the run's worker ``namespace`` on another host: one
    process (``asv_bringup.worker_process``) with the run's config.yaml (copy the run folder's
    ``config.yaml`` and ``inputs/`` to the same path there), domain and namespace; discovery
    (``ROS_STATIC_PEERS`` or ``ROS_AUTOMATIC_DISCOVERY_RANGE``) as that host needs it
    (docs/scaling.md, "Workers on other hosts")."""
    return (
        f"ROS_DOMAIN_ID={domain_id} python -m asv_bringup.worker_process --ros-args "
        f"--params-file {folder.config} -r __ns:={namespace}"
    )


class ProcessMission:
    """The nodes as separate OS processes."""

    def __init__(
        self,
        folder: RunFolder,
        resolved: ResolvedConfig,
        domain_id: int,
        discovery_range: str = "LOCALHOST",
    ) -> None:
        self.folder, self.resolved, self.domain_id = folder, resolved, domain_id
        env = ros_environment(domain_id, folder.ros_logs, os.environ, discovery_range)
        self.group = ProcessGroup(env, folder.logs, resolved.mission.stop_timeout)
        self.namespaces = resolved.mission.local_namespaces  # the workers it starts
        self.remote = resolved.mission.remote_namespaces  # started on other hosts, by hand
        self.lost: dict[str, str] = {}  # worker namespace -> why
        self._worker_of: dict[str, str] = {}  # process name -> its worker's namespace
        self._process_of: dict[str, str] = {}  # a node's process name -> its process's
        self._lost_nodes: set[str] = set()
        self.ready = False  # every node up (the learner started)
        self.live_view_lost: str | None = None  # why the bridge is gone, once it is
        self.report_line: Callable[[str], None] = print

    def nodes(self) -> dict[str, Any]:
        return {
            name: {
                "pid": c.pid,
                "log": str(c.log_path.relative_to(self.folder.path)),
                "exit": c.describe_exit(),
                "cpu_s": None if c.cpu_s is None else round(c.cpu_s, 2),
            }
            for name, c in self.group.children.items()
        }

    def _died(self) -> Outcome | None:
        """A node that exited on its own: a failed run, unless it is a worker's and another
        worker is whole (then the worker is lost: reported, its partner stopped; the learner
        runs its episode again on another worker)."""
        for child in self.group.exited():
            if child.name == NODE_BY_ROLE["learner"].name or child.name in self._lost_nodes:
                continue
            if child.name == BRIDGE.name and self.ready:  # the run goes on without it
                self._lose_live_view(child)
                continue
            namespace = self._worker_of.get(child.name)
            whole = [ns for ns in self.namespaces if ns not in self.lost and self._whole(ns)]
            if namespace is not None and (whole or self.remote):
                self._lose_worker(namespace, child)
                continue
            return Outcome(
                "failed",
                f"{child.name} (pid {child.pid}) died unexpectedly: {child.describe_exit()}",
                [f"last lines of {child.log_path}:", log_tail(child.log_path)],
            )
        return None

    def _lose_live_view(self, child: Any) -> None:
        self._lost_nodes.add(child.name)
        self.live_view_lost = f"{child.name} (pid {child.pid}) died: {child.describe_exit()}"
        self.report_line(f"live view lost: {self.live_view_lost}; the run goes on")
        self.folder.write_status("running", nodes=self.nodes(), live_view_lost=self.live_view_lost)

    def _process(self, name: str) -> str:
        """The process a node runs in (its own, or its worker's when composed)."""
        return self._process_of.get(name, name)

    def _whole(self, namespace: str) -> bool:
        return all(
            self.group.children[self._process(worker_process_name(spec, namespace))].returncode
            is None
            for spec in WORKER_NODES
        )

    def _lose_worker(self, namespace: str, child: Any) -> None:
        reason = f"{child.name} (pid {child.pid}) died: {child.describe_exit()}"
        self.lost[namespace] = reason
        stopped = {child.name}
        for spec in WORKER_NODES:  # the rest of the worker is of no use: stopped by PID
            name = worker_process_name(spec, namespace)
            self._lost_nodes.update((name, self._process(name)))
            if self._process(name) not in stopped:
                self.group.stop(self._process(name))
                stopped.add(self._process(name))
        self.report_line(f"worker {namespace} lost: {reason}; the others go on")
        self.folder.write_status(
            "running",
            nodes=self.nodes(),
            workers_lost=[{"worker": ns, "reason": why} for ns, why in self.lost.items()],
        )

    def run(self, supervisor: Supervisor, report_line: Callable[[str], None]) -> Outcome:
        python, config = sys.executable, self.folder.config
        self.report_line = report_line
        mission = self.resolved.mission
        starts = [
            (spec, worker_process_name(spec, ns), ns)
            for spec, ns in start_order(mission)
            if spec.role != "learner"  # once the others are up
        ]
        if mission.compose_workers:  # one process per worker, at its first node's place
            composed = []
            for spec, name, ns in starts:
                if not spec.per_worker:
                    composed.append((spec, name, ns))
                    continue
                process = worker_process_name(COMPOSED_WORKER, ns)
                self._process_of[name] = process
                if spec is WORKER_NODES[0]:
                    composed.append((COMPOSED_WORKER, process, ns))
            starts = composed
        for spec, name, ns in starts:
            child = self.group.start(name, spec.command(python, config, ns))
            if spec.per_worker:
                self._worker_of[name] = ns
            self.folder.write_status("running", nodes=self.nodes())  # PIDs known at once
            report_line(f"started {name} (pid {child.pid})")
        for ns in self.remote:
            command = remote_command(self.folder, ns, self.domain_id)
            report_line(f"waiting for remote worker {ns}: on its host run {command}")
        ready_since = time.monotonic()
        targets = _managed_targets(self.namespaces)
        self.bring_up = BringUp(
            supervisor.monitor,
            targets,
            lambda target, transition: self._failure_reason(
                self._process(targets[target]), transition
            ),
            report_line,
            lambda target: self._log_tail(self._process(targets[target])),
        )

        def wait_ready() -> Outcome | None:
            died = self._died()
            if died is not None:
                return died
            for target, name in targets.items():  # a lost worker's nodes: not waited for
                if name in self._lost_nodes:
                    self.bring_up.drop(target)
            failure = self.bring_up.step()
            if failure is not None:
                return _failed(failure)
            namespaces = tuple(ns for ns in self.namespaces if ns not in self.lost) + self.remote
            missing = self.bring_up.waiting_for()
            if self.bring_up.done:
                missing = graph_missing(
                    supervisor.monitor, self.resolved, namespaces, live=mission.live
                )
                if not missing:
                    return _READY
            if time.monotonic() - ready_since > self.resolved.mission.startup_timeout:
                return Outcome("failed", f"startup: still waiting for {', '.join(missing)}")
            return None

        try:
            outcome = supervisor.run(wait_ready)
        finally:
            self.bring_up.close()
        if outcome is not _READY:
            return outcome
        self.ready = True
        learner = NODE_BY_ROLE["learner"]
        report_line(f"nodes ready after {time.monotonic() - ready_since:.1f} s")
        child = self.group.start(learner.name, learner.command(python, config))
        self.folder.write_status("running", nodes=self.nodes())
        report_line(f"started {learner.name} (pid {child.pid})")

        def check() -> Outcome | None:
            died = self._died()
            if died is not None:
                return died
            if child.returncode is None:
                return None
            status = supervisor.monitor.snapshot().status
            out = _learner_outcome(status.get("phase"), status.get("error"), child.returncode)
            if out.status != "completed":
                out.details = [f"last lines of {child.log_path}:", log_tail(child.log_path)]
            return out

        return supervisor.run(check)

    def _failure_reason(self, name: str, transition: str) -> str | None:
        """The reason a node's transition failed: its log's ``<transition> failed:`` line
        (logged before the node answers, on unbuffered stderr)."""
        path = self.group.children[name].log_path
        try:
            return failure_in_log(path.read_text(errors="replace"), transition)
        except OSError:
            return None

    def _log_tail(self, name: str) -> list[str]:
        child = self.group.children[name]
        return [f"last lines of {child.log_path}:", log_tail(child.log_path)]

    def stop(self) -> None:
        self.group.stop_all()


class InProcessMission:
    """The nodes in this process, on one MultiThreadedExecutor."""

    def __init__(self, context: Any, mission: MissionConfig | None = None) -> None:
        self.context = context
        self.mission = (mission or MissionConfig(workers=1)).resolved()
        self.namespaces = self.mission.namespaces
        self.nodes_by_name: dict[str, Any] = {}
        self.executor: Any = None
        self.errors: list[BaseException] = []
        self.thread: threading.Thread | None = None

    def nodes(self) -> dict[str, Any]:
        return {name: {"pid": os.getpid(), "in_process": True} for name in self.nodes_by_name}

    def run(self, supervisor: Supervisor, report_line: Callable[[str], None]) -> Outcome:
        from rclpy.executors import MultiThreadedExecutor

        from asv_learner.learner_node import LearnerNode
        from asv_live.bridge_node import FoxgloveBridgeNode
        from asv_mpc_controller.controller_node import MpcControllerNode
        from asv_recording.recorder_node import RecorderNode
        from asv_sim.simulator_node import SimulatorNode

        classes = {
            "recorder": RecorderNode,
            "bridge": FoxgloveBridgeNode,
            "simulator": SimulatorNode,
            "controller": MpcControllerNode,
            "learner": LearnerNode,
        }
        order = start_order(self.mission)
        threads = len(order)  # one per node
        self.executor = MultiThreadedExecutor(num_threads=threads, context=self.context)
        self.executor.add_node(supervisor.monitor)
        learner_spec = NODE_BY_ROLE["learner"]
        for spec, ns in order:  # the learner once the others are up: it starts its worker
            if spec is learner_spec:
                continue
            name = worker_process_name(spec, ns)
            managed = {"autostart": False} if spec.managed else {}
            node = classes[spec.role](context=self.context, namespace=ns, **managed)
            self.nodes_by_name[name] = node
            self.executor.add_node(node)
            report_line(f"created {name}")
        self.thread, self.errors = _spin_in_thread(self.executor)
        targets = _managed_targets(self.namespaces)

        def reason(target: str, transition: str) -> str | None:
            node = self.nodes_by_name[targets[target]]
            return node.configure_error if transition == "configure" else None

        bring_up = BringUp(supervisor.monitor, targets, reason, report_line)
        since, timeout = time.monotonic(), supervisor.mission.startup_timeout

        def wait_ready() -> Outcome | None:
            if self.errors:
                exc = self.errors[0]
                return Outcome("failed", f"the executor stopped: {type(exc).__name__}: {exc}")
            failure = bring_up.step()
            if failure is not None:
                return _failed(failure)
            if bring_up.done:
                return _READY
            if time.monotonic() - since > timeout:
                waiting = ", ".join(bring_up.waiting_for())
                return Outcome("failed", f"startup: still waiting for {waiting}")
            return None

        try:
            outcome = supervisor.run(wait_ready)
        finally:
            bring_up.close()
        if outcome is not _READY:
            return outcome
        learner = classes["learner"](context=self.context, namespace=ROOT)
        self.nodes_by_name[learner_spec.name] = learner
        self.executor.add_node(learner)
        report_line(f"created {learner_spec.name}")

        def check() -> Outcome | None:
            if self.errors:
                exc = self.errors[0]
                return Outcome("failed", f"the executor stopped: {type(exc).__name__}: {exc}")
            if not learner.finished.is_set():
                return None
            return _learner_outcome(learner.status.get("phase"), learner.error, learner.exit_code)

        return supervisor.run(check)

    def stop(self) -> None:
        learner = self.nodes_by_name.get(NODE_BY_ROLE["learner"].name)
        if learner is not None:
            learner.stop()
        if self.executor is not None:
            self.executor.shutdown(timeout_sec=10.0)
        if self.thread is not None:
            self.thread.join(timeout=10.0)
        for name in reversed(list(self.nodes_by_name)):  # the recorder last: closes its files
            self.nodes_by_name.pop(name).destroy_node()


# --- the run -------------------------------------------------------------------------------
def _print(text: str) -> None:
    print(text, flush=True)


def execute(
    args: argparse.Namespace, folder: RunFolder, resolved: ResolvedConfig, domain_id: int
) -> tuple[Outcome, dict[str, Any]]:
    """Start the nodes, supervise them, stop them; the outcome and the nodes' exits."""
    _ros_env_for_this_process(folder, domain_id, args.discovery_range)
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.signals import SignalHandlerOptions

    from asv_bringup.progress import MissionMonitor, ProgressDisplay

    total, updates = _total_episodes(resolved.learner)
    interrupts = Interrupts()
    context = Context()
    with interrupts.installed():
        rclpy.init(
            args=["--ros-args", "--params-file", str(folder.config)] if args.in_process else None,
            context=context,
            domain_id=domain_id,
            signal_handler_options=SignalHandlerOptions.NO,
        )
        display = ProgressDisplay(total, updates, bar=not args.no_progress)
        monitor = MissionMonitor(context=context, workers=resolved.mission.namespaces)
        mission: ProcessMission | InProcessMission
        executor, spin_thread = None, None
        if args.in_process:
            mission = InProcessMission(context, resolved.mission)
        else:
            mission = ProcessMission(folder, resolved, domain_id, args.discovery_range)
            executor = SingleThreadedExecutor(context=context)
            executor.add_node(monitor)
            spin_thread, _ = _spin_in_thread(executor)
        supervisor = Supervisor(monitor, resolved.mission, interrupts, display)
        try:
            outcome = mission.run(supervisor, display.message)
        except Exception as exc:  # stop the nodes and report it like any other failure
            outcome = Outcome(
                "failed", f"runner error: {type(exc).__name__}: {exc}", [traceback.format_exc()]
            )
        finally:
            display.close()
            _print("mission: stopping every node")
            mission.stop()
            if executor is not None and spin_thread is not None:
                executor.shutdown(timeout_sec=5.0)
                spin_thread.join(timeout=5.0)
            monitor.destroy_node()
            rclpy.try_shutdown(context=context)
    for lost in learner_lost_workers(monitor.snapshot().status):
        supervisor.learner_lost[lost["worker"]] = lost
    outcome.learner_lost = list(supervisor.learner_lost.values())
    return outcome, mission.nodes()


def _print_live_view(folder: RunFolder, resolved: ResolvedConfig) -> None:
    layout = write_live_layout(folder, resolved)
    url = live_url(resolved)
    where = (
        f"the port the bridge picks: logs/{BRIDGE.name}.log" if resolved.bridge.port == 0 else url
    )
    _print(
        f"mission: live view on {url}: in Foxglove, Open connection > Foxglove WebSocket > "
        f"{where}; layout (Layout > Import from file): {layout}"
    )
    folder.write_status("running", live_view=url, live_layout=str(layout))


def run(args: argparse.Namespace) -> int:
    try:
        folder, resolved = prepare(args)
    except ConfigError as exc:
        print(f"mission: invalid configuration: {exc}", file=sys.stderr)
        return 2
    from asv_bringup.report import format_summary, software_versions, write_report

    mode = "in_process" if args.in_process else "processes"
    if args.in_process and resolved.mission.remote_workers:
        print(
            "mission: invalid configuration: remote_workers need separate processes "
            "(not --in-process)",
            file=sys.stderr,
        )
        return 2
    started = time.monotonic()
    domain_id, domain_lock = claim_domain_id(args.domain_id)
    try:
        folder.write_status(
            "running",
            preset=resolved.mission.preset,
            mode=mode,
            workers=list(resolved.mission.namespaces),
            remote_workers=list(resolved.mission.remote_namespaces),
            domain_id=domain_id,
            discovery_range=args.discovery_range,
            command=[sys.executable, "-m", "asv_bringup.mission", *sys.argv[1:]],
            started_utc=utc_now(),
            load_start=list(os.getloadavg()),  # the machine's load (asv_bringup.results)
            cpu_count=os.cpu_count(),
            software=software_versions(),
            inputs=resolved.inputs,
        )
        _print(
            f"mission: run folder {folder.path} (preset {resolved.mission.preset}, {mode}, "
            f"{resolved.mission.workers} worker(s), ROS_DOMAIN_ID {domain_id})"
        )
        if resolved.mission.live:
            _print_live_view(folder, resolved)
        outcome, nodes = execute(args, folder, resolved, domain_id)
    finally:
        domain_lock.close()
    wall = time.monotonic() - started
    for line in outcome.details:
        print(line, file=sys.stderr)
    folder.write_status(
        outcome.status,
        reason=outcome.reason,
        finished_utc=utc_now(),
        load_end=list(os.getloadavg()),
        wall_time_s=round(wall, 3),
        nodes=nodes,
        learner_workers_lost=outcome.learner_lost,
    )
    # the signal handlers are the defaults again: Ctrl-C now only cuts the report short
    try:
        summary = write_report(folder.path, figures=resolved.mission.figures)
    except KeyboardInterrupt:
        _print(
            f"mission: report interrupted; rebuild it: python -m asv_bringup.report {folder.path}"
        )
        return EXIT_CODES["interrupted"]
    except Exception as exc:  # the run's outcome stands; the report is rebuilt apart
        print(
            f"mission: the report failed: {type(exc).__name__}: {exc}; rebuild it: "
            f"python -m asv_bringup.report {folder.path}",
            file=sys.stderr,
        )
        _print(f"run {outcome.status}: {outcome.reason}")
        return EXIT_CODES[outcome.status]
    folder.write_status(
        outcome.status,
        consistent=summary.consistent,
        problems=summary.problems,
        report_time_s=round(time.monotonic() - started - wall, 3),
    )
    _print(format_summary(summary))
    cpu = {name: node["cpu_s"] for name, node in nodes.items() if node.get("cpu_s") is not None}
    if cpu:  # where the machine's time went (separate processes only)
        _print("CPU time per node: " + ", ".join(f"{n} {t:.1f} s" for n, t in cpu.items()))
    if outcome.status == "interrupted":
        state = "consistent" if summary.consistent else "with problems (see above)"
        _print(f"mission: interrupted; every node stopped; run folder {state}: {folder.path}")
    return EXIT_CODES[outcome.status]


def main(argv: list[str] | None = None) -> int:
    return run(parse_args(argv))


__all__ = [
    "execute",
    "graph_missing",
    "live_url",
    "main",
    "parse_args",
    "prepare",
    "prepare_run",
    "run",
    "run_specific",
    "write_live_layout",
]

if __name__ == "__main__":
    sys.exit(main())
