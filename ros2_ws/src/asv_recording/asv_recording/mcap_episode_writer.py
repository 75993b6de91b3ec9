"""MCAP files in rosbag2's layout, one per episode, and the routing of messages to them.

``McapEpisodeWriter`` writes one file: profile ``ros2``, one schema per type (``pkg/msg/Type``,
encoding ``ros2msg``, the full definition text), one channel per topic (encoding ``cdr``,
``offered_qos_profiles`` metadata empty: readers then use their defaults), log/publish
times in ns. Chunk boundaries are ours: a chunk is closed, written and flushed to the OS
once its messages reach ``chunk_size`` bytes (and on ``flush()``), so a killed process loses
at most the open chunk. CRCs of chunks, data section and summary are written.

``EpisodeRecorder`` routes raw CDR messages by episode id to ``episode_NNNN.mcap`` files in a
run folder (messages without an episode go to ``learning.mcap``), closes an episode's file
once it has ended (its ``done`` state was recorded, or a later episode started) and
``grace_period`` seconds passed without a message of it, flushes open chunks at least every
``flush_period`` seconds (so a crash loses at most that much of a slow episode), counts
everything and writes ``recording.json``. An exact repeat of a topic's last message (same
episode, step and content: the stack resends what a subscriber may have missed, see
``asv_common.repeats``) is counted (``repeats_not_written``), not written again. A second,
different start of an episode id (its first state, step 0, again: a restarted simulator
numbers its episodes from 1 again: a step-0 message of a ``start_topics`` topic, or any
step-0 message of an id whose file is closed) closes the file of the earlier episode with that
id and records the new one in a file of its own (``episode_NNNN-1.mcap``, ``recording.json``
key ``"N-1"``), so nothing of it is lost. A message of an episode whose file has closed is
written apart, to ``late_episode_NNNN.mcap`` (``late_written_apart``). ROS-free: the caller
extracts episode, step and done.

View topics (the standard mirrors for RViz / Foxglove: odometry, paths, markers) carry no
episode id. ``record_view`` writes one into its worker's newest open episode file (by
arrival: a message within a few milliseconds of an episode boundary may land in the
neighbouring file; the episode topics are the record, these are for viewing), and the last
message of each latched view topic again at the start of every new file of its worker, so
each file shows the scene on its own. Their counts are ``view_counts`` beside ``counts``.

Shared topics (``/diagnostics``: every node's health, no episode, no worker) go into
``learning.mcap`` and into every open episode file of every worker (``record_shared``), as a
``ros2 bag record -a`` of the run would hold them beside its other topics; counted in an
episode's ``view_counts``, not in its ``counts`` (the record).

Workers: an episode is named by (worker, episode id), the worker being the namespace of the
simulator + controller pair whose topics carried it (``/`` for the single stack of a W = 1
run). The root worker's files are ``episode_NNNN.mcap`` in the run folder and its keys in
``recording.json`` the ids, as before; worker ``/worker_3``'s are
``worker_3/episode_NNNN.mcap`` and ``"worker_3/N"``. Each file holds its worker's topics
only (their recorded names, e.g. ``/worker_3/vessel_state``) and names the worker in its
``asv_recording`` metadata (``worker``). Everything per episode (end, restart, late
messages) is per worker: ids of different simulators never mix.
"""

from __future__ import annotations

import json
import os
import sys
import time
from collections import Counter
from collections.abc import Callable, Collection, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, BinaryIO

from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from asv_common.repeats import RepeatFilter
from asv_common.workers import ROOT, worker_label
from asv_recording.msg_definitions import full_definition

COMPRESSIONS = {
    "none": CompressionType.NONE,
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
}
MESSAGE_OVERHEAD = 31  # bytes of a Message record besides its data
# the writer named in every file's header: unchanged since the recorder moved out of asv_bringup
LIBRARY = f"asv_bringup recorder; {LIBRARY_IDENTIFIER}"


