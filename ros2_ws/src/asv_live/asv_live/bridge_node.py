"""Foxglove bridge node: the live ROS graph over the Foxglove WebSocket protocol (Foxglove SDK).

Every ``discovery_period`` s the node looks at the graph: the workers (``workers`` plus, with
``discover_workers``, any namespace offering ``worker_service``, as the recorder finds them)
give the planned topics (``asv_live.topics.plan_topics``); each planned topic that is in the
graph with one type gets a raw subscription (the CDR wire bytes, nothing is deserialized)
and a Foxglove channel whose schema is the type's full ros2msg definition; every message is
logged to the channel with its receive time. Latched topics subscribe transient local and
their last messages go to every client that subscribes later (``asv_live.live_server``).
Reliable, keep-last ``qos_depth`` subscriptions, compatible with every publisher of the stack
(a best-effort or volatile publisher of a latched topic: rclpy warns of incompatible QoS).

Start line: ``bridge up on ws://127.0.0.1:8765, N topics of workers [...] (...)``; one line
per topic when it is forwarded. SIGINT/SIGTERM: rclpy shuts the context down, the server
stops, a last line counts what was forwarded. A port already in use or a bad parameter: exit
status 1 with the reason.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.subscription import Subscription

from asv_common.node_signals import spin_until_shutdown
from asv_common.qos import reliable_qos
from asv_common.ros_params import ConfigParameters, reject_unknown_overrides
from asv_common.workers import find_workers, normalize_namespace
from asv_live.bridge_config import BridgeConfig
from asv_live.live_server import LiveServer, LiveServerError
from asv_live.topics import TopicPlan, channel_spec, graph_types, plan_topics
from asv_recording.msg_definitions import MessageDefinitionError, import_type

NODE_NAME = "asv_foxglove_bridge"


class FoxgloveBridgeNode(Node):
    """Serves the configured topics on a Foxglove WebSocket server (``server``)."""

    def __init__(
        self,
        node_name: str = NODE_NAME,
        *,
        context: Any = None,
        parameter_overrides: list[Parameter] | None = None,
        **node_kwargs: Any,
    ) -> None:
        super().__init__(
            node_name, context=context, parameter_overrides=parameter_overrides, **node_kwargs
        )
        self._params = ConfigParameters(self, BridgeConfig)
        reject_unknown_overrides(self)
        cfg = self.config
        base = self.get_namespace()
        self.workers: list[str] = []
        for ns in cfg.workers:
            namespace = normalize_namespace(ns, base)
            if namespace not in self.workers:
                self.workers.append(namespace)
        self.subscriptions_by_topic: dict[str, Subscription] = {}
        self.refused: dict[str, str] = {}  # topic -> why it is not forwarded (logged once)
        self._wake = self.create_guard_condition(self._send_kept)
        self.server = LiveServer(
            cfg.host,
            cfg.port,
            name=self.get_fully_qualified_name(),
            keep=cfg.qos_depth,
            wake=self._wake.trigger,
        )
        self.create_timer(cfg.discovery_period, self.refresh)
        self.refresh()
        self.get_logger().info(
            f"bridge up on {self.server.url}, {len(self.planned)} topics of workers "
            f"{self.workers} (each forwarded once it is published)"
        )

    @property
    def config(self) -> BridgeConfig:
        return self._params.config

    @property
    def url(self) -> str:
        return self.server.url

    @property
    def planned(self) -> dict[str, TopicPlan]:
        return plan_topics(self.config, self.get_namespace(), self.workers)

    def refresh(self) -> None:
        """Add the workers and the topics that appeared in the graph."""
        cfg = self.config
        if cfg.discover_workers:
            found = find_workers(self.get_service_names_and_types(), cfg.worker_service)
            for ns in found:
                if ns not in self.workers:
                    self.workers.append(ns)
                    self.get_logger().info(f"worker {ns} found: forwarding its topics")
        planned = self.planned
        todo = [name for name in planned if name not in self.subscriptions_by_topic]
        if not todo:
            return
        found_types, refused = graph_types(todo, self.get_topic_names_and_types())
        for name, reason in refused.items():
            self._refuse(name, reason)
        for name, type_name in found_types.items():
            self._forward(planned[name], type_name)

    def _refuse(self, name: str, reason: str) -> None:
        if self.refused.get(name) != reason:
            self.refused[name] = reason
            self.get_logger().warning(f"not forwarding {name}: {reason}")

    def _forward(self, plan: TopicPlan, type_name: str) -> None:
        try:
            msg_type = import_type(type_name)
            spec = channel_spec(plan.name, type_name)
        except MessageDefinitionError as exc:
            self._refuse(plan.name, str(exc))
            return
        qos = reliable_qos(self.config.qos_depth, latched=plan.latched)
        self.subscriptions_by_topic[plan.name] = self.create_subscription(
            msg_type, plan.name, self._callback(plan.name), qos, raw=True
        )
        # advertised last: a client that sees the channel finds the subscription (its
        # messages arrive on this thread, after this call, never before the channel exists)
        self.server.advertise(spec, latched=plan.latched)
        self.refused.pop(plan.name, None)
        kind = "latched " if plan.latched else ""
        self.get_logger().info(f"forwarding {kind}{plan.name} ({spec.schema_name})")

    def _callback(self, topic: str) -> Callable[[bytes, Any], None]:
        def forward(data: bytes, info: Any) -> None:
            log_time = info.get("received_timestamp") or self.get_clock().now().nanoseconds
            self.server.log(topic, data, int(log_time))

        return forward

    def _send_kept(self) -> None:
        self.server.send_kept()

    def stats_line(self) -> str:
        total = sum(self.server.logged.values())
        return (
            f"forwarded {total} messages on {len(self.server.logged)} of {len(self.planned)} topics"
        )

    def destroy_node(self) -> None:
        self.server.stop()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Serve until SIGINT/SIGTERM (see the module docstring)."""
    spin_until_shutdown(
        FoxgloveBridgeNode,
        NODE_NAME,
        args=args,
        stopped_line=lambda node: f"bridge stopped: {node.stats_line()}",
        fatal=(LiveServerError,),
        executor_kind="single",  # its guard condition: the events executor has none
    )


__all__ = ["NODE_NAME", "FoxgloveBridgeNode", "main"]

if __name__ == "__main__":
    main()
