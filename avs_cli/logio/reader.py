"""Reading avs logs back (MCAP, ROS 2 bag, ROS 1 bag): ticks, metadata, the scenario, a summary.

:func:`log_format` tells the kind of a path; bags are read by :mod:`.bag_reader` (rosbags'
AnyReader), plain MCAP files here, and every function returns the same records for all three.
A ROS 2 bag directory without ``metadata.yaml`` (a killed run) is read through its MCAP
storage file, as a truncated log. Messages are decoded by :mod:`.unwire`'s compiled plans
(the type store's deserialiser for any message they don't fit): the same objects, faster.

MCAP:
Every reader walks the file's records front to back and parses a record only once all of its
bytes are in the file. A complete file and one that never got its summary and footer (a
killed run) therefore read the same way: the truncated one simply ends after its last complete
chunk, with ``is_truncated(path)`` (and ``summarize(path).truncated``) saying so. Records are
parsed by ``mcap``'s own record classes; only the framing (opcode, length) is done here, because
``mcap.StreamReader`` raises assorted errors (EndOfFile, struct.error, zstd errors) at a cut.

Integrity: every chunk is checked as it is opened: its uncompressed CRC (when the writer set
one), its decompression (a zstd or lz4 error is damage, never a traceback), its records (none
may run past the chunk's end) and its messages' log times (inside the chunk's declared range);
the data section's CRC is checked where the DataEnd record carries one. A damaged chunk is
skipped: :func:`read_ticks` warns (:class:`~avs_cli.errors.LogWarning`) naming the ticks lost,
or, with ``complete=True`` (a command that needs every tick), raises a LogError.
"""

from __future__ import annotations

import io
import os
import struct
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from types import TracebackType
from typing import IO, Any, Final, Literal

import lz4.frame
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Message, Metadata, Schema, Statistics, SummaryOffset

from avs_cli.core.records import ServoStep
from avs_cli.errors import LogError, LogWarning
from avs_cli.logio.bag_common import METADATA_NAME, ROSBAG2_METADATA, SCENARIO_YAML_KEY
from avs_cli.logio.checksum import crc32
from avs_cli.logio.convert import (
    REQUIRED_TICK_TOPICS,
    SCENE_TOPICS,
    TICK_TOPICS,
    TOPIC_SCENARIO,
    TOPIC_TF_STATIC,
    TOPICS,
    Serialized,
    cdr_decoder,
    deserialize,
    servo_step_from_message,
    tick_from_messages,
)
from avs_cli.logio.msgs import SERVO_STEP_TYPE
from avs_cli.logio.records import Tick


def _bag_reader() -> Any:
    """The ROS bag readers, imported when a bag is read (they load rosbags' readers and YAML)."""
    from avs_cli.logio import bag_reader

    return bag_reader


MAGIC: Final = b"\x89MCAP0\r\n"
#: The first line of every ROS 1 bag (format 2.0).
ROSBAG1_MAGIC: Final = b"#ROSBAG V2.0\n"
LogFormat = Literal["mcap", "rosbag2", "rosbag1"]
_PREFIX: Final = struct.Struct("<BQ")  # record opcode, length of the record body [bytes]
_FOOTER_BODY_BYTES: Final = 8 + 8 + 4  # summary_start, summary_offset_start, summary_crc
_FOOTER_BODY: Final = struct.Struct("<QQI")


@dataclass(frozen=True)
class TopicSummary:
    """One topic of a log: its message type and how many messages it holds."""

    topic: str
    msgtype: str
    message_count: int


@dataclass(frozen=True)
class LogSummary:
    """What a log holds. Times are log times [ns, simulated]; None when it has no messages."""

    topics: tuple[TopicSummary, ...]
    message_count: int
    start_ns: int | None
    end_ns: int | None
    #: True when the file has no footer (the run was killed): it ends at its last whole chunk
    truncated: bool
    #: the log's format: "mcap", "rosbag2" or "rosbag1"
    format: LogFormat = "mcap"

    def count(self, topic: str) -> int:
        """Messages on ``topic`` (0 if the log has no such topic)."""
        return sum(t.message_count for t in self.topics if t.topic == topic)


@dataclass(frozen=True)
class ChunkDamage:
    """A chunk that failed its checks and was skipped. Times are the chunk's declared log
    times [ns]; ``index`` counts chunk records from 0 in file order (-1: outside any chunk)."""

    index: int
    start_ns: int
    end_ns: int
    #: what failed, e.g. "failed its CRC"
    reason: str
    #: the log's first log time [ns] as far as the scan knows it (times are shown from it)
    log_start_ns: int = 0

    def describe(self, what: str = "") -> str:
        where = "the data section" if self.index < 0 else f"chunk {self.index}"
        return f"{where}{f' ({what})' if what else ''} {self.reason}"


