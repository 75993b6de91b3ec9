"""Per-step cost of an episode through the nodes vs the ROS-free closed loop, same seeds.

Starts W workers (a simulator and an MPC controller process each: ``/worker_i``, or the root
namespace for W = 1) on a ROS domain of its own with LOCALHOST discovery, and a learner node
in this process that runs exploration-free episode specs at theta_0 on them (the learner's own
``run_many``: theta push, reset, collection, screening). The same specs run ROS-free in this
process (``ClosedLoopRunner``, sensitivities computed as the controller computes them),
interleaved with the ROS episodes so both see the same machine load. A probe subscribes to
the workers' ``policy_sensitivity`` and reports what the controller spent per step (solve,
sensitivity), so the rest of a ROS step is the plumbing: messages, executors, the simulator
step.

    .venv/bin/python benchmarks/ros_overhead.py --seeds 0 1 2 --repeats 2
    .venv/bin/python benchmarks/ros_overhead.py --workers 2 --seeds 0 1 2 3   # per-worker times
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import yaml

from asv_bringup.process_group import ProcessGroup, claim_domain_id, ros_environment
from asv_common import names
from asv_common.workers import join_name, mission_namespaces
from asv_learner.experiment import evaluation_seeds
from asv_learner.rollout import ClosedLoopRunner, EpisodeSpec, RolloutSetup
from asv_mpc_controller.theta import THETA_0


def _median(values: list[float]) -> float:
    return float(np.median(values)) if values else float("nan")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2], help="evaluation seeds")
    ap.add_argument("--repeats", type=int, default=1, help="rounds over the seeds")
    ap.add_argument("--workers", type=int, default=1, help="W worker processes pairs")
    ap.add_argument("--step-cap", type=int, default=None, help="shorter episodes")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument(
        "--composed",
        action="store_true",
        help="each worker's simulator and controller in one process (asv_bringup.worker_process)",
    )
    args = ap.parse_args()

    tmp = Path(tempfile.mkdtemp(prefix="asv-ros-overhead-"))
    scenario = None
    if args.step_cap:
        scenario = tmp / "scenario.yaml"
        scenario.write_text(yaml.safe_dump({"step_cap": args.step_cap}))
    namespaces = mission_namespaces(args.workers)
    specs = [
        EpisodeSpec(tuple(THETA_0), s, transitions=True, tag=f"seed {s}")
        for s in evaluation_seeds(0, max(args.seeds) + 1)
    ]
    specs = [specs[i] for i in args.seeds]
    domain_id, lock = claim_domain_id()
    env = ros_environment(domain_id, tmp / "ros_log", os.environ)
    os.environ.update({k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID")})
    os.environ.setdefault("ROS_LOG_DIR", str(tmp / "ros_log"))
    params = {"scenario_file": str(scenario)} if scenario else {}
    config = tmp / "config.yaml"
    config.write_text(
        yaml.safe_dump(
            {
                "/**/asv_simulator": {"ros__parameters": {**params, "resend_period": 0.0}},
                "/**/asv_mpc_controller": {"ros__parameters": params},
            }
        )
    )
    group = ProcessGroup(env, tmp / "logs")
    modules = (("asv_sim.simulator_node", "sim"), ("asv_mpc_controller.controller_node", "ctrl"))
    if args.composed:
        modules = (("asv_bringup.worker_process", "worker"),)
    for ns in namespaces:
        for module, name in modules:
            argv = [sys.executable, "-m", module, "--ros-args", "--params-file", str(config)]
            if ns != "/":
                argv += ["-r", f"__ns:={ns}"]
            group.start(f"{ns.strip('/') or 'root'}.{name}", argv)

    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.node import Node
    from rclpy.parameter import Parameter

    from asv_common.executors import executor_kind, make_executor
    from asv_common.qos import reliable_qos
    from asv_learner.learner_node import LearnerNode
    from asv_msgs.msg import PolicySensitivity, VesselState

    context = Context()
    rclpy.init(context=context, domain_id=domain_id)
    compute: dict[str, dict[tuple[int, int], float]] = {ns: {} for ns in namespaces}
    # publish times (source timestamps, ns, this host's clock) of each step's state and
    # policy output: where a step's time goes between the two processes
    published: dict[str, dict[tuple[str, int, int], int]] = {ns: {} for ns in namespaces}
    probe = Node("overhead_probe", context=context)
    for ns in namespaces:

        def keep(msg: PolicySensitivity, info: dict, ns: str = ns) -> None:
            compute[ns][(msg.episode, msg.step)] = msg.solve_time + msg.sensitivity_time
            published[ns][("policy", msg.episode, msg.step)] = info["source_timestamp"]

        def keep_state(msg: VesselState, info: dict, ns: str = ns) -> None:
            published[ns][("state", msg.episode, msg.step)] = info["source_timestamp"]

        probe.create_subscription(
            PolicySensitivity, join_name(ns, names.POLICY_SENSITIVITY), keep, reliable_qos(1000)
        )
        probe.create_subscription(
            VesselState, join_name(ns, names.VESSEL_STATE), keep_state, reliable_qos(1000)
        )
    learner = LearnerNode(
        context=context,
        autostart=False,
        parameter_overrides=[
            Parameter("workers", value=list(namespaces)),
            Parameter("discover_workers", value=False),
            Parameter("checkpoint_path", value=str(tmp / "unused.json")),
            Parameter("output_match_timeout", value=0.0),
            Parameter("startup_timeout", value=180.0),
        ],
    )
    # the learner on the executor its process spins in a mission (asv_common.executors); the
    # probe on the classic one, which passes the message info (source timestamps) it reads
    learner_executor = make_executor(context)
    probe_executor = SingleThreadedExecutor(context=context)
    learner_executor.add_node(learner)
    probe_executor.add_node(probe)
    stop = threading.Event()

    def spin(executor: object) -> None:
        while not stop.is_set() and context.ok():
            executor.spin_once(timeout_sec=0.1)

    spinners = [
        threading.Thread(target=spin, args=(e,), daemon=True)
        for e in (learner_executor, probe_executor)
    ]
    for thread in spinners:
        thread.start()
    rows: list[dict] = []
    ros_cpu: list[float] = []  # this process (learner + probe) during the ROS batches
    try:
        learner._wait_for_peers()
        runner = ClosedLoopRunner(RolloutSetup(scenario_file=str(scenario) if scenario else None))
        runner.run(specs[0])  # builds the MPC once (like the controller's start-up)
        learner.run_many(specs[:1] * len(namespaces))  # every controller's first solve
        for rnd in range(args.repeats):
            # ROS-free episode by episode; ROS: the batch of specs on the W workers at once
            free = []
            for spec in specs:
                out = runner.run(spec)
                free.append(
                    {
                        "seed": spec.seed,
                        "K": out.steps,
                        "wall": out.wall_time,
                        "compute": out.compute_time,
                        "J": out.cost,
                    }
                )
            started, cpu = time.perf_counter(), time.process_time()
            outs = learner.run_many(specs)
            batch_wall = time.perf_counter() - started
            ros_cpu.append(time.process_time() - cpu)
            ran_on = {r.tag: r.worker for r in learner._update_records[-len(specs) :]}
            for f, out in zip(free, outs, strict=True):
                ns = ran_on[out.spec.tag]
                rows.append(
                    {
                        "round": rnd,
                        **f,
                        "worker": ns,
                        "ros_K": out.steps,
                        "ros_wall": out.wall_time,
                        "ros_J": out.cost,
                        "batch_wall": batch_wall,
                    }
                )
    finally:
        learner.stop()
        stop.set()
        for thread in spinners:
            thread.join(timeout=5.0)
        learner_executor.shutdown()
        probe_executor.shutdown()
        group.stop_all()
        lock.close()
    # what the controllers spent per step (their own clocks), by worker; the first
    # (warm-up) episode of each is left out
    per_step_compute = {
        ns: float(np.mean([t for (e, _), t in c.items() if e > 1])) for ns, c in compute.items()
    }
    free_step = [r["wall"] / r["K"] for r in rows]
    ros_step = [r["ros_wall"] / r["ros_K"] for r in rows]
    print(f"{'round':>5} {'seed':>11} {'K':>4} {'free ms/step':>12} {'ROS ms/step':>11} "
          f"{'ratio':>6} {'worker':>10} {'|J - J_ROS|':>11}")  # fmt: skip
    for r, f, o in zip(rows, free_step, ros_step, strict=True):
        print(
            f"{r['round']:>5} {r['seed']:>11} {r['K']:>4} {f * 1e3:>12.2f} {o * 1e3:>11.2f} "
            f"{o / f:>6.3f} {r['worker']:>10} {abs(r['J'] - r['ros_J']):>11.3g}"
        )
    # per step k (warm-up episodes left out): controller side = policy published - state k
    # published (delivery, callback, solve, sensitivity, message); simulator side = state k+1
    # published - policy k published (command delivery, callback, simulator step, message)
    sides: dict[str, list[float]] = {"controller": [], "simulator": []}
    for times in published.values():
        for (kind, episode, step), t in times.items():
            if kind != "policy" or episode <= 1:
                continue
            state, following = (
                times.get(("state", episode, step)),
                times.get(("state", episode, step + 1)),
            )
            if state is not None and following is not None:
                sides["controller"].append((t - state) * 1e-9)
                sides["simulator"].append((following - t) * 1e-9)
    split = {k: float(np.mean(v)) * 1e3 for k, v in sides.items() if v}
    # messages this process took in during the ROS batches: a state and a policy output per
    # step, once for the learner and once for the probe
    ros_steps = sum(r["ros_K"] for r in rows)
    per_message_us = sum(ros_cpu) / (4 * ros_steps) * 1e6
    steps = sum(r["K"] for r in rows)
    total_free = sum(r["wall"] for r in rows) / steps
    free_compute = sum(r["compute"] for r in rows) / steps
    total_ros = sum(r["ros_wall"] for r in rows) / sum(r["ros_K"] for r in rows)
    ros_compute = float(np.mean(list(per_step_compute.values())))
    print(
        f"all ({len(rows)} episodes, {steps} steps): ROS-free {total_free * 1e3:.2f} ms/step "
        f"(solve + sensitivity {free_compute * 1e3:.2f}, "
        f"rest {(total_free - free_compute) * 1e3:.2f})"
        f"; through the nodes {total_ros * 1e3:.2f} ms/step (controller's solve + sensitivity "
        f"{ros_compute * 1e3:.2f}, rest {(total_ros - ros_compute) * 1e3:.2f}): ratio "
        f"{total_ros / total_free:.3f}; per worker {per_step_compute}; load {os.getloadavg()}"
    )
    print(
        f"learner ({executor_kind()} executor) + probe (classic) process: {sum(ros_cpu):.2f} s "
        f"CPU for {4 * ros_steps} messages taken "
        f"in: {per_message_us:.0f} us per message"
    )
    print(
        "through the nodes, ms per step between publish times: controller side (state "
        f"delivery + solve + sensitivity + publish) {split.get('controller', float('nan')):.2f}, "
        f"of which solve + sensitivity {ros_compute * 1e3:.2f}; simulator side (command "
        f"delivery + step + publish) {split.get('simulator', float('nan')):.2f}"
    )
    if args.json:
        args.json.write_text(
            json.dumps(
                {
                    "rows": rows,
                    "ratio": total_ros / total_free,
                    "free_ms_per_step": total_free * 1e3,
                    "ros_ms_per_step": total_ros * 1e3,
                    "free_compute_ms_per_step": free_compute * 1e3,
                    "ros_sides_ms_per_step": split,
                    "receiver_cpu_us_per_message": per_message_us,
                    "controller_compute_median": per_step_compute,
                    "load": os.getloadavg(),
                },
                indent=1,
            )
        )
    return 0


if __name__ == "__main__":
    sys.exit(main())
