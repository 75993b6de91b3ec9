"""The environment a process needs before rclpy starts (the recorder, replay).

``./asv`` exports both; a process started otherwise (``ros2 run``, a test's child) gets
LOCALHOST discovery unless its caller chose a range, and a log dir when it has none (rclpy
fails to start without a usable one, e.g. with HOME unset).
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def ensure_ros_env() -> None:
    """Defaults a process needs before rclpy starts: LOCALHOST discovery and a log dir."""
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    if not any(os.environ.get(name) for name in ("ROS_LOG_DIR", "ROS_HOME", "HOME")):
        os.environ["ROS_LOG_DIR"] = str(Path(tempfile.gettempdir()) / "ros_log")


__all__ = ["ensure_ros_env"]