class _RecordScan:
    """Walks an MCAP file's data section record by record, stopping cleanly at a cut.

    A chunk that fails its checks is passed over and listed in :attr:`damage`;
    ``on_damage`` (if given) is called with it first and may raise.
    """

    def __init__(
        self, path: str | Path, on_damage: Callable[[ChunkDamage], None] | None = None
    ) -> None:
        self.path = Path(path)
        self._file: IO[bytes] | None = None
        self.size = 0
        self.schemas: dict[int, Schema] = {}
        self.channels: dict[int, Channel] = {}
        self.damage: list[ChunkDamage] = []
        self._on_damage = on_damage
        #: the first chunk's declared start [ns] (None before the first chunk)
        self.first_ns: int | None = None

    def __enter__(self) -> _RecordScan:
        try:
            self._file = open(self.path, "rb")  # noqa: SIM115 - closed in __exit__
        except OSError as error:
            raise LogError(f"cannot open log {self.path}: {error.strerror}") from error
        self.size = os.fstat(self._file.fileno()).st_size
        if self._file.read(len(MAGIC)) != MAGIC:
            self._file.close()
            raise LogError(f"{self.path} is not an MCAP file (no MCAP magic at its start)")
        return self

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    @property
    def file(self) -> IO[bytes]:
        assert self._file is not None, "use _RecordScan as a context manager"
        return self._file

    def has_footer(self) -> bool:
        """Whether the file ends in a footer record and the closing magic, i.e. was finished."""
        tail_bytes = _PREFIX.size + _FOOTER_BODY_BYTES + len(MAGIC)
        if self.size < len(MAGIC) + tail_bytes:
            return False
        position = self.file.tell()
        self.file.seek(self.size - tail_bytes)
        tail = self.file.read(tail_bytes)
        self.file.seek(position)
        opcode, length = _PREFIX.unpack_from(tail)
        return opcode == Opcode.FOOTER and length == _FOOTER_BODY_BYTES and tail.endswith(MAGIC)

    def records(self, *, open_chunks: bool = True) -> Iterator[object]:
        """The data section's records, chunk contents inlined (or chunks skipped unread).

        Stops at the DataEnd record or at the first record the file doesn't hold whole (in a
        finished file, whose footer says it was not cut, that is damage: LogError).
        """
        f = self.file
        f.seek(0)
        crc = crc32(f.read(len(MAGIC)))
        position = len(MAGIC)
        chunk_index = -1
        while position + _PREFIX.size <= self.size:
            prefix = f.read(_PREFIX.size)
            opcode, length = _PREFIX.unpack(prefix)
            record_start = position
            position += _PREFIX.size
            if opcode == Opcode.DATA_END and position + length <= self.size:
                if open_chunks:
                    self._check_data_section_crc(f.read(length), crc)
                return
            if position + length > self.size or opcode == Opcode.FOOTER:
                if opcode != Opcode.FOOTER and self.has_footer():
                    raise LogError(
                        f"{self.path}: the record at byte {record_start} claims {length} bytes,"
                        " past the file's end, in a finished file: the log is corrupt from there on"
                    )
                return
            position += length
            if opcode == Opcode.CHUNK:
                chunk_index += 1
            if (opcode == Opcode.CHUNK and not open_chunks) or opcode not in _PARSED:
                if open_chunks:
                    crc = crc32(f.read(length), crc32(prefix, crc))
                else:
                    f.seek(length, io.SEEK_CUR)
                continue
            body = f.read(length)
            if open_chunks:
                crc = crc32(body, crc32(prefix, crc))
            if opcode == Opcode.CHUNK:
                if self.first_ns is None and len(body) >= 8:
                    (self.first_ns,) = struct.unpack_from("<Q", body, 0)
                try:
                    records = _chunk_records(body)
                except _ChunkCorrupt as error:
                    self._damaged(
                        ChunkDamage(
                            chunk_index, error.start_ns, error.end_ns, str(error), self.first_ns or 0
                        )
                    )
                    continue
            else:
                try:
                    records = (
                        [_message(memoryview(body), 0, length)]
                        if opcode == Opcode.MESSAGE
                        else [_parse(opcode, body)]
                    )
                except (McapError, ValueError, struct.error, UnicodeDecodeError) as error:
                    raise LogError(
                        f"{self.path}: corrupt {Opcode(opcode).name} record ending at byte"
                        f" {position}: {error}"
                    ) from error
            for record in records:
                if type(record) is not Message:  # most records are; the check is per record
                    if isinstance(record, Schema):
                        self.schemas[record.id] = record
                    elif isinstance(record, Channel):
                        self.channels[record.id] = record
                yield record

    def _check_data_section_crc(self, body: bytes, crc: int) -> None:
        try:
            (expected,) = struct.unpack_from("<I", body, 0)
        except struct.error:
            return
        if expected != 0 and expected != crc:
            self._damaged(ChunkDamage(-1, 0, 0, "failed its CRC (a record outside the chunks is damaged)"))

    def _damaged(self, damage: ChunkDamage) -> None:
        self.damage.append(damage)
        if self._on_damage is not None:
            self._on_damage(damage)

    def messages(self) -> Iterator[tuple[Channel, str, Message]]:
        """(channel, schema name, message) for every message, in file order."""
        # (channel, schema name) per channel id, forgotten whenever a schema or channel record
        # comes by (one may redefine what an id means)
        known: dict[int, tuple[Channel, str]] = {}
        for record in self.records():
            if not isinstance(record, Message):
                if isinstance(record, Schema | Channel):
                    known.clear()
                continue
            entry = known.get(record.channel_id)
            if entry is None:
                channel = self.channels.get(record.channel_id)
                if channel is None:
                    raise LogError(
                        f"{self.path}: message on channel {record.channel_id}"
                        " before its channel record"
                    )
                schema = self.schemas.get(channel.schema_id)
                entry = known[record.channel_id] = (channel, schema.name if schema is not None else "")
            yield entry[0], entry[1], record


