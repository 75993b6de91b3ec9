"""Reading episode MCAP files (rosbag2 layout) with integrity checks.

``read_raw`` walks the file record by record (framing here, record parsing by the ``mcap``
library) and checks everything the writer protects: magic, every chunk's CRC, the data
section CRC, the summary CRC and the statistics' message counts. A damaged file raises
``BagReadError`` naming the file, the byte offset and what is wrong. With
``allow_truncated=True`` a file that merely ends early (a recorder killed mid-episode) yields
the messages of its complete chunks, and ``RawEpisode.problem`` says what is missing;
corruption (a CRC mismatch, a malformed record) still raises.

``read_episode`` returns rclpy-deserialized messages per topic (rclpy imported lazily).

Topic names stay as recorded (what rosbag2 would record: ``/vessel_state`` for the single
stack, ``/worker_3/vessel_state`` for a worker's episode). Readers that want "the states" of
a file, whichever worker recorded it, ask :func:`messages_of` / :func:`episode_worker` with
the relative name (``vessel_state``): a relative name matches a recorded topic by its last
segments (``asv_common.workers.name_matches``), and a file holds one worker's topics.
"""

from __future__ import annotations

import dataclasses
import io
import re
import struct
import zlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from mcap.data_stream import ReadDataStream
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    Chunk,
    DataEnd,
    Footer,
    Header,
    Message,
    Metadata,
    Schema,
    Statistics,
)
from mcap.stream_reader import CRCValidationError, breakup_chunk

from asv_common import names
from asv_common.workers import ROOT, name_matches, topic_namespace
from asv_recording.msg_definitions import MessageDefinitionError, full_definition, import_type

MAGIC = bytes([137, 77, 67, 65, 80, 48, 13, 10])
_KNOWN_OPCODES = {int(op) for op in Opcode}
_FOOTER_LEN = 1 + 8 + 8 + 8 + 4


class BagReadError(Exception):
    """An MCAP file cannot be read: ``path`` and ``problem`` say which and why."""

    def __init__(self, path: str | Path, problem: str) -> None:
        super().__init__(f"{path}: {problem}")
        self.path = Path(path)
        self.problem = problem


@dataclass(frozen=True)
class RawMessage:
    topic: str
    type_name: str
    log_time_ns: int
    publish_time_ns: int
    data: bytes


@dataclass
class RawEpisode:
    """The messages of one file in file (= recording) order, and what it declares."""

    path: Path
    topics: dict[str, str] = field(default_factory=dict)  # topic -> pkg/msg/Type
    definitions: dict[str, str] = field(default_factory=dict)  # pkg/msg/Type -> schema text
    messages: list[RawMessage] = field(default_factory=list)
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    complete: bool = False  # footer reached and every check passed
    problem: str | None = None  # with allow_truncated: why the file is incomplete

    def counts(self) -> dict[str, int]:
        out = {topic: 0 for topic in self.topics}
        for m in self.messages:
            out[m.topic] += 1
        return out


class _Truncated(Exception):
    pass


