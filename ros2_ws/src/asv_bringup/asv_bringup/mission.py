"""SMOKE RUN placeholder for the mission runner (the real runner replaces this module).

It checks that the stack's foundation works end to end: every asv_msgs type imports, an rclpy
node starts in a fresh Context, and one VesselState published on a private topic arrives back
at the same node intact. Exit status 0 when it arrived, 1 otherwise.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path

# Before rclpy starts: LOCALHOST discovery (default discovery multicasts off the machine), and a
# log dir when rclpy would find none (it fails to init without ROS_LOG_DIR, ROS_HOME or HOME).
os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
if not any(os.environ.get(name) for name in ("ROS_LOG_DIR", "ROS_HOME", "HOME")):
    os.environ["ROS_LOG_DIR"] = str(Path(tempfile.gettempdir()) / "ros_log")

MESSAGE_TYPES = ("VesselState", "ThrusterCommand", "PolicySensitivity", "LearningUpdate")
SERVICE_TYPES = ("ResetEpisode",)


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(
        prog="asv mission",
        description=(
            "SMOKE RUN (placeholder until the mission runner lands): imports every asv_msgs "
            "type, starts an rclpy node in a fresh Context, publishes one VesselState to itself "
            "and reports whether it arrived. It runs no simulation and no learning."
        ),
    )
    parser.add_argument(
        "--timeout", type=float, default=10.0, help="seconds to wait for the message (default 10)"
    )
    return parser.parse_args(argv)


def run_smoke(timeout: float) -> bool:
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.qos import QoSDurabilityPolicy, QoSProfile, QoSReliabilityPolicy

    from asv_msgs import msg as msg_module
    from asv_msgs import srv as srv_module

    for name in MESSAGE_TYPES:
        getattr(msg_module, name)()
    for name in SERVICE_TYPES:
        service = getattr(srv_module, name)
        service.Request()
        service.Response()
    print(f"smoke: imported asv_msgs {', '.join(MESSAGE_TYPES + SERVICE_TYPES)}")

    sent = msg_module.VesselState()
    sent.header.frame_id = "ned"
    sent.episode = 1
    sent.step = 0
    sent.eta = [1.0, -2.0, 0.5]
    sent.nu = [0.1, 0.0, -0.01]
    sent.mode = msg_module.VesselState.MODE_PATH_FOLLOWING

    context = Context()
    rclpy.init(context=context)
    received = []
    try:
        node = Node("asv_mission_smoke", context=context)
        qos = QoSProfile(
            depth=10,
            reliability=QoSReliabilityPolicy.RELIABLE,
            durability=QoSDurabilityPolicy.TRANSIENT_LOCAL,
        )
        topic = f"asv_smoke_{os.getpid()}/vessel_state"
        node.create_subscription(msg_module.VesselState, topic, received.append, qos)
        publisher = node.create_publisher(msg_module.VesselState, topic, qos)
        sent.header.stamp = node.get_clock().now().to_msg()
        executor = SingleThreadedExecutor(context=context)
        executor.add_node(node)
        start = time.monotonic()
        publisher.publish(sent)
        while not received and time.monotonic() - start < timeout:
            executor.spin_once(timeout_sec=0.05)
        elapsed = time.monotonic() - start
        executor.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=context)

    if received and received[0] == sent:
        print(f"smoke: VesselState arrived intact after {elapsed * 1000:.1f} ms on /{topic}")
        return True
    if received:
        print(f"smoke: VesselState arrived but differs: {received[0]}", file=sys.stderr)
    else:
        print(f"smoke: no VesselState arrived within {timeout} s", file=sys.stderr)
    return False


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    return 0 if run_smoke(args.timeout) else 1


if __name__ == "__main__":
    sys.exit(main())
