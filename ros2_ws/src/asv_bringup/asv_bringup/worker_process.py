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

from asv_common.node_signals import spin_until_shutdown


def main(args: list[str] | None = None) -> None:
    from asv_mpc_controller.controller_node import MpcControllerNode
    from asv_sim.simulator_node import SimulatorNode

    spin_until_shutdown((SimulatorNode, MpcControllerNode), "asv_worker", args=args)


if __name__ == "__main__":
    main()