class McapEpisodeWriter:
    """One MCAP file in rosbag2's layout; ``counts`` per topic; ``close()`` writes the footer."""

    def __init__(
        self,
        path: str | Path,
        topics: Mapping[str, str],
        *,
        chunk_size: int = 128 * 1024,
        compression: str = "none",
        definitions: Callable[[str], str] = full_definition,
    ) -> None:
        if chunk_size < 1:
            raise ValueError(f"chunk_size must be >= 1, got {chunk_size}")
        self.path = Path(path)
        self.chunk_size = chunk_size
        self.counts: dict[str, int] = {}
        self.chunks_flushed = 0
        self._file: BinaryIO = open(self.path, "xb")  # never overwrite; closed in close()
        try:
            self._start(topics, compression, definitions)
        except BaseException:
            self._file.close()
            raise
        self._pending = 0
        self.closed = False

    def _start(
        self, topics: Mapping[str, str], compression: str, definitions: Callable[[str], str]
    ) -> None:
        self._writer = Writer(
            self._file,
            chunk_size=sys.maxsize,  # chunks are closed by this class, see _after_write
            compression=COMPRESSIONS[compression],
            enable_data_crcs=True,
        )
        self._writer.start(profile="ros2", library=LIBRARY)
        self._file.flush()  # magic and header on disk: the file is a readable prefix from now
        self._channels: dict[str, int] = {}
        self._schemas: dict[str, int] = {}
        self._definitions = definitions
        for topic, type_name in topics.items():
            self.register(topic, type_name)

    def register(self, topic: str, type_name: str) -> None:
        """Add a channel for ``topic`` (and its type's schema once); nothing if it has one.
        Channels added after the start come before their first message, as MCAP asks."""
        if topic in self._channels:
            return
        if type_name not in self._schemas:
            text = self._definitions(type_name).encode()
            self._schemas[type_name] = self._writer.register_schema(type_name, "ros2msg", text)
        self._channels[topic] = self._writer.register_channel(
            topic, "cdr", self._schemas[type_name], {"offered_qos_profiles": ""}
        )
        self.counts.setdefault(topic, 0)

    def write(
        self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None
    ) -> None:
        """Append one serialized message (raw CDR bytes) of ``topic``."""
        if self.closed:
            raise ValueError(f"{self.path.name}: written after close")
        channel = self._channels.get(topic)
        if channel is None:
            raise KeyError(f"{self.path.name}: topic {topic!r} not registered")
        self.counts[topic] += 1
        publish = log_time_ns if publish_time_ns is None else publish_time_ns
        self._writer.add_message(channel, log_time_ns, bytes(data), publish, self.counts[topic])
        self._pending += len(data) + MESSAGE_OVERHEAD
        if self._pending >= self.chunk_size:
            self.flush()

    def flush(self) -> None:
        """Close the open chunk (if any message is in it) and hand everything to the OS."""
        if self._pending and not self.closed:
            self._writer.flush()
            self._pending = 0
            self.chunks_flushed += 1

    def close(self, metadata: Mapping[str, str] | None = None) -> dict[str, int]:
        """Write the last chunk, ``metadata`` (a record named ``asv_recording``), summary and
        footer; returns the counts. Idempotent."""
        if not self.closed:
            try:
                if metadata:
                    self._writer.add_metadata("asv_recording", dict(metadata))
                self._writer.finish()
            finally:
                self.closed = True
                self._file.close()
        return dict(self.counts)


@dataclass
class EpisodeFile:
    """An episode's file and its bookkeeping (times are of the recorder's monotonic clock)."""

    episode: int
    writer: McapEpisodeWriter
    last_message: float
    key: str = ""  # in recording.json: [<worker>/]<id>, "-<n>" added for the n-th reuse
    worker: str = ROOT
    file: str = ""  # path relative to the run folder
    ended_at: float | None = None
    done: bool = False
    close_reason: str = ""
    last_step: dict[str, int] = field(default_factory=dict)
    step_gaps: Counter[str] = field(default_factory=Counter)
    step_repeats: Counter[str] = field(default_factory=Counter)
    repeats: Counter[str] = field(default_factory=Counter)
    late: Counter[str] = field(default_factory=Counter)
    late_writer: McapEpisodeWriter | None = None  # late_episode_NNNN.mcap, opened on demand
    first_log_ns: int | None = None
    last_log_ns: int | None = None
    view: frozenset[str] = frozenset()  # the view topics among the writer's topics

    @property
    def counts(self) -> dict[str, int]:
        """Messages per episode topic (the view topics apart: ``view_counts``)."""
        return {t: n for t, n in self.writer.counts.items() if t not in self.view}

    @property
    def view_counts(self) -> dict[str, int]:
        return {t: n for t, n in self.writer.counts.items() if t in self.view}

    def summary(self) -> dict[str, Any]:
        return {
            "file": self.file or self.writer.path.name,
            "worker": self.worker,
            "episode": self.episode,
            "counts": self.counts,
            "view_counts": self.view_counts,
            "messages": sum(self.counts.values()),
            "done_recorded": self.done,
            "closed": self.writer.closed,
            "close_reason": self.close_reason,
            "step_gaps": dict(self.step_gaps),
            "step_repeats": dict(self.step_repeats),
            "repeats_not_written": dict(self.repeats),
            "late_written_apart": dict(self.late),
            "late_file": None if self.late_writer is None else self.late_writer.path.name,
            "first_log_time_ns": self.first_log_ns,
            "last_log_time_ns": self.last_log_ns,
        }