_PARSED: Final[dict[int, type]] = {
    Opcode.CHUNK: Chunk,
    Opcode.MESSAGE: Message,
    Opcode.SCHEMA: Schema,
    Opcode.CHANNEL: Channel,
    Opcode.METADATA: Metadata,
}
#: Chunk record body up to its compression string: message_start_time u64, message_end_time
#: u64, uncompressed_size u64, uncompressed_crc u32, length of the compression string u32.
_CHUNK_HEAD: Final = struct.Struct("<QQQII")
_RECORDS_LENGTH: Final = struct.Struct("<Q")
#: Message record body before its data: channel_id u16, sequence u32, log_time u64,
#: publish_time u64.
_MESSAGE_HEAD: Final = struct.Struct("<HIQQ")
#: Messages at least this long [bytes] (images) are returned as views on their decompressed
#: chunk; shorter ones are copied, so a kept step record doesn't keep its whole chunk alive.
_VIEW_MIN_BYTES: Final = 64 * 1024
_ZSTD: Final = zstandard.ZstdDecompressor()
_OP_MESSAGE: Final = int(Opcode.MESSAGE)


#: The summary records :func:`_summary_topic_counts` reads.
_SUMMARY_RECORDS: Final[dict[int, type]] = {
    Opcode.CHANNEL: Channel,
    Opcode.STATISTICS: Statistics,
    Opcode.SUMMARY_OFFSET: SummaryOffset,
}


def _parse(opcode: int, body: bytes | memoryview, kinds: dict[int, type] = _PARSED) -> object:
    return kinds[opcode].read(ReadDataStream(io.BytesIO(body)))  # type: ignore[attr-defined]


def _message(view: memoryview, start: int, length: int) -> Message:
    """The Message record whose body is ``view[start : start + length]``."""
    channel_id, sequence, log_time, publish_time = _MESSAGE_HEAD.unpack_from(view, start)
    data = view[start + _MESSAGE_HEAD.size : start + length]
    return Message(
        channel_id=channel_id,
        log_time=log_time,
        data=data if len(data) >= _VIEW_MIN_BYTES else bytes(data),  # type: ignore[arg-type]
        publish_time=publish_time,
        sequence=sequence,
    )


class _ChunkCorrupt(Exception):
    """A chunk failed a check; carries its declared time range [ns] for the warning."""

    def __init__(self, message: str, start_ns: int, end_ns: int) -> None:
        super().__init__(message)
        self.start_ns = start_ns
        self.end_ns = end_ns


