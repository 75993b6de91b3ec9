"""A SIGINT stops a node through rclpy's shutdown, not as a KeyboardInterrupt."""

from __future__ import annotations

import subprocess
import sys

SCRIPT = """
import os, signal, sys, time
import rclpy
import rclpy.logging
from asv_common.node_signals import sigint_stops_through_rclpy
if sys.argv[1] == "fixed":
    sigint_stops_through_rclpy()
else:  # Python's own default, also when this process inherited SIGINT ignored (nohup, &)
    signal.signal(signal.SIGINT, signal.default_int_handler)
rclpy.init()
os.kill(os.getpid(), signal.SIGINT)
deadline = time.monotonic() + 10.0
while rclpy.ok() and time.monotonic() < deadline:
    time.sleep(0.01)
# the shutdown path a node runs after spin returned: logging must not be interrupted
rclpy.logging.get_logger("probe").info("stopped")
print("context ok:", rclpy.ok(), flush=True)
rclpy.try_shutdown()
"""


def _run(mode: str, env: dict[str, str]) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-c", SCRIPT, mode],
        env=env,
        capture_output=True,
        text=True,
        timeout=60,
        check=False,
    )


def test_sigint__shuts_rclpy_down_and_raises_no_keyboard_interrupt(subprocess_env):
    fixed = _run("fixed", subprocess_env())
    assert fixed.returncode == 0, fixed.stdout + fixed.stderr
    assert "context ok: False" in fixed.stdout  # rclpy's handler did shut the context down
    assert "KeyboardInterrupt" not in fixed.stderr
    # without it Python's default handler raises KeyboardInterrupt at the next line
    default = _run("default", subprocess_env())
    assert default.returncode != 0 and "KeyboardInterrupt" in default.stderr, default.stderr
