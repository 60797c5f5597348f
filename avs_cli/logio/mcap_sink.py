"""The MCAP log sink: one ROS 2 (CDR) MCAP file per run, readable by Foxglove and ROS tools.

Layout: header (profile ``ros2``), the metadata record ``avs`` (uncompressed, right after the
header, so even a file killed in its first second carries it), then zstd chunks (level 1,
:mod:`.mcap_writer`) holding the schemas, channels, ``/avs/scenario`` and every tick's
messages, then the summary and footer. Topics and types: see :mod:`avs_cli.logio.convert`.
Besides whole ticks a sink takes extra ServoStep topics (:meth:`McapSink.write_step`) and
messages copied byte for byte from another log (:meth:`McapSink.write_recorded`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from types import TracebackType
from typing import IO, Final

from mcap.well_known import MessageEncoding, Profile, SchemaEncoding

from avs_cli.core.records import ServoStep
from avs_cli.errors import LogError
from avs_cli.logio import msgs
from avs_cli.logio.bag_common import SCENARIO_YAML_KEY, checked_metadata
from avs_cli.logio.convert import (
    TOPIC_SCENARIO,
    TOPICS,
    Serialized,
    serialize_scenario,
    serialize_step,
    serialize_tick,
    typestore,
)
from avs_cli.logio.mcap_writer import ChunkedMcapWriter
from avs_cli.logio.records import Tick

#: Name of the MCAP metadata record with the run's key/value metadata.
METADATA_NAME: Final = "avs"
#: Uncompressed chunk size [bytes]. A chunk reaches the disk only when complete, so this is
#: what a killed run can lose: 1 MiB is ~4 ticks of 512x512 mono8, well under a second at 30 Hz.
CHUNK_SIZE_BYTES: Final = 1024 * 1024


class McapSink:
    """Writes ticks to an MCAP file; a context manager.

    The constructor only stores its arguments. ``__enter__`` creates the file and writes the
    header and the metadata; ``__exit__`` always finishes the file (summary, footer), also when
    the ``with`` block raised, so a failed run leaves a complete log up to where it stopped.

    ``metadata`` (str → str) must hold ``"scenario_yaml"``; it is written as the metadata
    record ``"avs"`` and its YAML as the first message on ``/avs/scenario``, stamped with the
    first tick's stamp (the run's start in simulated time; 0 if no tick is ever written).
    Every message's log time = publish time = header stamp = ``tick.stamp_ns``.
    """

    def __init__(self, path: str | Path, metadata: Mapping[str, str]) -> None:
        self._path = Path(path)
        self._metadata = dict(metadata)
        self._stream: IO[bytes] | None = None
        self._writer: ChunkedMcapWriter | None = None
        self._channel_ids: dict[str, int] = {}
        self._schema_ids: dict[str, int] = {}
        self._scenario_written = False
        self._sequence = 0

    def __enter__(self) -> McapSink:
        if self._writer is not None:
            raise LogError(f"McapSink for {self._path} is already open")
        checked_metadata("MCAP", self._metadata)
        typestore()  # build the CDR code now, not in the first tick's time budget
        try:
            self._stream = open(self._path, "wb")  # noqa: SIM115 - closed in __exit__
        except OSError as error:
            raise LogError(f"cannot create log {self._path}: {error.strerror}") from error
        try:
            writer = ChunkedMcapWriter(self._stream, chunk_size=CHUNK_SIZE_BYTES)
            writer.start(profile=Profile.ROS2)
            writer.add_metadata(METADATA_NAME, self._metadata)
            self._writer = writer
            for topic, msgtype in TOPICS.items():
                self._channel(topic, msgtype)
            self._stream.flush()
        except OSError as error:
            self._stream.close()
            self._stream = None
            self._writer = None
            raise LogError(f"cannot write log {self._path}: {error.strerror}") from error
        return self

    def write(self, tick: Tick) -> None:
        """Append one tick: image, joint states, TF, servo step and truth, all at its stamp."""
        self._check_open("write")
        messages = serialize_tick(tick)
        if not self._scenario_written:
            self._write_scenario(tick.stamp_ns)
        for message in messages:
            self._add(message)
        self._sequence += 1

    def write_step(self, topic: str, tick: Tick, step: ServoStep) -> None:
        """Append ``step`` as a ServoStep on the extra topic ``topic`` (e.g. ``/reprocess/step``),
        stamped ``tick.stamp_ns``, with the tick's joint names and units."""
        self._check_open("write_step")
        message = serialize_step(topic, tick, step)
        if not self._scenario_written:
            self._write_scenario(tick.stamp_ns)
        self._add(message)

    def write_recorded(self, messages: Iterable[Serialized]) -> None:
        """Append messages read from another log, their bytes copied as they are (no re-encoding).

        They must be CDR (read from an MCAP log or a ROS 2 bag); ``/avs/scenario`` messages
        are skipped (this log has its own, from its metadata).
        """
        self._check_open("write_recorded")
        for message in messages:
            if message.topic == TOPIC_SCENARIO:
                continue
            if not self._scenario_written:
                self._write_scenario(message.stamp_ns)
            self._add(message)
        self._sequence += 1

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if self._writer is None or self._stream is None:
            return
        try:
            if not self._scenario_written:
                self._write_scenario(0)
            self._writer.finish()
        except (OSError, LogError) as error:
            # Don't mask the error that ended the with block; report ours only if it's the first.
            if exc is None:
                raise LogError(f"cannot finish log {self._path}: {error}") from error
        finally:
            self._stream.close()
            self._writer = self._stream = None

    def _write_scenario(self, stamp_ns: int) -> None:
        self._scenario_written = True
        self._add(serialize_scenario(self._metadata[SCENARIO_YAML_KEY], stamp_ns))

    def _check_open(self, method: str) -> None:
        if self._writer is None or self._stream is None:
            raise LogError(f"McapSink.{method} called outside the sink's with block ({self._path})")

    def _channel(self, topic: str, msgtype: str) -> int:
        """The channel id of ``topic``, registering it (and its schema) on first use."""
        assert self._writer is not None
        if topic not in self._channel_ids:
            if msgtype not in msgs.SCHEMAS:
                raise LogError(f"{self._path}: no message definition for {msgtype} ({topic})")
            if msgtype not in self._schema_ids:
                self._schema_ids[msgtype] = self._writer.register_schema(
                    msgtype, SchemaEncoding.ROS2, msgs.SCHEMAS[msgtype].encode()
                )
            self._channel_ids[topic] = self._writer.register_channel(
                topic, MessageEncoding.CDR, self._schema_ids[msgtype]
            )
        return self._channel_ids[topic]

    def _add(self, message: Serialized) -> None:
        assert self._writer is not None
        try:
            self._writer.add_message(
                channel_id=self._channel(message.topic, message.msgtype),
                log_time=message.stamp_ns,
                publish_time=message.stamp_ns,
                data=message.data,
                sequence=self._sequence,
            )
        except OSError as error:
            raise LogError(f"cannot write log {self._path}: {error.strerror}") from error