def _chunk_records(body: bytes) -> list[object]:
    """The schema, channel and message records of a chunk record's body, decompressed once
    and checked (CRC, framing, log times): _ChunkCorrupt if any check fails.

    Done here rather than by ``mcap``'s ``breakup_chunk``, which copies every message's bytes
    through a BytesIO (a 512x512 image: ~25 % of the read time).
    """
    try:
        start_ns, end_ns, uncompressed_size, crc, compression_length = _CHUNK_HEAD.unpack_from(body, 0)
    except struct.error:
        raise _ChunkCorrupt("is too short for a chunk header", 0, 0) from None

    def corrupt(what: str) -> _ChunkCorrupt:
        return _ChunkCorrupt(what, start_ns, end_ns)

    position = _CHUNK_HEAD.size
    try:
        compression = body[position : position + compression_length].decode()
        position += compression_length
        (records_length,) = _RECORDS_LENGTH.unpack_from(body, position)
    except (UnicodeDecodeError, struct.error):
        raise corrupt("has a corrupt header") from None
    position += _RECORDS_LENGTH.size
    compressed = memoryview(body)[position : position + records_length]
    if len(compressed) != records_length:
        raise corrupt(f"holds {len(compressed)} of its {records_length} record bytes")
    try:
        if compression == "zstd":
            data = _ZSTD.decompress(compressed, max_output_size=uncompressed_size)
        elif compression == "lz4":
            data = lz4.frame.decompress(compressed)
        elif compression == "":
            data = bytes(compressed)
        else:
            raise corrupt(f"has an unsupported compression {compression!r}")
    except (zstandard.ZstdError, RuntimeError, ValueError, MemoryError) as error:
        raise corrupt(f"does not decompress ({compression}: {error})") from None
    if len(data) != uncompressed_size:
        raise corrupt(f"decompresses to {len(data)} bytes, not {uncompressed_size}")
    if crc != 0 and crc32(data) != crc:
        raise corrupt("failed its CRC")
    view = memoryview(data)
    records: list[object] = []
    position = 0
    size = len(view)
    # The loop below runs once per message (ten per tick): _message inlined, the constants
    # and the unpackers bound to locals (an Opcode member is an enum attribute lookup).
    prefix, prefix_size = _PREFIX.unpack_from, _PREFIX.size
    head, head_size = _MESSAGE_HEAD.unpack_from, _MESSAGE_HEAD.size
    append = records.append
    while position < size:
        if position + prefix_size > size:
            raise corrupt("ends inside a record header")
        opcode, length = prefix(view, position)
        position += prefix_size
        end = position + length
        if end > size:
            raise corrupt("holds a record that runs past the chunk's end")
        try:
            if opcode == _OP_MESSAGE:
                channel_id, sequence, log_time, publish_time = head(view, position)
                if not start_ns <= log_time <= end_ns:
                    raise corrupt(
                        f"holds a message at log time {log_time} ns, outside the chunk's"
                        f" {start_ns}-{end_ns} ns"
                    )
                payload: bytes | memoryview = view[position + head_size : end]
                if end - position - head_size < _VIEW_MIN_BYTES:
                    payload = bytes(payload)
                append(Message(channel_id, log_time, payload, publish_time, sequence))  # type: ignore[arg-type]
            elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
                records.append(_parse(opcode, view[position : position + length]))
        except (McapError, ValueError, struct.error, UnicodeDecodeError) as error:
            name = Opcode(opcode).name if opcode in Opcode._value2member_map_ else opcode
            raise corrupt(f"holds a corrupt {name} record ({error})") from None
        position += length
    return records


def log_format(path: str | Path) -> LogFormat:
    """What ``path`` is: "mcap", "rosbag2" (a bag directory) or "rosbag1"; LogError otherwise."""
    path = Path(path)
    if path.is_dir():
        if (path / ROSBAG2_METADATA).is_file():
            return "rosbag2"
        if _unfinished_rosbag2_storage(path) is not None:
            return "mcap"
        raise LogError(f"{path} is a directory but not a ROS 2 bag (no {ROSBAG2_METADATA})")
    if path.name == ROSBAG2_METADATA or path.suffix == ".db3":
        return log_format(path.parent)
    try:
        with open(path, "rb") as f:
            start = f.read(max(len(MAGIC), len(ROSBAG1_MAGIC)))
    except OSError as error:
        raise LogError(f"cannot open log {path}: {error.strerror}") from error
    if not start:
        raise LogError(f"{path} is empty: not a log (a run killed before its first write?)")
    if start.startswith(MAGIC):
        return "mcap"
    if start.startswith(ROSBAG1_MAGIC):
        return "rosbag1"
    raise LogError(f"{path} is not an MCAP file or a ROS bag (no MCAP or ROS bag magic at its start)")


def _unfinished_rosbag2_storage(path: Path) -> Path | None:
    """The MCAP storage file of a ROS 2 bag directory that never got its metadata.yaml."""
    storage = sorted(path.glob("*.mcap"))
    return storage[0] if len(storage) == 1 else None


