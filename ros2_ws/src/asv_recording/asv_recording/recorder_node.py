"""Recorder node: raw (wire-format CDR) subscriptions feeding an ``EpisodeRecorder``.

Topics whose type has a ``uint32 episode`` field go to ``episode_NNNN.mcap`` of their
episode; the others (LearningUpdate) to ``learning.mcap``; the shared ones (``/diagnostics``)
to ``learning.mcap`` and every open episode file; a worker's standard topics (``view_topics``:
odometry, paths, markers, ``tf``, ``tf_static``) to its current episode file. The episode
id (and step) is read straight from the CDR bytes when the type starts with ``Header header,
uint32 episode, uint32 step``; types with a ``done`` field (VesselState) are deserialized to
read it. An episode's file closes ``grace_period`` s after the episode ended (its ``done``
state, or a later episode's first message) and its last message; messages arriving later are
counted as late and written apart, to ``late_episode_NNNN.mcap`` beside it (nothing is dropped).
An exact repeat of a topic's last message (the stack resends what a subscriber may have
missed) is counted, not written twice; a restarted simulator's episode
with an id recorded before gets a file of its own (``asv_recording.mcap_episode_writer``).
``recording.json`` in the run folder is rewritten at every close and at shutdown. A message's
log and publish time are when the recorder took it. ``main`` spins the events executor
(``asv_common.executors``: a flat cost per message whatever the number of topics), which
passes no message info (no source timestamps).
SIGINT/SIGTERM: ``main`` stops spinning, drains the messages already delivered to the
subscriptions (until quiet for 0.2 s, at most 3 s), then closes every open file; a second
signal more than ``SIGNAL_REPEAT_WINDOW`` s later exits at once (repeats within it are the
same request: a dying parent's death signal comes once per thread it had).
"""

from __future__ import annotations

import signal
import struct
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rclpy
from rclpy.event_handler import SubscriptionEventCallbacks, UnsupportedEventTypeError
from rclpy.executors import Executor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile
from rclpy.serialization import deserialize_message
from rclpy.signals import SignalHandlerOptions

from asv_common import names
from asv_common.config_io import ConfigError
from asv_common.executors import make_executor
from asv_common.qos import reliable_qos
from asv_common.repeats import same_message
from asv_common.ros_env import ensure_ros_env
from asv_common.ros_params import ConfigParameters, reject_unknown_overrides
from asv_common.workers import ROOT, find_workers, join_name, normalize_namespace
from asv_recording.mcap_episode_writer import EpisodeRecorder
from asv_recording.msg_definitions import (
    MessageDefinitionError,
    carries_episodes,
    full_definition,
    import_type,
)
from asv_recording.recorder_config import RecorderConfig

Extractor = Callable[[bytes], tuple[int | None, int | None, bool]]


@dataclass(frozen=True)
class _Stream:
    """A recorded topic: its type, how (episode, step, done) are read, its worker (None: a
    topic without episodes, e.g. the learning updates), whether its step 0 starts one."""

    msg_type: type
    extractor: Extractor
    worker: str | None
    starts_episodes: bool
    view: bool = False  # a standard topic written into the worker's current episode file
    shared: bool = False  # a topic of the whole graph (/diagnostics): learning + episode files


SIGNAL_REPEAT_WINDOW = 1.0  # s: a second SIGINT/SIGTERM later than this forces the exit
_HEADER_EPISODE_STEP = [("header", "std_msgs/Header"), ("episode", "uint32"), ("step", "uint32")]


def header_episode_step(data: bytes) -> tuple[int, int]:
    """(episode, step) of a CDR message starting with ``Header, uint32 episode, uint32 step``."""
    if len(data) < 16 or data[0] != 0 or data[1] not in (0, 1):
        raise ValueError("not a plain CDR (XCDR1) message")
    order = "<" if data[1] == 1 else ">"
    (frame_len,) = struct.unpack_from(order + "I", data, 12)  # after encapsulation + stamp
    offset = 4 + ((12 + frame_len + 3) & ~3)  # uint32 alignment, relative to the payload
    episode, step = struct.unpack_from(order + "II", data, offset)
    return episode, step


