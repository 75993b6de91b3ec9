"""One worker -- a simulator and an MPC controller node -- in one process, on one executor.

    python -m asv_bringup.worker_process --ros-args --params-file CONFIG.yaml -r __ns:=/worker_0

The same two nodes as ``asv_sim.simulator_node`` and ``asv_mpc_controller.controller_node``
(their parameters, topics and services), composed as ROS 2 components are: one context, so
Fast DDS delivers the state and the command between them inside the process (one
participant) instead of through the loopback. The nodes stay separately runnable; this only
saves the per-step delivery between processes (measured: ``benchmarks/ros_overhead.py
--composed``, docs/scaling.md). SIGINT/SIGTERM stop both (exit 0); an invalid configuration of
either exits 1 naming it.
"""

from __future__ import annotations

import sys

from asv_common import gc_freeze
from asv_common.config_io import ConfigError
from asv_common.executors import make_executor
from asv_common.node_signals import sigint_stops_through_rclpy
from asv_common.ros_env import ensure_ros_env


def main(args: list[str] | None = None) -> None:
    import rclpy
    from rclpy.executors import ExternalShutdownException

    from asv_mpc_controller.controller_node import MpcControllerNode
    from asv_sim.simulator_node import SimulatorNode

    ensure_ros_env()
    gc_freeze.enable_for_this_process()
    sigint_stops_through_rclpy()
    rclpy.init(args=args if args is not None else sys.argv)
    nodes: list = []
    executor = make_executor()
    try:
        for make in (SimulatorNode, MpcControllerNode):
            nodes.append(make())
            executor.add_node(nodes[-1])
        while rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except ConfigError as exc:
        raise SystemExit(f"asv_worker: invalid configuration: {exc}") from exc
    except RuntimeError:
        if rclpy.ok():  # a shutdown while spinning is not an error (see node_signals)
            raise
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        executor.shutdown()
        rclpy.try_shutdown()


if __name__ == "__main__":
    main()