class _Parser:
    def __init__(self, path: Path, data: bytes) -> None:
        self.path, self.data = path, data
        self.episode = RawEpisode(path=path)
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.statistics: Statistics | None = None
        self.data_end_at: int | None = None
        self.per_channel: dict[int, int] = {}

    def fail(self, problem: str) -> BagReadError:
        return BagReadError(self.path, problem)

    def run(self) -> None:
        data = self.data
        if len(data) < len(MAGIC) and MAGIC.startswith(data):
            raise _Truncated(f"ends at byte {len(data)}, inside the MCAP magic")
        if data[: len(MAGIC)] != MAGIC:
            raise self.fail("not an MCAP file (no MCAP magic at the start)")
        pos = len(MAGIC)
        while True:
            if pos == len(data):
                raise _Truncated(f"ends at byte {pos} without a footer (file was not closed)")
            if len(data) - pos < 9:
                raise _Truncated(f"ends inside a record header at byte {pos}")
            opcode, length = struct.unpack_from("<BQ", data, pos)
            if opcode not in _KNOWN_OPCODES:
                raise self.fail(f"unknown record opcode 0x{opcode:02x} at byte {pos}")
            end = pos + 9 + length
            if end > len(data):
                name = Opcode(opcode).name
                raise _Truncated(
                    f"{name} record at byte {pos} needs {length} bytes, "
                    f"{len(data) - pos - 9} remain (truncated or corrupted)"
                )
            try:
                record = self.parse(opcode, pos, data[pos + 9 : end], length)
            except BagReadError:
                raise
            except Exception as exc:
                name = Opcode(opcode).name
                raise self.fail(f"malformed {name} record at byte {pos}: {exc!r}") from None
            pos = end
            if isinstance(record, Footer):
                self.check_end(pos, record)
                return

    def parse(self, opcode: int, pos: int, body: bytes, length: int) -> Any:
        stream = ReadDataStream(io.BytesIO(body))
        if opcode == Opcode.HEADER:
            header = Header.read(stream)
            if header.profile != "ros2":
                raise self.fail(f"profile {header.profile!r}, expected 'ros2'")
            return header
        if opcode == Opcode.CHUNK:
            chunk = Chunk.read(stream)
            try:
                records = breakup_chunk(chunk, validate_crc=True)
            except CRCValidationError:
                raise self.fail(f"chunk at byte {pos} is corrupted (CRC mismatch)") from None
            except Exception as exc:
                raise self.fail(f"chunk at byte {pos} has malformed contents: {exc!r}") from None
            for record in records:  # all or nothing: the chunk's CRC matched
                self.add(record, pos)
            return chunk
        if opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE):
            record = {Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read}.get(opcode)
            self.add(Message.read(stream, length) if record is None else record(stream), pos)
            return None
        if opcode == Opcode.DATA_END:
            record = DataEnd.read(stream)
            crc = zlib.crc32(self.data[:pos])
            if record.data_section_crc not in (0, crc):
                raise self.fail("data section CRC mismatch (corrupted)")
            self.data_end_at = pos
            return record
        if opcode == Opcode.METADATA:
            meta = Metadata.read(stream)
            self.episode.metadata[meta.name] = dict(meta.metadata)
            return meta
        if opcode == Opcode.STATISTICS:
            self.statistics = Statistics.read(stream)
            return self.statistics
        if opcode == Opcode.FOOTER:
            return Footer.read(stream)
        return None  # index records and attachments: covered by the CRCs, not needed

    def add(self, record: Any, pos: int) -> None:
        if isinstance(record, Schema):
            self.schemas[record.id] = record
            if record.encoding != "ros2msg":
                raise self.fail(f"schema {record.name!r}: encoding {record.encoding!r}")
            self.episode.definitions[record.name] = record.data.decode()
        elif isinstance(record, Channel):
            schema = self.schemas.get(record.schema_id)
            if schema is None:
                raise self.fail(f"channel {record.topic!r} refers to a missing schema")
            if record.message_encoding != "cdr":
                raise self.fail(f"channel {record.topic!r}: encoding {record.message_encoding!r}")
            self.channels[record.id] = record
            self.episode.topics[record.topic] = schema.name
        elif isinstance(record, Message):
            channel = self.channels.get(record.channel_id)
            if channel is None:
                raise self.fail(f"message at byte {pos} on undeclared channel {record.channel_id}")
            self.per_channel[channel.id] = self.per_channel.get(channel.id, 0) + 1
            self.episode.messages.append(
                RawMessage(
                    channel.topic,
                    self.episode.topics[channel.topic],
                    record.log_time,
                    record.publish_time,
                    bytes(record.data),
                )
            )

    def check_end(self, pos: int, footer: Footer) -> None:
        data = self.data
        if data[pos:] != MAGIC:
            if MAGIC.startswith(data[pos:]):
                raise _Truncated(f"ends inside the closing magic at byte {len(data)}")
            raise self.fail(f"{len(data) - pos} bytes after the footer instead of the magic")
        if self.data_end_at is None:
            raise self.fail("no DataEnd record before the footer")
        start = footer.summary_start or pos - _FOOTER_LEN
        if footer.summary_crc and zlib.crc32(data[start : pos - 4]) != footer.summary_crc:
            raise self.fail("summary CRC mismatch (corrupted)")
        stats = self.statistics
        if stats is not None and (
            stats.message_count != len(self.episode.messages)
            or {k: v for k, v in stats.channel_message_counts.items() if v} != self.per_channel
        ):
            raise self.fail(
                f"statistics count {stats.message_count} messages, "
                f"the chunks hold {len(self.episode.messages)}"
            )
        self.episode.complete = True


