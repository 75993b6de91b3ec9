"""CPU time per message of rclpy's executors against the node's number of subscriptions.

One node subscribes (raw, with the matched/lost event callbacks the recorder uses) to one
busy topic and to E idle ones, publishes on the busy topic and spins once per message. The
figure is the process CPU time per publish + spin_once, for the classic
``SingleThreadedExecutor`` and rclpy's ``EventsExecutor`` (``asv_common.executors``),
alternated in one run so both see the same machine.

    .venv/bin/python benchmarks/executor_overhead.py --idle 8 24 --messages 3000
"""

from __future__ import annotations

import argparse
import time

from asv_common.ros_env import ensure_ros_env


def cpu_per_message(kind: str, idle: int, messages: int, domain_id: int) -> tuple[float, int]:
    """(CPU µs per publish + spin_once, messages received) for one executor kind."""
    import rclpy
    from rclpy.context import Context
    from rclpy.event_handler import SubscriptionEventCallbacks

    from asv_common.executors import make_executor
    from asv_msgs.msg import VesselState

    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    node = rclpy.create_node("executor_overhead", context=context)
    executor = make_executor(context, kind=kind)
    received = [0]

    def on_message(data: bytes) -> None:
        received[0] += 1

    try:
        for topic in [f"idle_{i}" for i in range(idle)] + ["busy"]:
            events = SubscriptionEventCallbacks(matched=lambda info: None, message_lost=print)
            node.create_subscription(
                VesselState, topic, on_message, 100, raw=True, event_callbacks=events
            )
        node.create_timer(0.1, lambda: None)
        publisher = node.create_publisher(VesselState, "busy", 100)
        executor.add_node(node)
        msg = VesselState()
        for _ in range(50):  # matched and warm
            publisher.publish(msg)
            executor.spin_once(timeout_sec=0.05)
        received[0] = 0
        started = time.process_time()
        for _ in range(messages):
            publisher.publish(msg)
            executor.spin_once(timeout_sec=0.05)
        return (time.process_time() - started) / messages * 1e6, received[0]
    finally:
        executor.shutdown()
        node.destroy_node()
        rclpy.try_shutdown(context=context)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--idle", type=int, nargs="+", default=[8, 24], help="idle subscriptions")
    ap.add_argument("--messages", type=int, default=3000)
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--domain-id", type=int, default=97)
    args = ap.parse_args()
    ensure_ros_env()
    for idle in args.idle:
        for _ in range(args.repeats):
            for kind in ("single", "events"):
                us, got = cpu_per_message(kind, idle, args.messages, args.domain_id)
                print(
                    f"{kind:6s} executor, {idle + 1:3d} subscriptions: {us:7.1f} µs CPU per "
                    f"message ({got} of {args.messages} received)",
                    flush=True,
                )


if __name__ == "__main__":
    main()
