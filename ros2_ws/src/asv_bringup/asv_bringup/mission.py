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

This module is the command line and the run (``run``, ``execute``); the run folder comes from
``mission_prepare``, the supervision loop and outcomes from ``mission_supervisor``, the two
back ends from ``mission_processes`` and ``mission_in_process``, the graph condition and the
worker nodes' names from ``mission_graph``.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
import traceback
from pathlib import Path
from typing import Any

from asv_bringup.mission_in_process import InProcessMission
from asv_bringup.mission_prepare import live_url, prepare_run, write_live_layout
from asv_bringup.mission_processes import ProcessMission
from asv_bringup.mission_supervisor import (
    EXIT_CODES,
    Interrupts,
    Outcome,
    Supervisor,
    learner_lost_workers,
    spin_in_thread,
    total_episodes,
)
from asv_bringup.params_file import parse_override
from asv_bringup.presets import MISSION_NODE, NODE_BY_ROLE, preset_names
from asv_bringup.process_group import DISCOVERY_RANGES, claim_domain_id
from asv_bringup.resolution import ResolvedConfig
from asv_bringup.run_folder import RunFolder, utc_now
from asv_common.config_io import ConfigError

BRIDGE = NODE_BY_ROLE["bridge"]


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
        help="preset name: quick (default), parameter_space (13 updates of the default estimator), "
        "paper (the paper's LSTD-DPG, 13 updates) or paper_whitened (its compatible DPG "
        "with the exploration it used)",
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


def prepare(args: argparse.Namespace) -> tuple[RunFolder, ResolvedConfig]:
    return prepare_run(
        preset=args.preset, config=args.config, runs_dir=args.runs_dir, overrides=_overrides(args)
    )


def _ros_env_for_this_process(folder: RunFolder, domain_id: int, discovery: str) -> None:
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = discovery
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    os.environ.setdefault("ROS_LOG_DIR", str(folder.ros_logs))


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

    total, updates = total_episodes(resolved.learner)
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
            spin_thread, _ = spin_in_thread(executor)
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


__all__ = ["execute", "main", "parse_args", "prepare", "run"]

if __name__ == "__main__":
    sys.exit(main())
