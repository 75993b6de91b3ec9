"""The managed bring-up as an executable: what ``ros2 launch asv_bringup mission.launch.py``
runs beside the simulators and controllers it starts unconfigured.

    ros2 run asv_bringup bring_up [--timeout S] NODE [NODE ...]
    python -m asv_bringup.bring_up --timeout 120 /asv_simulator /asv_mpc_controller

Runs the mission runner's own bring-up, ``asv_bringup.managed.BringUp``, to its end: every
NODE (a fully qualified name) configured, then every one activated, over their lifecycle
services, with the recovery of ``asv_common.lifecycle.LifecycleClient`` (an outcome whose
answer and event were both lost is asked for with get_state, the transition requested again
at its start state). A node whose transition fails stops it with the node and its reason:
the ``configure failed: <reason>`` line the node logged, read from ``/rosout``
(``asv_bringup.rosout_reasons``; waited for up to ``REASON_WAIT`` s after the failed answer).

Output: a line per phase done on stdout (``configured /a, /b in 3.2 s``); a failure as one
line ``asv_bring_up: <reason>`` on stderr, the reason worded as the runner words it
(``bring-up stopped: /asv_mpc_controller failed to configure: <reason>``, or after
``--timeout`` s without an end ``startup: still waiting for /asv_simulator to configure``).
The launch file reads it back with ``failure_in_output``.

Exit status: 0 every node active; 1 a node failed, or the timeout passed; 2 bad arguments;
130 interrupted (SIGINT/SIGTERM: the launch shutting down).
"""

from __future__ import annotations

import argparse
import sys
import time
from collections.abc import Callable, Sequence
from typing import Any

from asv_bringup.managed import BringUp, BringUpFailure
from asv_bringup.presets import MissionConfig
from asv_common.lifecycle import LifecycleClient

#: the node name of the bring-up, and the prefix of its failure line on stderr
NAME = "asv_bring_up"
#: s between two looks at the outcomes (the executor wakes earlier for each message)
POLL = 0.1
#: s a failed transition's reason is waited for on /rosout after the failed answer
REASON_WAIT = 2.0
EXIT_FAILED, EXIT_INTERRUPTED = 1, 130


def failure_line(reason: str) -> str:
    """The line the executable prints for a failure (``failure_in_output`` reads it)."""
    return f"{NAME}: {reason}"


def failure_in_output(text: bytes | str) -> str | None:
    """The reason of the last failure line in the executable's output ``text``, or None."""
    text = text.decode(errors="replace") if isinstance(text, bytes) else text
    found = None
    for line in text.splitlines():
        if line.startswith(f"{NAME}: "):
            found = line[len(NAME) + 2 :].strip()
    return found


def bring_up(
    context: Any,
    targets: Sequence[str],
    timeout: float,
    report_line: Callable[[str], None] = print,
    client: Callable[[Any, str], Any] = LifecycleClient,
) -> BringUpFailure | None:
    """Configure, then activate, ``targets`` from a node on ``context`` (initialised by the
    caller); None once every one is active, else the failure (a node's, or the timeout's).
    A shutdown of ``context`` meanwhile raises rclpy's ExternalShutdownException. ``client``:
    a node's lifecycle client, as ``BringUp`` takes it."""
    from rclpy.executors import ExternalShutdownException
    from rclpy.node import Node

    from asv_bringup.rosout_reasons import RosoutReasons
    from asv_common.executors import make_executor

    node = Node(NAME, context=context)
    executor = make_executor(context)  # spun in a loop: the events one's spin() hangs
    executor.add_node(node)
    logged = RosoutReasons(node, targets)

    def spin_once(timeout_sec: float) -> None:
        try:
            executor.spin_once(timeout_sec=timeout_sec)
        except RuntimeError:
            # a signal shuts the context down asynchronously; the wait set can then fail to
            # build ("context is not valid", ros2/ros2cli#854): a shutdown, not an error
            if context.ok():
                raise
        if not context.ok():
            raise ExternalShutdownException()

    def reason_of(target: str, transition: str) -> str | None:
        deadline = time.monotonic() + REASON_WAIT
        while (found := logged.reason(target, transition)) is None:
            if time.monotonic() >= deadline:
                return None
            spin_once(POLL)
        return found

    managed = BringUp(node, targets, reason_of, report_line, client=client)
    deadline = time.monotonic() + timeout
    try:
        while True:
            spin_once(POLL)
            failure = managed.step()
            if failure is not None:
                return failure
            if managed.done:
                return None
            if time.monotonic() > deadline:
                waiting = ", ".join(managed.waiting_for())
                return BringUpFailure(f"startup: still waiting for {waiting}")
    finally:
        managed.close()
        logged.destroy()
        executor.shutdown()
        node.destroy_node()


def parse_args(argv: Sequence[str]) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="bring_up",
        description="Configure, then activate, managed (lifecycle) nodes: the mission's "
        "bring-up (asv_bringup.managed), as ros2 launch runs it.",
    )
    parser.add_argument(
        "nodes",
        nargs="+",
        metavar="NODE",
        help="fully qualified name, e.g. /worker_0/asv_simulator",
    )
    parser.add_argument(
        "--timeout",
        type=float,
        default=MissionConfig.startup_timeout,
        help="s until every node is active (default: asv_mission.startup_timeout's default, "
        "%(default)s)",
    )
    args = parser.parse_args(list(argv))
    if not args.timeout > 0.0:
        parser.error("--timeout must be > 0")
    if any(not n.startswith("/") for n in args.nodes):
        parser.error("each NODE is a fully qualified name (starts with /)")
    return args


def main(argv: list[str] | None = None) -> int:
    from asv_common.node_signals import sigint_stops_through_rclpy
    from asv_common.ros_env import ensure_ros_env

    ensure_ros_env()
    import rclpy
    from rclpy.executors import ExternalShutdownException
    from rclpy.utilities import remove_ros_args

    argv = list(sys.argv[1:] if argv is None else argv)
    args = parse_args(remove_ros_args([NAME, *argv])[1:])
    sigint_stops_through_rclpy()  # before init: rclpy's handler chains to it
    rclpy.init(args=[NAME, *argv])
    try:
        failure = bring_up(
            rclpy.get_default_context(),
            args.nodes,
            args.timeout,
            lambda line: print(line, flush=True),
        )
    except (KeyboardInterrupt, ExternalShutdownException):
        return EXIT_INTERRUPTED
    finally:
        rclpy.try_shutdown()
    if failure is None:
        return 0
    print(failure_line(failure.reason), file=sys.stderr, flush=True)
    return EXIT_FAILED


__all__ = [
    "EXIT_FAILED",
    "EXIT_INTERRUPTED",
    "NAME",
    "bring_up",
    "failure_in_output",
    "failure_line",
    "main",
    "parse_args",
]

if __name__ == "__main__":
    sys.exit(main())