def make_extractor(msg_type: type) -> Extractor:
    """(episode, step, done) of raw messages of ``msg_type``; (None, None, False) without an
    ``episode`` field."""
    fields = msg_type.get_fields_and_field_types()
    if fields.get("episode") != "uint32":
        return lambda data: (None, None, False)
    if fields.get("done") != "boolean" and list(fields.items())[:3] == _HEADER_EPISODE_STEP:
        return lambda data: (*header_episode_step(data), False)

    def deserialize(data: bytes) -> tuple[int | None, int | None, bool]:
        msg = deserialize_message(data, msg_type)
        return msg.episode, getattr(msg, "step", None), bool(getattr(msg, "done", False))

    return deserialize


class RecorderNode(Node):
    """Records the configured topics; ``stats``/``summary()`` report counts; ``close()``."""

    def __init__(
        self,
        node_name: str = "asv_recorder",
        *,
        context: Any = None,
        parameter_overrides: list[Parameter] | None = None,
        **node_kwargs: Any,
    ) -> None:
        super().__init__(
            node_name, context=context, parameter_overrides=parameter_overrides, **node_kwargs
        )
        self._params = ConfigParameters(self, RecorderConfig, on_change=self._on_config)
        reject_unknown_overrides(self)
        cfg = self.config
        self._lock = threading.Lock()
        self._last_log: dict[str, float] = {}
        self._matches_seen: dict[str, int] = {}  # topic -> publishers matched so far
        self._streams: dict[str, _Stream] = {}  # recorded (resolved) name -> what it carries
        self._qos = reliable_qos(cfg.qos_depth)
        self._episode_types: dict[str, str] = {}  # configured topic -> type, per worker
        other_topics: dict[str, str] = {}
        for type_name in (*cfg.view_topic_types.values(), *cfg.shared_topic_types.values()):
            import_type(type_name)
            full_definition(type_name)
        for topic, type_name in cfg.topic_types.items():
            msg_type = import_type(type_name)
            full_definition(type_name)  # fail now, not at the first message
            if carries_episodes(msg_type):
                self._episode_types[topic] = type_name
                continue
            name = self._add_stream(topic, type_name, None)
            other_topics[name] = type_name
        self.run_dir = Path(time.strftime(cfg.run_dir))
        self.recorder = EpisodeRecorder(
            self.run_dir,
            {},
            other_topics,
            chunk_size=cfg.chunk_size,
            compression=cfg.compression,
            grace_period=cfg.grace_period,
            flush_period=cfg.flush_period,
            other_file=cfg.learning_file,
            same_message=self._same_message,
            shared_topics={
                self.resolve_topic_name(t): n for t, n in cfg.shared_topic_types.items()
            },
        )
        for topic, type_name in cfg.shared_topic_types.items():
            self._add_stream(topic, type_name, None, shared=True)
        base = self.get_namespace()
        self.workers: list[str] = []
        for ns in cfg.workers:
            self._add_worker(normalize_namespace(ns, base))
        self.create_timer(0.1, self._poll)
        if cfg.discover_workers:
            self.create_timer(0.5, self._discover)
        self.get_logger().info(f"recording {sorted(self._streams)} to {self.run_dir}")

    def _add_stream(
        self,
        topic: str,
        type_name: str,
        worker: str | None,
        view: bool = False,
        shared: bool = False,
    ) -> str:
        msg_type = import_type(type_name)
        name = self.resolve_topic_name(topic)  # the callbacks know the recorded name
        latched = view and topic.rsplit("/", 1)[-1] in names.LATCHED_STANDARD_TOPICS
        self._subscribe(msg_type, name, reliable_qos(1, latched=True) if latched else self._qos)
        fields = msg_type.get_fields_and_field_types()
        self._streams[name] = _Stream(
            msg_type,
            make_extractor(msg_type),
            worker,
            fields.get("done") == "boolean",
            view,
            shared,
        )
        return name

    def _add_worker(self, namespace: str) -> None:
        """Record the episode topics of the worker in ``namespace``."""
        topics = {}
        for topic, type_name in self._episode_types.items():
            name = self._add_stream(join_name(namespace, topic.lstrip("/")), type_name, namespace)
            topics[name] = type_name
        starts = [n for n in topics if self._streams[n].starts_episodes]
        view = {
            self._add_stream(join_name(namespace, t.lstrip("/")), type_name, namespace, True): (
                type_name
            )
            for t, type_name in self.config.view_topic_types.items()
        }
        latched = [n for n in view if n.rsplit("/", 1)[-1] in names.LATCHED_STANDARD_TOPICS]
        with self._lock:
            self.recorder.add_worker(
                namespace, topics, start_topics=starts, view_topics=view, latched=latched
            )
            self.workers.append(namespace)

    def _discover(self) -> None:
        """Workers that appeared in the graph (their worker_service): record them too."""
        found = find_workers(self.get_service_names_and_types(), self.config.worker_service)
        for ns in found:
            if ns not in self.workers:
                self._add_worker(ns)
                self.get_logger().info(f"worker {ns} found: recording its episodes")

    def _subscribe(self, msg_type: type, topic: str, qos: QoSProfile) -> Any:
        """Raw subscription; counts middleware-reported losses where the RMW supports it and
        logs every publisher matched with it (``matched <topic>: N publisher(s)``)."""
        events = SubscriptionEventCallbacks(
            message_lost=self._lost_cb(topic), matched=self._matched_cb(topic)
        )
        try:
            return self.create_subscription(
                msg_type, topic, self._callback(topic), qos, raw=True, event_callbacks=events
            )
        except UnsupportedEventTypeError:
            self.get_logger().warning(f"{topic}: this RMW reports no lost messages")
            return self.create_subscription(msg_type, topic, self._callback(topic), qos, raw=True)

    def _same_message(self, topic: str, a: bytes, b: bytes) -> bool:
        """Same content (deserialized: the wire format's padding bytes need not be equal)."""
        if a == b:
            return True
        msg_type = self._streams[topic].msg_type
        try:
            return same_message(deserialize_message(a, msg_type), deserialize_message(b, msg_type))
        except Exception:  # an undecodable message is no repeat (and fails on its own later)
            return False

    @property
    def config(self) -> RecorderConfig:
        return self._params.config

    def _on_config(self, config: RecorderConfig) -> None:
        with self._lock:
            self.recorder.grace_period = config.grace_period
            self.recorder.flush_period = config.flush_period

    def _callback(self, topic: str) -> Callable[[bytes], None]:
        # one argument: the events executor passes no message info (its timestamps)
        return lambda data: self._on_message(topic, data)

    def _lost_cb(self, topic: str) -> Callable[[Any], None]:
        return lambda event: self._on_lost(topic, event)

    def _matched_cb(self, topic: str) -> Callable[[Any], None]:
        def matched(info: Any) -> None:
            # a match since the last event: the cumulative count grew (the events executor
            # can report one with current_count_change 0: the status read after an unreported
            # one)
            before = self._matches_seen.get(topic, 0)
            self._matches_seen[topic] = max(before, info.total_count)
            if info.total_count > before:  # from here on its messages reach the recorder
                self.get_logger().info(f"matched {topic}: {info.current_count} publisher(s)")

        return matched

    def _warn(self, key: str, text: str) -> None:
        """Log at most once a second per key."""
        now = time.monotonic()
        if now - self._last_log.get(key, -1e9) >= 1.0:
            self._last_log[key] = now
            self.get_logger().warning(text)

    def _on_message(self, topic: str, data: bytes) -> None:
        log_ns = publish_ns = time.time_ns()  # when the recorder took it
        name = topic
        stream = self._streams[topic]
        if stream.shared:
            with self._lock:
                outcome = self.recorder.record_shared(name, data, log_ns, publish_ns)
            if outcome == "error":
                self._warn("error", f"{name}: write failed: {self.summary()}")
            return
        if stream.view:
            with self._lock:
                outcome = self.recorder.record_view(
                    name, data, log_ns, publish_ns, worker=stream.worker or ROOT
                )
            if outcome == "error":
                self._warn("error", f"{name}: write failed: {self.summary()}")
            return
        try:
            episode, step, done = stream.extractor(data)
        except Exception as exc:  # a malformed message must not stop the recording
            with self._lock:
                self.recorder.errors[f"{name}: undecodable: {exc}"] += 1
            self._warn("undecodable", f"{name}: cannot read the episode id: {exc}")
            return
        with self._lock:
            outcome = self.recorder.record(
                name,
                data,
                log_ns,
                publish_ns,
                episode=episode,
                step=step,
                done=done,
                worker=stream.worker or ROOT,
            )
        if outcome == "late":
            self._warn("late", f"{name}: message of closed episode {episode} not written")
        elif outcome == "error":
            self._warn("error", f"{name}: write failed: {self.summary()}")

    def _on_lost(self, topic: str, event: Any) -> None:
        with self._lock:
            self.recorder.count_lost(topic, int(event.total_count_change))
        self._warn("lost", f"{topic}: {event.total_count_change} message(s) lost")

    def _poll(self) -> None:
        with self._lock:
            if self.recorder.closed:
                return
            closed = self.recorder.poll()
            files = {f.key: f for f in self.recorder.files}
            lines = [files[k].summary() for k in closed]
        for k, s in zip(closed, lines, strict=True):
            self.get_logger().info(f"episode {k} closed ({s['close_reason']}): {s['counts']}")

    @property
    def stats(self) -> dict[str, Any]:
        """See ``EpisodeRecorder.stats`` (a snapshot)."""
        with self._lock:
            return self.recorder.stats

    def summary(self) -> str:
        with self._lock:
            return self.recorder.summary()

    def drain(self, executor: Executor, quiet: float = 0.2, limit: float = 3.0) -> None:
        """Spin until no message arrived for ``quiet`` s (at most ``limit`` s)."""
        start = last_change = time.monotonic()
        count = sum(self.recorder.received.values())
        while time.monotonic() - start < limit and time.monotonic() - last_change < quiet:
            executor.spin_once(timeout_sec=0.02)
            now_count = sum(self.recorder.received.values())
            if now_count != count:
                count, last_change = now_count, time.monotonic()

    def close(self) -> None:
        """Close every open file and write ``recording.json`` (idempotent)."""
        with self._lock:
            if self.recorder.closed:
                return
            self.recorder.close()
        self.get_logger().info(f"recording closed:\n{self.summary()}")

    def destroy_node(self) -> None:
        self.close()
        super().destroy_node()


