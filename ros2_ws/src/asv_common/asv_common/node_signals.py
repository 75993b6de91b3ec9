"""SIGINT stops a node through rclpy, never as a KeyboardInterrupt at a random line.

rclpy's signal handler shuts the context down (spin returns with ExternalShutdownException)
and then calls the handler it replaced: Python's default one, which raises KeyboardInterrupt
at whatever line the main thread runs next. When that is the node's shutdown path — after
spin has already returned — the exception escapes it (measured: a simulator stopped by one
SIGINT under a CPU hog exited 1 with a KeyboardInterrupt raised inside the logging call of
its final "simulator stopped" line). Call ``sigint_stops_through_rclpy()`` before
``rclpy.init``: the replaced handler is then a no-op, and rclpy's shutdown is the one way a
SIGINT stops the node."""

from __future__ import annotations

import signal
from collections.abc import Callable, Sequence
from types import FrameType
from typing import Any

from asv_common import gc_freeze
from asv_common.executors import make_executor
from asv_common.ros_env import ensure_ros_env


def _ignore(signum: int, frame: FrameType | None) -> None:
    """Python's part of a SIGINT: nothing (rclpy's handler shuts the context down)."""


def sigint_stops_through_rclpy() -> None:
    """Before ``rclpy.init``: Python's SIGINT handler becomes a no-op (see the module)."""
    signal.signal(signal.SIGINT, _ignore)


def spin_until_shutdown(
    make_node: Callable[[], Any] | Sequence[Callable[[], Any]],
    name: str,
    *,
    args: list[str] | None = None,
    stopped_line: Callable[[Any], str] | None = None,
    fatal: tuple[type[BaseException], ...] = (),
    executor_kind: str | None = None,
) -> None:
    """A spinning node's ``main``: SIGINT/SIGTERM stop it through rclpy (exit 0), an invalid
    configuration (ConfigError) or one of ``fatal`` exits 1 with ``<name>: <reason>`` on
    stderr and no traceback; ``stopped_line(node)`` is logged at the end (not through the
    node's logger: its /rosout publisher dies with the context). ``make_node`` may be several
    factories: their nodes share the process, its context and executor (composed, e.g. a
    worker's simulator and controller), created in order and destroyed in reverse.
    ``executor_kind``: "single" for a node that needs what the events executor lacks (guard
    conditions); by default the one ``asv_common.executors`` chooses."""
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from asv_common.config_io import ConfigError

    factories = [make_node] if callable(make_node) else list(make_node)
    ensure_ros_env()
    gc_freeze.enable_for_this_process()  # the node freezes its objects after configure
    sigint_stops_through_rclpy()  # before init: rclpy's handler chains to it
    rclpy.init(args=args)
    nodes: list[Any] = []
    executor = make_executor(kind=executor_kind)  # spun in a loop: the events one's spin() hangs
    try:
        for factory in factories:
            nodes.append(factory())
            executor.add_node(nodes[-1])
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ConfigError as exc:
        raise SystemExit(f"{name}: invalid configuration: {exc}") from exc
    except fatal as exc:
        raise SystemExit(f"{name}: {exc}") from exc
    except RuntimeError:
        # SIGINT shuts the context down asynchronously; spin can then fail to build its wait
        # set ("context is not valid", ros2/ros2cli#854). That is a shutdown, not an error.
        if rclpy.ok():
            raise
    finally:
        for node in reversed(nodes):
            if stopped_line is not None:
                rclpy.logging.get_logger(f"{node.get_name()}.exit").info(stopped_line(node))
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()


__all__ = ["sigint_stops_through_rclpy", "spin_until_shutdown"]
