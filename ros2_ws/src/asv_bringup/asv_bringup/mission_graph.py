"""What the run's ROS graph must hold before the learner starts, and how the run names its
worker nodes (process names, the managed nodes' targets, a remote worker's command): shared by
the runner's back ends and the launch file."""

from __future__ import annotations

from typing import Any

from asv_bringup.presets import MANAGED_NODES, NODE_BY_ROLE, NodeSpec
from asv_bringup.resolution import ResolvedConfig
from asv_bringup.run_folder import RunFolder
from asv_common.workers import ROOT, join_name, worker_label

BRIDGE = NODE_BY_ROLE["bridge"]


def graph_missing(
    monitor: Any,
    resolved: ResolvedConfig,
    namespaces: tuple[str, ...],
    live: bool = False,
) -> list[str]:
    """What is still missing before the learner may start (empty: ready), read from the ROS
    graph as ``monitor`` (any node) sees it: the recorder subscribed to every topic it records,
    each controller to its state, each simulator's reset service offered; with ``live``, the
    bridge forwarding every worker's state too (it subscribes once the state is published).
    The runner and the launch file wait on it."""
    missing = []
    state_topic = resolved.simulator.state_topic.lstrip("/")
    # (a bridge told not to forward the state is up once started)
    live = live and state_topic in resolved.bridge.worker_topics

    def subscribed(namespace: str, node: str, topic: str) -> bool:
        name = join_name(namespace, topic.lstrip("/"))
        return any(
            i.node_name == node and i.node_namespace == namespace
            for i in monitor.get_subscriptions_info_by_topic(name)
        )

    from asv_recording.msg_definitions import carries_episodes, import_type

    recorder = resolved.recorder
    services = {name for name, _ in monitor.get_service_names_and_types()}
    for topic, type_name in zip(recorder.topics, recorder.types, strict=True):
        # the recorder records a topic of episodes in every worker's namespace
        spaces = namespaces if carries_episodes(import_type(type_name)) else (ROOT,)
        for ns in spaces:
            if not subscribed(ROOT, "asv_recorder", join_name(ns, topic.lstrip("/"))):
                missing.append(f"asv_recorder on {join_name(ns, topic.lstrip('/'))}")
    for ns in namespaces:
        if not subscribed(ns, "asv_mpc_controller", resolved.controller.state_topic):
            missing.append(f"{join_name(ns, 'asv_mpc_controller')} on the state")
        if live and not subscribed(ROOT, BRIDGE.name, join_name(ns, state_topic)):
            missing.append(f"{BRIDGE.name} on {join_name(ns, state_topic)}")
        reset = join_name(ns, resolved.simulator.reset_service.lstrip("/"))
        if reset not in services:
            missing.append(f"{join_name(ns, 'asv_simulator')}'s {reset} service")
    return missing


def managed_targets(namespaces: tuple[str, ...]) -> dict[str, str]:
    """Fully qualified name of every managed node -> its name in the process group."""
    return {
        join_name(ns, spec.name): worker_process_name(spec, ns)
        for ns in namespaces
        for spec in MANAGED_NODES
    }


def worker_process_name(spec: NodeSpec, namespace: str) -> str:
    """A worker node's name in the process group, run.json and logs/: ``asv_simulator`` in
    the root namespace (W = 1), ``worker_3/asv_simulator`` (log ``logs/worker_3/...``)."""
    return spec.name if namespace == ROOT else f"{worker_label(namespace)}/{spec.name}"


def remote_command(folder: RunFolder, namespace: str, domain_id: int) -> str:
    """The shell command that starts the run's worker ``namespace`` on another host: one
    process (``asv_bringup.worker_process``) with the run's config.yaml (copy the run folder's
    ``config.yaml`` and ``inputs/`` to the same path there), domain and namespace; discovery
    (``ROS_STATIC_PEERS`` or ``ROS_AUTOMATIC_DISCOVERY_RANGE``) as that host needs it
    (docs/scaling.md, "Workers on other hosts")."""
    return (
        f"ROS_DOMAIN_ID={domain_id} python -m asv_bringup.worker_process --ros-args "
        f"--params-file {folder.config} -r __ns:={namespace}"
    )


__all__ = ["graph_missing", "managed_targets", "remote_command", "worker_process_name"]