class EpisodeRecorder:
    """Routes messages to one file per episode; see the module docstring for the policy."""

    def __init__(
        self,
        run_dir: str | Path,
        episode_topics: Mapping[str, str],
        other_topics: Mapping[str, str] | None = None,
        *,
        chunk_size: int = 128 * 1024,
        compression: str = "none",
        grace_period: float = 2.0,
        flush_period: float = 5.0,
        other_file: str = "learning.mcap",
        clock: Callable[[], float] = time.monotonic,
        definitions: Callable[[str], str] = full_definition,
        same_message: Callable[[str, bytes, bytes], bool] | None = None,
        start_topics: Collection[str] = (),
        shared_topics: Mapping[str, str] | None = None,
    ) -> None:
        """``same_message(topic, a, b)``: whether two serialized messages of ``topic`` carry
        the same content (default: the same bytes; the node compares them deserialized, since
        padding bytes of the wire format need not be equal). ``start_topics``: the topics whose
        step-0 message is an episode's start (the states). ``shared_topics`` (recorded name ->
        type): see ``record_shared``."""
        self.run_dir = Path(run_dir)
        self.run_dir.mkdir(parents=True, exist_ok=True)
        self.worker_topics: dict[str, dict[str, str]] = {}  # worker -> its episode topics
        self.view_topics: dict[str, dict[str, str]] = {}  # worker -> its view topics
        self.latched_view: set[str] = set()  # view topics whose last message opens each file
        self._latched_last: dict[str, dict[str, tuple[bytes, int | None]]] = {}
        self.view_unattached: Counter[str] = Counter()  # view messages with no open file
        self.start_topics: frozenset[str] = frozenset()
        if episode_topics:
            self.add_worker(ROOT, episode_topics, start_topics)
        self.other_topics = dict(other_topics or {})
        self.shared_topics = dict(shared_topics or {})
        self.chunk_size, self.compression = chunk_size, compression
        self.grace_period, self.flush_period = grace_period, flush_period
        self.other_file = other_file
        self.clock = clock
        self._definitions = definitions
        self.episodes: dict[tuple[str, int], EpisodeFile] = {}  # newest of each (worker, id)
        self.files: list[EpisodeFile] = []  # every episode recording, in opening order
        self.other: McapEpisodeWriter | None = None
        self.received: Counter[str] = Counter()
        self.repeats: Counter[str] = Counter()
        self.late: Counter[str] = Counter()
        self.lost: Counter[str] = Counter()
        self.errors: Counter[str] = Counter()
        self.closed = False
        self._last_flush = clock()
        same = same_message or (lambda topic, a, b: a == b)
        self._repeat_filter = RepeatFilter(lambda a, b: a[0] == b[0] and same(a[0], a[1], b[1]))

    @property
    def episode_topics(self) -> dict[str, str]:
        """Every worker's episode topics (recorded name -> type)."""
        return {t: n for topics in self.worker_topics.values() for t, n in topics.items()}

    def add_worker(
        self,
        worker: str,
        topics: Mapping[str, str],
        start_topics: Collection[str] = (),
        view_topics: Mapping[str, str] | None = None,
        latched: Collection[str] = (),
    ) -> None:
        """Record the episode topics ``topics`` (recorded name -> type) of worker ``worker``
        (its namespace; ``start_topics``: those of them whose step 0 starts an episode) and
        its ``view_topics`` (``latched``: those whose last message opens every new file); a
        worker's files hold its topics only."""
        self.worker_topics.setdefault(worker, {}).update(topics)
        self.view_topics.setdefault(worker, {}).update(view_topics or {})
        self.latched_view |= set(latched)
        self.start_topics = self.start_topics | frozenset(start_topics)

    def record_view(
        self,
        topic: str,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        *,
        worker: str = ROOT,
    ) -> str:
        """Write a view message into its worker's newest open episode file: "written",
        "held" (no file is open: a latched one waits for the next file, another one is
        counted in ``view_unattached``) or "error"."""
        self.received[topic] += 1
        if topic in self.latched_view:
            self._latched_last.setdefault(worker, {})[topic] = (bytes(data), publish_time_ns)
        ep = next(
            (f for f in reversed(self.files) if f.worker == worker and not f.writer.closed), None
        )
        if ep is None:
            if topic not in self.latched_view:
                self.view_unattached[topic] += 1
            return "held"
        try:
            ep.writer.register(topic, self.view_topics[worker][topic])
            ep.writer.write(topic, data, log_time_ns, publish_time_ns)
        except (OSError, ValueError, LookupError) as exc:
            self.errors[f"{topic}: {type(exc).__name__}: {exc}"] += 1
            return "error"
        return "written"

    def record_shared(
        self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None
    ) -> str:
        """Write a message of a shared topic (no episode, no worker: ``/diagnostics``) into
        the learning file and every open episode file: "written" or "error"."""
        self.received[topic] += 1
        try:
            type_name = self.shared_topics[topic]
            other = self._other_writer()
            other.register(topic, type_name)
            other.write(topic, data, log_time_ns, publish_time_ns)
            for ep in self.files:
                if not ep.writer.closed:
                    ep.writer.register(topic, type_name)
                    ep.writer.write(topic, data, log_time_ns, publish_time_ns)
        except (OSError, ValueError, LookupError) as exc:
            self.errors[f"{topic}: {type(exc).__name__}: {exc}"] += 1
            return "error"
        return "written"

    # --- recording -----------------------------------------------------------------------
    def record(
        self,
        topic: str,
        data: bytes,
        log_time_ns: int,
        publish_time_ns: int | None = None,
        *,
        episode: int | None = None,
        step: int | None = None,
        done: bool = False,
        worker: str = ROOT,
    ) -> str:
        """Record one message; returns "written", "repeat" (an exact repeat of the topic's
        last message: counted, not written), "late" (its episode's file is closed: written apart,
        to ``late_episode_NNNN.mcap``) or "error"
        (the write failed; counted in ``errors``). A step-0 message (not a repeat) of a topic
        whose step 0 the episode id's recording already holds starts a new recording of
        the id if the topic is a start topic or the id's file is closed: the simulator
        restarted and numbers its episodes anew."""
        self.received[topic] += 1
        now = self.clock()
        if (
            episode is not None
            and step is not None
            and self._repeat_filter.is_repeat(topic, episode, step, (topic, bytes(data)))
        ):
            self.repeats[topic] += 1
            ep = self.episodes.get((worker, episode))
            if ep is not None:
                ep.repeats[topic] += 1
            return "repeat"
        try:
            if episode is None:
                self._other_writer().write(topic, data, log_time_ns, publish_time_ns)
                self._other_writer().flush()  # rare messages (one per batch): each one on disk
                return "written"
            ep = self.episodes.get((worker, episode))
            if ep is None or (
                step == 0
                and topic in ep.last_step
                and (topic in self.start_topics or ep.writer.closed)
            ):
                ep = self._open(worker, episode, now, log_time_ns, reused=ep)
            if ep.writer.closed:  # kept apart: the episode's own file is final
                late = self._late_writer(ep)
                late.write(topic, data, log_time_ns, publish_time_ns)
                late.flush()  # rare messages: each one on disk
                ep.late[topic] += 1
                self.late[topic] += 1
                return "late"
            ep.writer.write(topic, data, log_time_ns, publish_time_ns)
        except (OSError, ValueError, LookupError) as exc:
            self.errors[f"{topic}: {type(exc).__name__}: {exc}"] += 1
            return "error"
        ep.last_message = now
        ep.first_log_ns = log_time_ns if ep.first_log_ns is None else ep.first_log_ns
        ep.last_log_ns = log_time_ns
        if step is not None:
            self._track_step(ep, topic, step)
        if done and not ep.done:
            ep.done = True
            ep.ended_at = now
        return "written"

    def count_lost(self, topic: str, count: int) -> None:
        """Messages the middleware reports lost before they reached the recorder."""
        self.lost[topic] += count

    @staticmethod
    def _track_step(ep: EpisodeFile, topic: str, step: int) -> None:
        last = ep.last_step.get(topic)
        if last is not None:
            if step > last + 1:
                ep.step_gaps[topic] += step - last - 1
            elif step <= last:
                ep.step_repeats[topic] += 1
        ep.last_step[topic] = max(step, last if last is not None else step)

    def _open(
        self,
        worker: str,
        episode: int,
        now: float,
        log_time_ns: int,
        reused: EpisodeFile | None = None,
    ) -> EpisodeFile:
        """A new file for ``episode`` of ``worker``; ``reused``: the earlier recording of that
        id (closed now, unless already closed: its episode is over, a new one has the id)."""
        prefix = "" if worker == ROOT else f"{worker_label(worker)}/"
        key = f"{prefix}{episode}"
        mine = [f for f in self.files if f.worker == worker]
        if reused is not None:
            if not reused.writer.closed:
                self._close(reused, "episode id reused (the simulator restarted)")
            key = f"{key}-{sum(1 for f in mine if f.episode == episode)}"
        for other in mine:  # a later episode of this worker started: its earlier ones ended
            restarted = reused is not None  # every episode of the earlier simulator ended
            if (restarted or other.episode < episode) and other.ended_at is None:
                other.ended_at = now
        view = self.view_topics.get(worker, {})
        writer = self._new_writer(
            f"{prefix}episode_{episode:04d}", self.worker_topics.get(worker, {})
        )
        path = writer.path
        ep = EpisodeFile(
            episode=episode,
            writer=writer,
            last_message=now,
            key=key,
            worker=worker,
            file=str(path.relative_to(self.run_dir)),
            view=frozenset(view) | frozenset(self.shared_topics),
        )
        self.episodes[(worker, episode)] = ep
        self.files.append(ep)
        for topic, (data, publish_ns) in self._latched_last.get(worker, {}).items():
            writer.register(topic, view[topic])  # the scene, at the file's start
            writer.write(topic, data, log_time_ns, publish_ns)
        return ep

    def _late_writer(self, ep: EpisodeFile) -> McapEpisodeWriter:
        """``[<worker>/]late_episode_NNNN.mcap``: the messages of ``ep`` that arrived after its
        file closed (readers of episode files, ``episode_*.mcap``, do not take it for one)."""
        if ep.late_writer is None:
            prefix = "" if ep.worker == ROOT else f"{worker_label(ep.worker)}/"
            ep.late_writer = self._new_writer(
                f"{prefix}late_episode_{ep.episode:04d}", self.worker_topics.get(ep.worker, {})
            )
        return ep.late_writer

    def _other_writer(self) -> McapEpisodeWriter:
        if self.other is None:
            self.other = self._new_writer(self.other_file.removesuffix(".mcap"), self.other_topics)
        return self.other

    def _new_writer(self, stem: str, topics: Mapping[str, str]) -> McapEpisodeWriter:
        """A new file ``<stem>.mcap`` (never overwriting one) with this recorder's settings."""
        return McapEpisodeWriter(
            self._free_path(stem),
            topics,
            chunk_size=self.chunk_size,
            compression=self.compression,
            definitions=self._definitions,
        )

    def _free_path(self, stem: str) -> Path:
        """``<stem>.mcap`` in the run folder, or ``<stem>-N.mcap``: never overwrite a file."""
        path, n = self.run_dir / f"{stem}.mcap", 0
        path.parent.mkdir(parents=True, exist_ok=True)
        while path.exists():
            n += 1
            path = self.run_dir / f"{stem}-{n}.mcap"
        return path

    # --- closing -------------------------------------------------------------------------
    def poll(self) -> list[str]:
        """Close every ended episode whose grace period passed (returns their keys in
        ``stats["episodes"]``); flush the open chunks when ``flush_period`` passed since the
        last time (0: never)."""
        now = self.clock()
        if self.flush_period > 0 and now - self._last_flush >= self.flush_period:
            self._last_flush = now
            for ep in self.files:
                if not ep.writer.closed:
                    self._flush(ep)
            if self.other is not None and not self.other.closed:
                try:
                    self.other.flush()
                except OSError as exc:
                    self.errors[f"{self.other.path.name}: flush: {exc}"] += 1
        closed = []
        for ep in self.files:
            if ep.writer.closed or ep.ended_at is None:
                continue
            if now - max(ep.ended_at, ep.last_message) >= self.grace_period:
                self._close(ep, "done" if ep.done else "later episode started")
                closed.append(ep.key)
        if closed:
            self.write_summary()
        return closed

    def _flush(self, ep: EpisodeFile) -> None:
        try:
            ep.writer.flush()
        except OSError as exc:
            self.errors[f"{ep.writer.path.name}: flush: {exc}"] += 1

    def _close(self, ep: EpisodeFile, reason: str) -> None:
        ep.close_reason = reason
        meta = {"episode": str(ep.episode), "done_recorded": str(ep.done).lower()}
        meta["worker"] = ep.worker
        meta["close_reason"] = reason
        meta["counts"] = json.dumps(ep.counts, sort_keys=True)
        if ep.view:
            meta["view_counts"] = json.dumps(ep.view_counts, sort_keys=True)
        try:
            ep.writer.close(meta)
        except OSError as exc:
            self.errors[f"{ep.writer.path.name}: close: {exc}"] += 1

    def close(self) -> None:
        """Close every open file (reason "shutdown") and write ``recording.json``."""
        if self.closed:
            return
        for ep in self.files:
            if not ep.writer.closed:
                self._close(ep, "shutdown")
            if ep.late_writer is not None and not ep.late_writer.closed:
                meta = {"episode": str(ep.episode), "worker": ep.worker, "late_of": ep.file}
                try:
                    ep.late_writer.close(meta)
                except OSError as exc:
                    self.errors[f"{ep.late_writer.path.name}: close: {exc}"] += 1
        if self.other is not None:
            self.other.close()
        self.closed = True
        self.write_summary()

    # --- statistics ----------------------------------------------------------------------
    @property
    def stats(self) -> dict[str, Any]:
        """Counts per topic per episode, late/lost messages and errors (JSON-serialisable)."""
        return {
            "run_dir": str(self.run_dir),
            "topics": {**self.episode_topics, **self.other_topics},
            "view_topics": {t: n for v in self.view_topics.values() for t, n in v.items()},
            "shared_topics": dict(self.shared_topics),
            "episodes": {ep.key: ep.summary() for ep in self.files},
            "learning": None
            if self.other is None
            else {
                "file": self.other.path.name,
                "counts": dict(self.other.counts),
                "closed": self.other.closed,
            },
            "received": dict(self.received),
            "repeats_not_written": dict(self.repeats),
            "late_written_apart": dict(self.late),
            "view_unattached": dict(self.view_unattached),
            "lost_in_middleware": dict(self.lost),
            "errors": dict(self.errors),
            "closed": self.closed,
        }

    def summary(self) -> str:
        """One line per episode plus the totals, for logs."""
        lines = []
        for ep in self.files:
            counts = ", ".join(f"{t} {n}" for t, n in ep.writer.counts.items())
            state = f"closed ({ep.close_reason})" if ep.writer.closed else "open"
            lines.append(f"episode {ep.key}: {ep.file} {state}: {counts}")
        if self.other is not None:
            counts = ", ".join(f"{t} {n}" for t, n in self.other.counts.items())
            lines.append(f"{self.other.path.name}: {counts}")
        lines.append(
            f"received {sum(self.received.values())}, repeats {sum(self.repeats.values())}, "
            f"late {sum(self.late.values())}, "
            f"lost {sum(self.lost.values())}, errors {sum(self.errors.values())}"
        )
        return "\n".join(lines)

    def write_summary(self) -> Path:
        """Write ``recording.json`` atomically (temp file + rename)."""
        path = self.run_dir / "recording.json"
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(self.stats, indent=2, sort_keys=True) + "\n")
        os.replace(tmp, path)
        return path


__all__ = ["COMPRESSIONS", "EpisodeFile", "EpisodeRecorder", "McapEpisodeWriter"]
