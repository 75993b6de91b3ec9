"""Which ROS topics the bridge forwards, and the Foxglove channel each becomes. ROS-free.

``plan_topics`` resolves the configured names: ``topics`` once in the bridge's namespace,
``worker_topics`` in every worker's namespace. A planned topic is forwarded once it is in the
graph with one message type (``graph_types``: the types come from the graph, so any message
type is forwarded, nothing is listed twice). Its channel (``channel_spec``) carries the ROS
name as topic, message encoding ``cdr`` (the wire bytes, as a raw subscription takes them)
and a ``ros2msg`` schema: the type's full definition text, the one rosbag2 writes into MCAP
files (``asv_recording.msg_definitions``), so a live channel and a recorded one look alike.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass

from asv_common.workers import join_name, normalize_namespace
from asv_live.bridge_config import BridgeConfig
from asv_recording.msg_definitions import full_definition, split_type

SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"


@dataclass(frozen=True)
class TopicPlan:
    """A topic the bridge forwards once it appears in the graph."""

    name: str  # resolved, absolute ROS name (the channel's topic)
    configured: str  # the configured name it was resolved from
    worker: str | None  # namespace of a worker topic; None for one of ``topics``
    latched: bool  # subscribed transient local; its last messages kept for later clients


@dataclass(frozen=True)
class ChannelSpec:
    """A Foxglove channel of a ROS topic."""

    topic: str
    schema_name: str  # pkg/msg/Type
    schema: str  # full ros2msg definition text
    schema_encoding: str = SCHEMA_ENCODING
    message_encoding: str = MESSAGE_ENCODING


def plan_topics(
    config: BridgeConfig, namespace: str, workers: Iterable[str]
) -> dict[str, TopicPlan]:
    """Resolved name -> plan of every topic to forward: ``config.topics`` in ``namespace``
    (the bridge's own; absolute names stay), ``config.worker_topics`` in each of ``workers``
    (absolute namespaces), in that order."""
    latched = set(config.latched_topics)
    own = normalize_namespace(namespace)
    out: dict[str, TopicPlan] = {}
    for topic in config.topics:
        name = join_name(own, topic)
        out.setdefault(name, TopicPlan(name, topic, None, topic in latched))
    for worker in workers:
        ns = normalize_namespace(worker, own)
        for topic in config.worker_topics:
            name = join_name(ns, topic)
            out.setdefault(name, TopicPlan(name, topic, ns, topic in latched))
    return out


def graph_types(
    planned: Iterable[str], graph: Iterable[tuple[str, Sequence[str]]]
) -> tuple[dict[str, str], dict[str, str]]:
    """Of the ``planned`` names, those in the graph (``Node.get_topic_names_and_types()``):
    (name -> its type, for a topic with one type; name -> why it is not forwarded, for a
    topic whose publishers disagree on the type)."""
    wanted = set(planned)
    found: dict[str, str] = {}
    refused: dict[str, str] = {}
    for name, types in graph:
        if name not in wanted or not types:
            continue
        if len(types) == 1:
            found[name] = types[0]
        else:
            refused[name] = f"publishers of several types {sorted(types)}"
    return found, refused


def channel_spec(topic: str, type_name: str) -> ChannelSpec:
    """The channel of ROS topic ``topic`` of type ``type_name`` (``pkg/msg/Type``); raises
    ``MessageDefinitionError`` when the type's .msg files are not installed."""
    pkg, msg = split_type(type_name)
    return ChannelSpec(
        topic=topic, schema_name=f"{pkg}/msg/{msg}", schema=full_definition(type_name)
    )


__all__ = [
    "MESSAGE_ENCODING",
    "SCHEMA_ENCODING",
    "ChannelSpec",
    "TopicPlan",
    "channel_spec",
    "graph_types",
    "plan_topics",
]
