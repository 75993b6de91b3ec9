"""Bridge settings: the single source of the Foxglove bridge node's parameters and defaults.

Field ``metadata`` becomes the ROS parameter descriptor (``asv_common.ros_params``); the
``__post_init__`` checks are what the node's set-parameters callback runs. ROS-free.

Two kinds of topics: ``topics`` are forwarded once, resolved in the bridge's own namespace
(the learner's outputs, the absolute ``/diagnostics``); ``worker_topics`` in the namespace of
every worker (``/worker_3/vessel_state``, or ``/vessel_state`` for the single stack), the
workers being ``workers`` plus, with ``discover_workers``, any namespace that offers
``worker_service`` (the recorder finds them the same way).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field

from asv_common import names
from asv_common.config_io import parameter_meta as _meta
from asv_common.config_io import require
from asv_common.workers import check_namespaces

DEFAULT_TOPICS = (names.LEARNING_UPDATE, names.LEARNER_STATUS, names.DIAGNOSTICS)
DEFAULT_WORKER_TOPICS = (
    names.VESSEL_STATE,
    names.THRUSTER_COMMAND,
    names.POLICY_SENSITIVITY,
    *names.STANDARD_TOPICS,
)
# transient local at their publishers (asv_common.qos): the learner's outputs, the latched
# standard topics
DEFAULT_LATCHED = (*names.LATCHED_STANDARD_TOPICS, names.LEARNING_UPDATE, names.LEARNER_STATUS)

_TOPIC = re.compile(r"/?[A-Za-z_][A-Za-z0-9_]*(/[A-Za-z_][A-Za-z0-9_]*)*\Z")
_HOST = re.compile(r"[A-Za-z0-9_.:\-\[\]]+\Z")


def topic_problem(name: str) -> str | None:
    """Why ``name`` is not a plain ROS topic name (relative or absolute; tokens of letters,
    digits and _, not starting with a digit; no ``~`` or substitutions), or None."""
    if not _TOPIC.match(name):
        return f"{name!r} is no ROS topic name (tokens of letters, digits and _)"
    return None


@dataclass(frozen=True)
class BridgeConfig:
    """Where the bridge serves and which topics it forwards."""

    host: str = field(
        default="127.0.0.1",
        metadata=_meta("address the WebSocket server binds to (127.0.0.1: this machine only)"),
    )
    port: int = field(
        default=8765,
        metadata=_meta("TCP port of the WebSocket server (0: any free port)", range=(0, 65535)),
    )
    topics: tuple[str, ...] = field(
        default=DEFAULT_TOPICS,
        metadata=_meta("topics forwarded once, resolved in the bridge's namespace"),
    )
    worker_topics: tuple[str, ...] = field(
        default=DEFAULT_WORKER_TOPICS,
        metadata=_meta("relative topics forwarded in every worker's namespace"),
    )
    latched_topics: tuple[str, ...] = field(
        default=DEFAULT_LATCHED,
        metadata=_meta(
            "names (as in topics / worker_topics) subscribed transient local, as their "
            "publishers offer them; the bridge keeps their last messages for every client "
            "that subscribes later"
        ),
    )
    workers: tuple[str, ...] = field(
        default=("",),
        metadata=_meta(
            "namespaces of the workers whose worker_topics are forwarded ('' = this node's own "
            "namespace, the single stack); e.g. [/worker_0, /worker_1]"
        ),
    )
    discover_workers: bool = field(
        default=True,
        metadata=_meta("also forward the worker_topics of any namespace offering worker_service"),
    )
    worker_service: str = field(
        default=names.RESET_EPISODE,
        metadata=_meta("service a worker offers in its namespace (how workers are found)"),
    )
    qos_depth: int = field(
        default=100,
        metadata=_meta(
            "keep-last depth of the subscriptions and of the kept messages of a latched topic",
            range=(1, 100000),
        ),
    )
    discovery_period: float = field(
        default=0.5,
        metadata=_meta(
            "seconds between two looks at the graph for new topics and workers",
            range=(0.05, 60.0),
        ),
    )

    def __post_init__(self) -> None:
        require(
            bool(self.host) and _HOST.match(self.host) is not None,
            "host",
            f"must be a host name or address, got {self.host!r}",
        )
        require(0 <= self.port <= 65535, "port", "must be in [0, 65535] (0: any free port)")
        require(
            len(self.topics) + len(self.worker_topics) > 0,
            "topics",
            "topics and worker_topics must name at least one topic together",
        )
        for what, values in (("topics", self.topics), ("worker_topics", self.worker_topics)):
            for name in values:
                problem = topic_problem(name)
                require(problem is None, what, str(problem))
            require(len(set(values)) == len(values), what, f"must be unique, got {list(values)}")
        absolute = [t for t in self.worker_topics if t.startswith("/")]
        require(
            not absolute,
            "worker_topics",
            f"must be relative (resolved in each worker's namespace), got {absolute}",
        )
        both = sorted(set(self.topics) & set(self.worker_topics))
        require(not both, "worker_topics", f"{both} already in topics")
        for name in self.latched_topics:  # one that names no forwarded topic does nothing
            problem = topic_problem(name)
            require(problem is None, "latched_topics", str(problem))
        problem = check_namespaces(self.workers)
        require(problem is None, "workers", str(problem))
        require(bool(self.worker_service.strip()), "worker_service", "must not be empty")
        require(1 <= self.qos_depth <= 100000, "qos_depth", "must be in [1, 100000]")
        require(
            0.05 <= self.discovery_period <= 60.0, "discovery_period", "must be in [0.05, 60] s"
        )

    @property
    def url(self) -> str:
        """``ws://host:port`` as configured (port 0: the server picks one, see the node)."""
        return ws_url(self.host, self.port)


def ws_url(host: str, port: int) -> str:
    """The WebSocket URL a Foxglove client opens (an IPv6 address in brackets)."""
    if ":" in host and not host.startswith("["):
        host = f"[{host}]"
    return f"ws://{host}:{port}"


__all__ = [
    "DEFAULT_LATCHED",
    "DEFAULT_TOPICS",
    "DEFAULT_WORKER_TOPICS",
    "BridgeConfig",
    "topic_problem",
    "ws_url",
]
