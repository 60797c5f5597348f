"""The MCAP log sink: one ROS 2 (CDR) MCAP file per run, readable by Foxglove and ROS tools.

Layout: header (profile ``ros2``), the metadata record ``avs`` (uncompressed, right after the
header, so even a file killed in its first second carries it), then zstd chunks (level 1,
:mod:`.mcap_writer`) holding the schemas, channels, ``/avs/scenario`` and every tick's
messages, then the summary and footer. Topics and types: see :mod:`avs_cli.logio.convert`.
Besides whole ticks a sink takes extra ServoStep topics (:meth:`McapSink.write_step`) and
messages copied byte for byte from another log (:meth:`McapSink.write_recorded`).
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import IO, Final

from mcap.well_known import MessageEncoding, Profile, SchemaEncoding

from avs_cli.errors import LogError
from avs_cli.logio import msgs
from avs_cli.logio.convert import (
    Serialized,
    typestore,
)
from avs_cli.logio.mcap_writer import ChunkedMcapWriter
from avs_cli.logio.safe_io import new_file, output_error
from avs_cli.logio.sink import _KEPT, SinkBase

#: Name of the MCAP metadata record with the run's key/value metadata.
METADATA_NAME: Final = "avs"
#: Uncompressed chunk size [bytes]. A chunk reaches the disk only when complete, so this is
#: what a killed run can lose: 1 MiB is ~4 ticks of 512x512 mono8, well under a second at 30 Hz.
CHUNK_SIZE_BYTES: Final = 1024 * 1024


class _McapFile:
    """A :class:`ChunkedMcapWriter` over the file it owns: header and metadata on open (flushed,
    so a run killed in its first second still carries its scenario), ``close`` finishes it."""

    def __init__(self, path: Path, metadata: Mapping[str, str]) -> None:
        self.stream: IO[bytes] = new_file(path)  # closed by close()
        try:
            self.mcap = ChunkedMcapWriter(self.stream, chunk_size=CHUNK_SIZE_BYTES)
            self.mcap.start(profile=Profile.ROS2)
            self.mcap.add_metadata(METADATA_NAME, dict(metadata))
            self.stream.flush()
        except BaseException:
            self.stream.close()
            raise

    def close(self) -> None:
        try:
            self.mcap.finish()
        finally:
            self.stream.close()


class McapSink(SinkBase):
    """Writes ticks to an MCAP file; a context manager (see :class:`SinkBase`).

    ``metadata`` (str → str) must hold ``"scenario_yaml"``; it is written as the metadata
    record ``"avs"`` and its YAML as the first message on ``/avs/scenario``, stamped with the
    first tick's stamp (the run's start in simulated time; 0 if no tick is ever written).
    Every message's log time = publish time = header stamp = ``tick.stamp_ns``; its MCAP
    sequence number is the tick's index.
    """

    KIND = "MCAP"

    def __init__(self, path: str | Path, metadata: Mapping[str, str]) -> None:
        super().__init__(path, metadata)
        self._schema_ids: dict[str, int] = {}

    def _open_writer(self, metadata: dict[str, str]) -> _McapFile:
        typestore()  # build the CDR code now, not in the first tick's time budget
        self._schema_ids = {}
        return _McapFile(self._path, metadata)

    def _new_connection(self, writer: _McapFile, topic: str, msgtype: str) -> int:
        """A channel id for ``topic``, registering its schema on first use."""
        if msgtype not in self._schema_ids:
            self._schema_ids[msgtype] = writer.mcap.register_schema(
                msgtype, SchemaEncoding.ROS2, msgs.SCHEMAS[msgtype].encode()
            )
        return writer.mcap.register_channel(topic, MessageEncoding.CDR, self._schema_ids[msgtype])

    def _add(self, writer: _McapFile, message: Serialized) -> None:
        try:
            writer.mcap.add_message(
                channel_id=self._connect(writer, message.topic, message.msgtype),
                log_time=message.stamp_ns,
                publish_time=message.stamp_ns,
                data=message.data,
                sequence=self._seq,
            )
        except OSError as error:
            raise output_error(self._path, error, kept=_KEPT) from error
