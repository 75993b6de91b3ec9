"""Recorder settings: the single source of the recorder node's parameters and defaults.

Field ``metadata`` becomes the ROS parameter descriptor (``asv_common.ros_params``); the
``__post_init__`` checks are what the node's set-parameters callback runs.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from asv_common import names
from asv_common.config_io import parameter_meta as _meta
from asv_common.config_io import require
from asv_common.workers import check_namespaces
from asv_recording.msg_definitions import MessageDefinitionError, split_type

DEFAULT_TOPICS = (
    names.VESSEL_STATE,
    names.THRUSTER_COMMAND,
    names.POLICY_SENSITIVITY,
    names.LEARNING_UPDATE,
)
DEFAULT_TYPES = (
    names.VESSEL_STATE_TYPE,
    names.THRUSTER_COMMAND_TYPE,
    names.POLICY_SENSITIVITY_TYPE,
    names.LEARNING_UPDATE_TYPE,
)


@dataclass(frozen=True)
class RecorderConfig:
    """What the recorder subscribes to and how it writes the episode files."""

    run_dir: str = field(
        default="runs/recordings/%Y%m%d-%H%M%S",
        metadata=_meta("run folder of the episode files; strftime codes expand at start"),
    )
    topics: tuple[str, ...] = field(
        default=DEFAULT_TOPICS,
        metadata=_meta(
            "topics to record (relative names resolve); a type with an episode field is "
            "recorded in every worker's namespace"
        ),
    )
    types: tuple[str, ...] = field(
        default=DEFAULT_TYPES, metadata=_meta("message type (pkg/msg/Type) of each topic")
    )
    record_view_topics: bool = field(
        default=True,
        metadata=_meta("write view_topics into the episode files (false: the record only)"),
    )
    view_topics: tuple[str, ...] = field(
        default=tuple(names.STANDARD_TOPICS),
        metadata=_meta(
            "standard topics (no episode field) of every worker written into its current "
            "episode file, for viewers (docs/standard-topics.md; record_view_topics switches "
            "them off)"
        ),
    )
    view_types: tuple[str, ...] = field(
        default=tuple(names.STANDARD_TOPICS.values()),
        metadata=_meta("message type (pkg/msg/Type) of each view topic"),
    )
    record_shared_topics: bool = field(
        default=True,
        metadata=_meta("record shared_topics (false: none; an empty list cannot say it)"),
    )
    shared_topics: tuple[str, ...] = field(
        default=(names.DIAGNOSTICS,),
        metadata=_meta(
            "topics of the whole graph without episodes (e.g. the absolute /diagnostics of "
            "every node) written into learning_file and into every open episode file, so "
            "each file carries the run's health history as ros2 bag record -a would"
        ),
    )
    shared_types: tuple[str, ...] = field(
        default=(names.DIAGNOSTIC_ARRAY_TYPE,),
        metadata=_meta("message type (pkg/msg/Type) of each shared topic"),
    )
    chunk_size: int = field(
        default=128 * 1024,
        metadata=_meta(
            "bytes of messages per MCAP chunk; a crash loses at most the open chunk",
            range=(1024, 64 * 1024 * 1024),
        ),
    )
    compression: Literal["none", "zstd", "lz4"] = field(
        default="none", metadata=_meta("chunk compression")
    )
    grace_period: float = field(
        default=2.0,
        metadata=_meta(
            "seconds an ended episode's file stays open after its last message",
            read_only=False,
            range=(0.0, 3600.0),
        ),
    )
    flush_period: float = field(
        default=5.0,
        metadata=_meta(
            "seconds between flushes of the open chunks (0: only when a chunk is full)",
            read_only=False,
            range=(0.0, 3600.0),
        ),
    )
    qos_depth: int = field(
        default=1000,
        metadata=_meta("keep-last depth of the reliable subscriptions", range=(1000, 1000000)),
    )
    workers: tuple[str, ...] = field(
        default=("",),
        metadata=_meta(
            "namespaces of the workers whose episode topics are recorded ('' = this node's "
            "own namespace, the single stack); e.g. [/worker_0, /worker_1]"
        ),
    )
    discover_workers: bool = field(
        default=True,
        metadata=_meta(
            "also record any other namespace that offers worker_service (a worker started by "
            "hand, e.g. on another host), from when it appears"
        ),
    )
    worker_service: str = field(
        default=names.RESET_EPISODE,
        metadata=_meta("service a worker offers in its namespace (how workers are found)"),
    )
    learning_file: str = field(
        default="learning.mcap",
        metadata=_meta("file (in run_dir) of the topics whose type has no episode field"),
    )

    def __post_init__(self) -> None:
        require(bool(self.run_dir.strip()), "run_dir", "must not be empty")
        require(len(self.topics) > 0, "topics", "must name at least one topic")
        require(all(t.strip() for t in self.topics), "topics", "names must not be empty")
        require(len(set(self.topics)) == len(self.topics), "topics", "must be unique")
        require(
            len(self.types) == len(self.topics),
            "types",
            f"needs one type per topic ({len(self.topics)}), got {len(self.types)}",
        )
        for name in self.types:
            try:
                split_type(name)
            except MessageDefinitionError as exc:
                require(False, "types", str(exc))
        require(
            len(self.view_types) == len(self.view_topics),
            "view_types",
            f"needs one type per view topic ({len(self.view_topics)}), got {len(self.view_types)}",
        )
        require(all(t.strip() for t in self.view_topics), "view_topics", "names must not be empty")
        require(
            not set(self.view_topics) & set(self.topics), "view_topics", "must not be in topics"
        )
        for name in self.view_types:
            try:
                split_type(name)
            except MessageDefinitionError as exc:
                require(False, "view_types", str(exc))
        require(
            len(self.shared_types) == len(self.shared_topics),
            "shared_types",
            f"needs one type per shared topic ({len(self.shared_topics)}), "
            f"got {len(self.shared_types)}",
        )
        require(
            all(t.strip() for t in self.shared_topics), "shared_topics", "names must not be empty"
        )
        overlap = set(self.shared_topics) & (set(self.topics) | set(self.view_topics))
        require(not overlap, "shared_topics", f"must not be in topics or view_topics: {overlap}")
        for name in self.shared_types:
            try:
                split_type(name)
            except MessageDefinitionError as exc:
                require(False, "shared_types", str(exc))
        require(1024 <= self.chunk_size <= 64 * 1024 * 1024, "chunk_size", "must be 1 KiB-64 MiB")
        require(0.0 <= self.grace_period <= 3600.0, "grace_period", "must be in [0, 3600] s")
        require(0.0 <= self.flush_period <= 3600.0, "flush_period", "must be in [0, 3600] s")
        require(self.qos_depth >= 1000, "qos_depth", "must be >= 1000 (lockstep must not drop)")
        problem = check_namespaces(self.workers)
        require(problem is None, "workers", str(problem))
        require(bool(self.worker_service.strip()), "worker_service", "must not be empty")
        require(
            self.learning_file.endswith(".mcap") and "/" not in self.learning_file,
            "learning_file",
            "must be a file name ending in .mcap",
        )

    @property
    def topic_types(self) -> dict[str, str]:
        return dict(zip(self.topics, self.types, strict=True))

    @property
    def view_topic_types(self) -> dict[str, str]:
        """The view topics recorded (none if ``record_view_topics`` is false)."""
        if not self.record_view_topics:
            return {}
        return dict(zip(self.view_topics, self.view_types, strict=True))

    @property
    def shared_topic_types(self) -> dict[str, str]:
        """The shared topics recorded (none if ``record_shared_topics`` is false)."""
        if not self.record_shared_topics:
            return {}
        return dict(zip(self.shared_topics, self.shared_types, strict=True))


__all__ = ["DEFAULT_TOPICS", "DEFAULT_TYPES", "RecorderConfig"]