def read_raw(path: str | Path, *, allow_truncated: bool = False) -> RawEpisode:
    """Every message of ``path`` as raw CDR bytes; see the module docstring for the checks."""
    path = Path(path)
    try:
        data = path.read_bytes()
    except OSError as exc:
        raise BagReadError(path, f"cannot read: {exc.strerror or exc}") from None
    parser = _Parser(path, data)
    try:
        parser.run()
    except _Truncated as exc:
        if not allow_truncated:
            raise BagReadError(path, f"incomplete: {exc}") from None
        parser.episode.problem = str(exc)
    return parser.episode


def _normalized(definition: str) -> list[str]:
    """Definition lines without comments and blank lines (comment edits do not matter)."""
    lines = (re.sub(r"\s+", " ", line.split("#", 1)[0]).strip() for line in definition.split("\n"))
    return [line for line in lines if line]


def message_classes(episode: RawEpisode) -> dict[str, type]:
    """The installed class of every recorded type; the recorded definition must match the
    installed one (else rclpy would silently misread the bytes)."""
    classes = {}
    for name, recorded in episode.definitions.items():
        try:
            classes[name] = import_type(name)
            installed = full_definition(name)
        except MessageDefinitionError as exc:
            raise BagReadError(episode.path, str(exc)) from None
        if _normalized(installed) != _normalized(recorded):
            raise BagReadError(
                episode.path, f"recorded definition of {name} differs from the installed one"
            )
    return classes


def read_episode(
    path: str | Path,
    *,
    allow_truncated: bool = False,
    topics: Iterable[str] | None = None,
    matching: Iterable[str] | None = None,
) -> dict[str, list[tuple[int, Any]]]:
    """``{topic: [(log_time_ns, message), ...]}`` in recording order, messages deserialized
    by rclpy into the installed types; every declared topic is a key (maybe empty). Topic
    names are as recorded (fully qualified, e.g. ``/vessel_state``). ``topics``: only these
    recorded names; ``matching``: only the topics these names stand for (``matching_topics``:
    a relative name matches in any namespace), e.g. to skip the view topics."""
    from rclpy.serialization import deserialize_message

    episode = read_raw(path, allow_truncated=allow_truncated)
    wanted = None if topics is None else set(topics)
    if matching is not None:
        found = {t for name in matching for t in matching_topics(episode.topics, name)}
        wanted = found if wanted is None else wanted & found
    if wanted is not None:
        episode = dataclasses.replace(
            episode, topics={t: n for t, n in episode.topics.items() if t in wanted}
        )
    classes = message_classes(episode)
    out: dict[str, list[tuple[int, Any]]] = {
        t: [] for t in episode.topics if wanted is None or t in wanted
    }
    for m in episode.messages:
        if m.topic not in out:
            continue
        try:
            msg = deserialize_message(m.data, classes[m.type_name])
        except Exception as exc:
            problem = f"a {m.type_name} message on {m.topic} does not deserialize: {exc}"
            raise BagReadError(episode.path, problem) from None
        out[m.topic].append((m.log_time_ns, msg))
    return out


def matching_topics(topics: Iterable[str], name: str) -> list[str]:
    """The recorded topics ``name`` stands for (absolute: itself; relative: by its last
    segments, in any namespace)."""
    return [t for t in topics if name_matches(t, name)]


def messages_of(topics: Mapping[str, list[Any]], name: str) -> list[Any]:
    """The recorded messages of the topic ``name`` (relative: in whichever worker's
    namespace the file holds it); [] if the file has none. A file holding the topic of two
    workers raises ValueError (an episode file holds one worker's)."""
    found = matching_topics(topics, name)
    if len(found) > 1:
        raise ValueError(f"{name!r} matches several recorded topics {found}")
    return list(topics[found[0]]) if found else []


def episode_worker(topics: Iterable[str], name: str = names.VESSEL_STATE) -> str:
    """The worker (namespace) whose topic ``name`` an episode file holds: ``/`` for the single
    stack's ``/vessel_state``, ``/worker_3`` for ``/worker_3/vessel_state``; ``/`` if absent."""
    found = matching_topics(topics, name)
    if len(found) > 1:
        raise ValueError(f"{name!r} matches several recorded topics {found}")
    return topic_namespace(found[0], name) if found else ROOT


__all__ = [
    "BagReadError",
    "episode_worker",
    "matching_topics",
    "messages_of",
    "RawEpisode",
    "RawMessage",
    "message_classes",
    "read_episode",
    "read_raw",
]