def _mcap_file(path: str | Path) -> Path:
    """The MCAP file to scan for ``path`` (itself, or an unfinished rosbag2's storage file)."""
    path = Path(path)
    if path.is_dir():
        storage = _unfinished_rosbag2_storage(path)
        if storage is not None:
            return storage
    return path


def _is_bag(path: str | Path) -> bool:
    return log_format(path) != "mcap"


def is_truncated(path: str | Path) -> bool:
    """True when the log never got its footer or index (its run was killed): it ends at a cut.

    A ROS 1 bag is truncated when its header still says ``index_pos = 0``; a ROS 2 bag that
    opens has its metadata.yaml (a killed MCAP-storage one is read as its MCAP file).
    """
    if _is_bag(path):
        from avs_cli.logio import ros1_recover  # rosbags' ROS 1 reader, for a bag only

        return Path(path).is_file() and ros1_recover.is_unindexed(path)
    with _RecordScan(_mcap_file(path)) as scan:
        return not scan.has_footer()


@dataclass(frozen=True)
class RecordedTick:
    """A tick read back, with the log's own messages at its stamp on the tick topics
    (``/tf`` included), their bytes exactly as the file holds them, in file order: what a
    sink's ``write_recorded`` copies into a new log of the same serialization."""

    tick: Tick
    messages: tuple[Serialized, ...]


def read_ticks(path: str | Path, complete: bool = False) -> Iterator[Tick]:
    """Every whole tick of the log, in the order written.

    Topics other than the tick topics are skipped. On a truncated log the ticks of its complete
    chunks are yielded and iteration ends cleanly; a tick split by the cut is dropped. A
    damaged chunk (see the module docstring) is skipped with a LogWarning naming the ticks
    lost, or, with ``complete``, ends the read with a LogError. Arrays in the ticks are
    read-only views on the message bytes.
    """
    for recorded in _read_ticks(path, complete, keep_messages=False):
        yield recorded.tick


def _refuse_damage(path: Path) -> Callable[[ChunkDamage], None]:
    def refuse(damage: ChunkDamage) -> None:
        raise LogError(
            f"{path}: {damage.describe(_log_times(damage))}: this command needs every tick;"
            " avs replay and avs recover skip the damaged chunk"
        )

    return refuse


def _log_times(damage: ChunkDamage) -> str:
    if damage.index < 0:
        return ""
    start_s = (damage.start_ns - damage.log_start_ns) / 1e9
    end_s = (damage.end_ns - damage.log_start_ns) / 1e9
    return f"t = {start_s:.3f}–{end_s:.3f} s"