def main(args: list[str] | None = None) -> None:
    """Spin until SIGINT/SIGTERM, drain, close the files (see the module docstring)."""
    ensure_ros_env()
    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    signals = (signal.SIGINT, signal.SIGTERM)
    first: list[float] = []

    def on_signal(signum: int, frame: Any) -> None:
        if not first:
            first.append(time.monotonic())
            stop.set()
        elif time.monotonic() - first[0] > SIGNAL_REPEAT_WINDOW:
            for sig, handler in previous.items():  # a second signal is not graceful any more
                signal.signal(sig, handler)
            signal.raise_signal(signum)
        # else: the same request again (the kernel sends the parent-death signal once per
        # thread of a dying parent): still graceful

    previous = {sig: signal.signal(sig, on_signal) for sig in signals}
    executor = make_executor()  # the events executor: its cost per message is flat
    node = None
    try:
        node = RecorderNode()
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.1)
        node.drain(executor)
    except KeyboardInterrupt:
        pass
    except (ConfigError, MessageDefinitionError) as exc:
        raise SystemExit(f"asv_recorder: invalid configuration: {exc}") from exc
    finally:
        if node is not None:
            node.destroy_node()  # closes the files
        executor.shutdown()
        rclpy.try_shutdown()


__all__ = ["RecorderNode", "header_episode_step", "main", "make_extractor"]

if __name__ == "__main__":
    main()
