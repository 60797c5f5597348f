"""The ROS 1 bag sink: one ``.bag`` (format 2.0) with lz4 chunks that ROS 1's rosbag reads.

Same topics and stamps as the other sinks, but ROS 1 messages: the Noetic definitions (Header
has ``seq``, here the tick index), ROS 1 serialization and canonical md5sums, from
:func:`~avs_cli.logio.convert.ros1_typestore`. Written with rosbags' rosbag1 writer, with one
fix: rosbags compresses lz4 chunks with ``lz4.frame``'s defaults (linked blocks, the content
size stored, no content checksum), and ROS 1's ``roslz4`` decoder refuses all three, so
``rosbag play`` fails on such a bag. :func:`roslz4_compress` writes the frame roslz4 reads.

The scenario YAML goes out as the first ``/avs/scenario`` message (ROS 1 bags have no
metadata record). The bag's index is written when the sink closes: a killed run leaves a bag
that needs ``rosbag reindex``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import replace
from pathlib import Path
from types import TracebackType
from typing import Final

import lz4.frame
from rosbags.interfaces import Connection
from rosbags.rosbag1 import Writer

from avs_cli.core.records import ServoStep
from avs_cli.errors import LogError
from avs_cli.logio import msgs
from avs_cli.logio.bag_common import (
    SCENARIO_YAML_KEY,
    checked_metadata,
    replace_previous_log,
)
from avs_cli.logio.convert import (
    TOPIC_SCENARIO,
    TOPICS,
    Serialized,
    ros1_typestore,
    servo_step_message,
    tick_messages,
)
from avs_cli.logio.records import Tick

#: Uncompressed chunk size [bytes] (rosbags' threshold; rosbag's own default is 768 KiB).
CHUNK_SIZE_BYTES: Final = 1024 * 1024
#: Caller id recorded on every connection (rosbag info shows it).
CALLER_ID: Final = "/avs"


def roslz4_compress(data: bytes) -> bytes:
    """An lz4 frame as roslz4 writes and reads it: independent 4 MiB blocks, a content
    checksum, no stored content size."""
    return lz4.frame.compress(
        data,
        compression_level=0,
        block_size=lz4.frame.BLOCKSIZE_MAX4MB,
        block_linked=False,
        content_checksum=True,
        store_size=False,
    )


class Rosbag1Sink:
    """Writes ticks to a ROS 1 bag; a context manager (see :class:`LogSink`).

    The constructor only stores its arguments; ``__enter__`` creates the bag (replacing a
    previous file at ``path``), ``__exit__`` always finishes it (last chunk, index).
    """

    def __init__(self, path: str | Path, metadata: Mapping[str, str]) -> None:
        self._path = Path(path)
        self._metadata = dict(metadata)
        self._writer: Writer | None = None
        self._connections: dict[str, Connection] = {}
        self._scenario_written = False
        self._seq = 0

    def __enter__(self) -> Rosbag1Sink:
        if self._writer is not None:
            raise LogError(f"Rosbag1Sink for {self._path} is already open")
        checked_metadata("rosbag1", self._metadata)
        try:
            replace_previous_log(self._path)
            writer = Writer(self._path)
            writer.set_compression(Writer.CompressionFormat.LZ4)
            writer.compressor = roslz4_compress  # see the module docstring
            writer.chunk_threshold = CHUNK_SIZE_BYTES
            writer.open()
            for topic, msgtype in TOPICS.items():
                self._connect(writer, topic, msgtype)
        except OSError as error:
            raise LogError(f"cannot create log {self._path}: {error.strerror}") from error
        except Exception as error:  # rosbags raises its own WriterError
            raise LogError(f"cannot create log {self._path}: {error}") from error
        self._writer = writer
        return self

    def write(self, tick: Tick) -> None:
        """Append one tick: image, joint states, TF, servo step and truth, all at its stamp."""
        if self._writer is None:
            raise LogError(f"Rosbag1Sink.write called outside its with block ({self._path})")
        store = ros1_typestore()
        messages = [
            (topic, store.serialize_ros1(message, msgtype))
            for topic, msgtype, message in tick_messages(tick, store, seq=self._seq)
        ]
        if not self._scenario_written:
            self._write_scenario(self._writer, tick.stamp_ns)
        for topic, data in messages:
            self._add(self._writer, topic, tick.stamp_ns, data)
        self._seq += 1

    def write_step(self, topic: str, tick: Tick, step: ServoStep) -> None:
        """Append ``step`` as a ServoStep on the extra topic ``topic`` (see McapSink.write_step);
        its header's ``seq`` is that of the last tick written (the tick it belongs to)."""
        if self._writer is None:
            raise LogError(
                f"Rosbag1Sink.write_step called outside its with block ({self._path})"
            )
        store = ros1_typestore()
        message = servo_step_message(replace(tick, servo=step), store, seq=max(self._seq - 1, 0))
        data = store.serialize_ros1(message, msgs.SERVO_STEP_TYPE)
        if not self._scenario_written:
            self._write_scenario(self._writer, tick.stamp_ns)
        self._add(self._writer, topic, tick.stamp_ns, data, msgs.SERVO_STEP_TYPE)

    def write_recorded(self, messages: Iterable[Serialized]) -> None:
        """Append messages read from another ROS 1 bag, bytes unchanged (ROS 1 serialization,
        headers' ``seq`` included); ``/avs/scenario`` is skipped (this bag writes its own)."""
        if self._writer is None:
            raise LogError(
                f"Rosbag1Sink.write_recorded called outside its with block ({self._path})"
            )
        for message in messages:
            if message.topic == TOPIC_SCENARIO:
                continue
            if not self._scenario_written:
                self._write_scenario(self._writer, message.stamp_ns)
            self._add(self._writer, message.topic, message.stamp_ns, message.data, message.msgtype)
        self._seq += 1

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        writer, self._writer = self._writer, None
        if writer is None:
            return
        try:
            if not self._scenario_written:
                self._write_scenario(writer, 0)
            writer.close()
        except Exception as error:  # OSError, rosbags' WriterError, our LogError
            # Don't mask the error that ended the with block; report ours only if it's the first.
            if exc is None:
                raise LogError(f"cannot finish log {self._path}: {error}") from error

    def _write_scenario(self, writer: Writer, stamp_ns: int) -> None:
        self._scenario_written = True
        store = ros1_typestore()
        message = store.types[msgs.STRING_TYPE](data=self._metadata[SCENARIO_YAML_KEY])
        data = store.serialize_ros1(message, msgs.STRING_TYPE)
        self._add(writer, TOPIC_SCENARIO, stamp_ns, data)

    def _connect(self, writer: Writer, topic: str, msgtype: str) -> Connection:
        """The connection of ``topic``, added on first use."""
        if topic not in self._connections:
            if msgtype not in msgs.SCHEMAS:
                raise LogError(f"{self._path}: no message definition for {msgtype} ({topic})")
            self._connections[topic] = writer.add_connection(
                topic,
                msgtype,
                typestore=ros1_typestore(),
                callerid=CALLER_ID,
                latching=1 if msgtype == msgs.STRING_TYPE else None,
            )
        return self._connections[topic]

    def _add(
        self,
        writer: Writer,
        topic: str,
        stamp_ns: int,
        data: bytes | memoryview,
        msgtype: str | None = None,
    ) -> None:
        try:
            writer.write(self._connect(writer, topic, msgtype or TOPICS[topic]), stamp_ns, data)
        except OSError as error:
            raise LogError(f"cannot write log {self._path}: {error.strerror}") from error