class _LostTicks:
    """Turns skipped chunks into one warning each, naming the ticks (servo step indices)
    between the last whole tick before the damage and the first one after it."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self.last_step: int | None = None
        self.reported = 0

    def tick(self, scan: _RecordScan, step: int) -> None:
        if self.reported < len(scan.damage):
            first = 0 if self.last_step is None else self.last_step + 1
            if step - 1 < first:
                self._warn(scan, "no whole tick in it")
            else:
                self._warn(scan, f"ticks {first}–{step - 1}" if step - 1 > first else f"tick {first}")
        self.last_step = step

    def end(self, scan: _RecordScan) -> None:
        if self.reported < len(scan.damage):
            first = 0 if self.last_step is None else self.last_step + 1
            self._warn(scan, f"ticks from {first} to the log's end")

    def _warn(self, scan: _RecordScan, ticks: str) -> None:
        new = scan.damage[self.reported :]
        self.reported = len(scan.damage)
        chunks = [d for d in new if d.index >= 0]
        if chunks:
            named = "; ".join(d.describe(ticks if i == 0 else "") for i, d in enumerate(chunks))
            warnings.warn(f"{self.path}: {named}; skipped", LogWarning, stacklevel=4)
        for damage in new:
            if damage.index < 0:
                warnings.warn(f"{self.path}: {damage.describe()}", LogWarning, stacklevel=4)


def read_recorded_ticks(path: str | Path, complete: bool = False) -> Iterator[RecordedTick]:
    """Every whole tick of the log with its recorded messages (see :func:`read_ticks`)."""
    return _read_ticks(path, complete, keep_messages=True)


def _read_ticks(path: str | Path, complete: bool, keep_messages: bool) -> Iterator[RecordedTick]:
    """The ticks, with their recorded messages if ``keep_messages`` (else ``messages=()``:
    :func:`read_ticks` does not collect what it would throw away)."""
    if _is_bag(path):
        for tick, messages in _bag_reader().read_bag_ticks(Path(path), keep_messages):
            yield RecordedTick(tick, messages)
        return
    mcap_path = _mcap_file(path)
    on_damage = _refuse_damage(Path(path)) if complete else None
    lost = _LostTicks(Path(path))
    decode = cdr_decoder()
    with _RecordScan(mcap_path, on_damage) as scan:
        pending: dict[int, dict[str, Any]] = {}
        raw: dict[int, list[Serialized]] = {}
        seen_damage = 0
        for channel, schema_name, message in scan.messages():
            topic = channel.topic
            if topic not in TICK_TOPICS:
                continue
            if len(scan.damage) != seen_damage:
                # a tick split by a skipped chunk never completes: forget its parts
                seen_damage = len(scan.damage)
                pending.clear()
                raw.clear()
            expected = TOPICS[topic]
            if schema_name != expected:
                raise LogError(
                    f"{scan.path}: topic {topic} has type {schema_name!r}, expected {expected}"
                )
            stamp = message.log_time
            if keep_messages:
                raw.setdefault(stamp, []).append(Serialized(topic, expected, message.data, stamp))
            if topic not in REQUIRED_TICK_TOPICS:
                continue
            parts = pending.setdefault(stamp, {})
            parts[topic] = decode(message.data, expected)
            if len(parts) == len(REQUIRED_TICK_TOPICS):
                del pending[stamp]
                tick = tick_from_messages(stamp, parts)
                lost.tick(scan, int(tick.servo.step))
                yield RecordedTick(tick, tuple(raw.pop(stamp, ())))
        lost.end(scan)
        if pending and scan.has_footer() and not scan.damage:
            stamp, parts = next(iter(pending.items()))
            missing = ", ".join(sorted(REQUIRED_TICK_TOPICS - parts.keys()))
            raise LogError(f"{scan.path}: the tick at {stamp} ns lacks {missing}")


def read_steps(path: str | Path, topic: str) -> Iterator[tuple[int, ServoStep]]:
    """(stamp [ns], step) of every avs_msgs/msg/ServoStep on ``topic``, in file order.

    ``topic`` is e.g. ``/reprocess/step``, the re-run's steps ``avs reprocess`` writes next to
    the recorded ``/avs/step``. LogError if the log has the topic with another type; a log
    without the topic yields nothing.
    """
    if _is_bag(path):
        yield from _bag_reader().read_bag_steps(Path(path), topic)
        return
    decode = cdr_decoder()
    with _RecordScan(_mcap_file(path)) as scan:
        for channel, schema_name, message in scan.messages():
            if channel.topic != topic:
                continue
            if schema_name != SERVO_STEP_TYPE:
                raise LogError(
                    f"{scan.path}: topic {topic} has type {schema_name!r},"
                    f" expected {SERVO_STEP_TYPE}"
                )
            decoded = decode(message.data, SERVO_STEP_TYPE)
            yield message.log_time, servo_step_from_message(decoded)


def read_metadata(path: str | Path) -> dict[str, str]:
    """The run's key/value metadata (the MCAP metadata record ``avs``; a ROS 2 bag's
    custom_data; a ROS 1 bag has only the scenario, from its /avs/scenario message)."""
    fmt = log_format(path)
    if fmt == "rosbag2":
        return _bag_reader().read_bag_custom_data(Path(path))
    if fmt == "rosbag1":
        return {SCENARIO_YAML_KEY: _bag_reader().read_bag_scenario_yaml(Path(path))}
    with _RecordScan(_mcap_file(path)) as scan:
        for record in scan.records(open_chunks=False):
            if isinstance(record, Metadata) and record.name == METADATA_NAME:
                return dict(record.metadata)
    raise LogError(f"{path} has no {METADATA_NAME!r} metadata record: not an avs log")


def read_scene_messages(path: str | Path) -> tuple[Serialized, ...]:
    """The log's scene messages: every /tf_static (a live log writes one at its first stamp and
    another at each camera bump, the new mount) and the first /robot_description, their bytes
    and log times exactly as the file holds them, in log-time order: what a sink given them as
    ``latched`` copies into a new log of the same serialization, each at its own stamp.

    MCAP: a finished log whose statistics count one /tf_static (no bump) is read only as far
    as its first stamp, where a live log writes them; one with more is read through its chunk
    index, opening only the chunks that hold these topics. One without a summary (a killed
    run) is scanned to its last complete chunk. A log without them gives (). LogError if one
    of the topics has another type.
    """
    if _is_bag(path):
        return _bag_reader().read_bag_scene_messages(Path(path))
    with _RecordScan(_mcap_file(path)) as scan:
        counts = _summary_topic_counts(scan) if scan.has_footer() else None
        found: list[tuple[str, str, Message]] | None
        if counts is not None and all(counts.get(topic, 0) <= 1 for topic in SCENE_TOPICS):
            found = _first_stamp_messages(scan, SCENE_TOPICS)
        else:
            found = _indexed_messages(scan, SCENE_TOPICS) if counts is not None else None
        if found is None:
            found = [(c.topic, name, m) for c, name, m in scan.messages() if c.topic in SCENE_TOPICS]
        return _scene_selection(scan.path, found)


def _first_stamp_messages(scan: _RecordScan, topics: frozenset[str]) -> list[tuple[str, str, Message]]:
    """(topic, type, message) of ``topics`` stamped at the file's first message's log time (the
    file is read no further), the first of each."""
    found: dict[str, tuple[str, str, Message]] = {}
    first_ns: int | None = None
    for channel, schema_name, message in scan.messages():
        first_ns = message.log_time if first_ns is None else first_ns
        if message.log_time > first_ns or len(found) == len(topics):
            break
        if channel.topic in topics and channel.topic not in found:
            found[channel.topic] = (channel.topic, schema_name, message)
    return list(found.values())


def _summary_topic_counts(scan: _RecordScan) -> dict[str, int] | None:
    """topic → message count from a finished file's Statistics and Channel records, found
    through its summary offsets (a few hundred bytes read, the chunk index left unparsed);
    None when the file has no summary offsets or no Statistics."""
    footer_at = scan.size - len(MAGIC) - _FOOTER_BODY_BYTES - _PREFIX.size
    _, summary_offset_start, _ = _FOOTER_BODY.unpack(_read_at(scan, footer_at + _PREFIX.size, _FOOTER_BODY_BYTES))
    if summary_offset_start == 0:
        return None
    groups = {
        record.group_opcode: record
        for record in _records_in(_read_at(scan, summary_offset_start, footer_at - summary_offset_start), scan.path)
        if isinstance(record, SummaryOffset)
    }
    if Opcode.STATISTICS not in groups or Opcode.CHANNEL not in groups:
        return None
    grouped = [
        record
        for opcode in (Opcode.STATISTICS, Opcode.CHANNEL)
        for record in _records_in(_read_at(scan, groups[opcode].group_start, groups[opcode].group_length), scan.path)
    ]
    statistics = next((r for r in grouped if isinstance(r, Statistics)), None)
    if statistics is None:
        return None
    counts: dict[str, int] = {}
    for channel in (r for r in grouped if isinstance(r, Channel)):
        counts[channel.topic] = counts.get(channel.topic, 0) + statistics.channel_message_counts.get(channel.id, 0)
    return counts


def _read_at(scan: _RecordScan, offset: int, length: int) -> bytes:
    if offset < 0 or length < 0 or offset + length > scan.size:
        raise LogError(f"{scan.path}: its footer points outside the file")
    scan.file.seek(offset)
    return scan.file.read(length)


def _records_in(data: bytes, path: Path) -> Iterator[object]:
    """The records framed in ``data`` (opcode, length, body): Statistics, Channel and
    SummaryOffset ones parsed, any other skipped (None)."""
    position = 0
    while position + _PREFIX.size <= len(data):
        opcode, length = _PREFIX.unpack_from(data, position)
        body = data[position + _PREFIX.size : position + _PREFIX.size + length]
        position += _PREFIX.size + length
        try:
            yield _parse(opcode, body, _SUMMARY_RECORDS) if opcode in _SUMMARY_RECORDS else None
        except (McapError, ValueError, struct.error, EOFError) as error:
            raise LogError(f"{path}: cannot parse a summary record (opcode {opcode:#x}): {error}") from error


def _indexed_messages(scan: _RecordScan, topics: frozenset[str]) -> list[tuple[str, str, Message]] | None:
    """(topic, type, message) of ``topics`` in log-time order, read through the summary's chunk
    index (only the chunks holding them are opened); None when the file has no chunk index."""
    scan.file.seek(0)
    try:
        reader = make_reader(scan.file)
        summary = reader.get_summary()
        if summary is None or not summary.chunk_indexes:
            return None
        return [
            (channel.topic, schema.name if schema is not None else "", message)
            for schema, channel, message in reader.iter_messages(topics=sorted(topics), log_time_order=True)
        ]
    except (McapError, ValueError, struct.error, zstandard.ZstdError, RuntimeError) as error:
        # lz4 raises RuntimeError on a damaged frame
        raise LogError(f"{scan.path}: cannot read its indexed chunks: {error}") from error


def _scene_selection(path: Path, found: list[tuple[str, str, Message]]) -> tuple[Serialized, ...]:
    """Every /tf_static and the first message of each other scene topic, type-checked."""
    selected: list[Serialized] = []
    seen: set[str] = set()
    for topic, schema_name, message in found:
        if schema_name != TOPICS[topic]:
            raise LogError(f"{path}: topic {topic} has type {schema_name!r}, expected {TOPICS[topic]}")
        if topic in seen and topic != TOPIC_TF_STATIC:
            continue
        seen.add(topic)
        selected.append(Serialized(topic, schema_name, bytes(message.data), message.log_time))
    selected.sort(key=lambda message: message.stamp_ns)  # stable: a scan gives file order
    return tuple(selected)


def read_scenario_yaml(path: str | Path) -> str:
    """The fully resolved scenario YAML the run was made from (its /avs/scenario message)."""
    if _is_bag(path):
        return _bag_reader().read_bag_scenario_yaml(Path(path))
    with _RecordScan(_mcap_file(path)) as scan:
        for channel, _, message in scan.messages():
            if channel.topic == TOPIC_SCENARIO:
                return str(deserialize(message.data, TOPICS[TOPIC_SCENARIO]).data)
    # A run killed before its first chunk reached the disk still has the metadata record.
    metadata = read_metadata(path)
    if SCENARIO_YAML_KEY in metadata:
        return metadata[SCENARIO_YAML_KEY]
    raise LogError(
        f"{path} holds no scenario (neither {TOPIC_SCENARIO} nor metadata {SCENARIO_YAML_KEY!r})"
    )


def summarize(path: str | Path, verify: bool = False) -> LogSummary:
    """Topics with message types and counts, first and last log time, and truncation.

    A finished log answers from its summary section (a bag: its metadata or index); a
    truncated one, or any log with ``verify``, is scanned: the counts are then what the
    storage holds (MCAP: every chunk checked, each damaged one a LogWarning and not counted;
    a bag whose metadata disagrees with its storage: a LogWarning per topic).
    """
    fmt = log_format(path)
    if fmt != "mcap":
        return _bag_summary(Path(path), fmt, verify)
    with _RecordScan(_mcap_file(path)) as scan:
        if scan.has_footer() and not verify:
            summary = _summary_section(scan)
            if summary is not None:
                return summary
        counts: dict[int, int] = {}
        start_ns: int | None = None
        end_ns: int | None = None
        for channel, _, message in scan.messages():
            counts[channel.id] = counts.get(channel.id, 0) + 1
            start_ns = message.log_time if start_ns is None else min(start_ns, message.log_time)
            end_ns = message.log_time if end_ns is None else max(end_ns, message.log_time)
        for damage in scan.damage:
            where = _log_times(damage)
            warnings.warn(
                f"{path}: {damage.describe(where)}; its messages are not counted",
                LogWarning,
                stacklevel=2,
            )
        return _log_summary(
            scan.channels, scan.schemas, counts, start_ns, end_ns, truncated=not scan.has_footer()
        )


def _bag_summary(path: Path, fmt: LogFormat, from_storage: bool = False) -> LogSummary:
    topics, start_ns, end_ns = _bag_reader().bag_topic_counts(path, from_storage)
    return LogSummary(
        topics=tuple(TopicSummary(topic, msgtype, count) for topic, msgtype, count in topics),
        message_count=sum(count for _, _, count in topics),
        start_ns=start_ns,
        end_ns=end_ns,
        truncated=is_truncated(path),
        format=fmt,
    )


def _summary_section(scan: _RecordScan) -> LogSummary | None:
    scan.file.seek(0)
    try:
        summary = make_reader(scan.file).get_summary()
    except (McapError, ValueError, struct.error) as error:
        raise LogError(f"{scan.path}: corrupt summary section: {error}") from error
    if summary is None or summary.statistics is None:
        return None
    stats = summary.statistics
    return _log_summary(
        summary.channels,
        summary.schemas,
        dict(stats.channel_message_counts),
        stats.message_start_time if stats.message_count else None,
        stats.message_end_time if stats.message_count else None,
        truncated=False,
    )


def _log_summary(
    channels: dict[int, Channel],
    schemas: dict[int, Schema],
    counts: dict[int, int],
    start_ns: int | None,
    end_ns: int | None,
    *,
    truncated: bool,
) -> LogSummary:
    topics = tuple(
        TopicSummary(
            topic=channel.topic,
            msgtype=schemas[channel.schema_id].name if channel.schema_id in schemas else "",
            message_count=counts.get(channel.id, 0),
        )
        for channel in sorted(channels.values(), key=lambda c: c.id)
    )
    return LogSummary(
        topics=topics,
        message_count=sum(counts.values()),
        start_ns=start_ns,
        end_ns=end_ns,
        truncated=truncated,
    )
