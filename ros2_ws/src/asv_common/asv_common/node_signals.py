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
from types import FrameType


def _ignore(signum: int, frame: FrameType | None) -> None:
    """Python's part of a SIGINT: nothing (rclpy's handler shuts the context down)."""


def sigint_stops_through_rclpy() -> None:
    """Before ``rclpy.init``: Python's SIGINT handler becomes a no-op (see the module)."""
    signal.signal(signal.SIGINT, _ignore)


__all__ = ["sigint_stops_through_rclpy"]
