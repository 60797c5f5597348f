"""A streaming MCAP writer with zstd at a chosen level: the records ``mcap.writer.Writer`` writes.

Why not ``mcap.writer.Writer``: it compresses every chunk with zstd's default level 3, which
on render-like 512x512 images (grey-level noise) costs ~6-10 ms per 1 MiB chunk, i.e. 1.5-2.5
ms per tick, over the 2 ms per tick budget on its own; level 1 costs ~1 ms per chunk for ~12 %
more bytes. It also copies every message several times (BytesIO, ``getvalue``).

This writer emits the same record sequence (header; metadata; chunks, each followed by its
message indexes; data end; summary with schemas, channels, statistics, chunk and metadata
indexes; summary offsets; footer with the summary CRC), record bodies encoded by ``mcap``'s
own record classes except the two written per message or chunk, whose layout is spelt out
below (MCAP spec, "Message" and "Chunk"). A chunk reaches the stream only when complete, and
the stream is flushed right after it, so a killed process loses at most the open chunk.
"""

from __future__ import annotations

import struct
import zlib
from collections import defaultdict
from collections.abc import Mapping
from typing import IO, Final

import zstandard
from mcap.data_stream import RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)

MAGIC: Final = b"\x89MCAP0\r\n"
#: The header's library field (mcap writes "mcap-python/<version>").
LIBRARY: Final = "avs_cli.logio.mcap_writer"
#: zstd level of the chunks: 1 is ~10x faster than the default 3 on noisy images (see above).
DEFAULT_ZSTD_LEVEL: Final = 1
#: Message record: opcode, record length, then channel_id u16, sequence u32, log_time u64,
#: publish_time u64, then the data to the record's end.
_MESSAGE_PREFIX: Final = struct.Struct("<BQHIQQ")
_MESSAGE_FIXED_BYTES: Final = 2 + 4 + 8 + 8
#: Chunk record up to its compression string: opcode, record length, message_start_time u64,
#: message_end_time u64, uncompressed_size u64, uncompressed_crc u32, compression length u32.
_CHUNK_PREFIX: Final = struct.Struct("<BQQQQII")
_RECORDS_LENGTH: Final = struct.Struct("<Q")
_COMPRESSION: Final = b"zstd"
_FOOTER_PREFIX: Final = struct.Struct("<BQQQ")
_FOOTER_BODY_BYTES: Final = 8 + 8 + 4


class ChunkedMcapWriter:
    """Writes an MCAP file to ``stream`` chunk by chunk; ``start`` first, ``finish`` last.

    Schemas and channels go into the chunk being filled (and again into the summary), so every
    chunk that follows them is readable on its own. Times are nanoseconds, as the caller's
    epoch defines them (avs: simulated time).
    """

    def __init__(
        self, stream: IO[bytes], chunk_size: int, zstd_level: int = DEFAULT_ZSTD_LEVEL
    ) -> None:
        self._stream = stream
        self._chunk_size = chunk_size
        self._compressor = zstandard.ZstdCompressor(level=zstd_level)
        # The open chunk's records: self._chunk[: self._chunk_used]. One buffer, allocated once
        # and reused, because growing a bytearray message by message reallocates (and copies)
        # it several times per chunk: ~30 us per message in a long run's fragmented heap.
        self._chunk = bytearray(2 * chunk_size)
        self._chunk_used = 0
        self._chunk_indexes: dict[int, list[tuple[int, int]]] = defaultdict(list)
        self._chunk_start_ns = 0
        self._chunk_end_ns = 0
        self._chunk_messages = 0
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._chunk_index_records: list[ChunkIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._counts: dict[int, int] = defaultdict(int)
        self._message_count = 0
        self._start_ns = 0
        self._end_ns = 0
        self._chunk_count = 0
        self._metadata_count = 0

    def start(self, profile: str) -> None:
        """Write the magic and the header record."""
        self._stream.write(MAGIC)
        self._write_records(Header(profile=profile, library=LIBRARY))

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a metadata record outside any chunk (and index it in the summary)."""
        self._finish_chunk()
        builder = RecordBuilder()
        Metadata(name=name, metadata=dict(data)).write(builder)
        record = builder.end()
        self._metadata_indexes.append(
            MetadataIndex(offset=self._stream.tell(), length=len(record), name=name)
        )
        self._stream.write(record)
        self._metadata_count += 1

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas[schema.id] = schema
        self._append(_encoded(schema))
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int) -> int:
        channel = Channel(
            id=len(self._channels) + 1,
            topic=topic,
            message_encoding=message_encoding,
            schema_id=schema_id,
            metadata={},
        )
        self._channels[channel.id] = channel
        self._append(_encoded(channel))
        return channel.id

    def add_message(
        self,
        channel_id: int,
        log_time: int,
        publish_time: int,
        data: bytes | bytearray | memoryview,
        sequence: int = 0,
    ) -> None:
        """Append a message to the open chunk; write the chunk out once it exceeds chunk_size."""
        if self._chunk_messages == 0:
            self._chunk_start_ns = self._chunk_end_ns = log_time
        else:
            self._chunk_start_ns = min(self._chunk_start_ns, log_time)
            self._chunk_end_ns = max(self._chunk_end_ns, log_time)
        if self._message_count == 0:
            self._start_ns = self._end_ns = log_time
        else:
            self._start_ns = min(self._start_ns, log_time)
            self._end_ns = max(self._end_ns, log_time)
        self._chunk_indexes[channel_id].append((log_time, self._chunk_used))
        self._append(
            _MESSAGE_PREFIX.pack(
                Opcode.MESSAGE,
                _MESSAGE_FIXED_BYTES + len(data),
                channel_id,
                sequence,
                log_time,
                publish_time,
            )
        )
        self._append(data)
        self._chunk_messages += 1
        self._message_count += 1
        self._counts[channel_id] += 1
        if self._chunk_used > self._chunk_size:
            self._finish_chunk()

    def finish(self) -> None:
        """Write the open chunk, the data end, the summary and the footer (not closing)."""
        self._finish_chunk()
        self._write_records(DataEnd(data_section_crc=0))
        summary_start = self._stream.tell()
        builder = RecordBuilder()
        offsets: list[SummaryOffset] = []

        def group(opcode: Opcode, records: list) -> None:
            start = builder.count
            for record in records:
                record.write(builder)
            offsets.append(SummaryOffset(opcode, summary_start + start, builder.count - start))

        group(Opcode.SCHEMA, list(self._schemas.values()))
        group(Opcode.CHANNEL, list(self._channels.values()))
        group(
            Opcode.STATISTICS,
            [
                Statistics(
                    attachment_count=0,
                    channel_count=len(self._channels),
                    channel_message_counts=dict(self._counts),
                    chunk_count=self._chunk_count,
                    message_count=self._message_count,
                    message_end_time=self._end_ns,
                    message_start_time=self._start_ns,
                    metadata_count=self._metadata_count,
                    schema_count=len(self._schemas),
                )
            ],
        )
        group(Opcode.CHUNK_INDEX, self._chunk_index_records)
        group(Opcode.METADATA_INDEX, self._metadata_indexes)
        summary_offset_start = summary_start + builder.count
        for offset in offsets:
            offset.write(builder)
        summary = builder.end()
        summary_crc = zlib.crc32(
            _FOOTER_PREFIX.pack(
                Opcode.FOOTER, _FOOTER_BODY_BYTES, summary_start, summary_offset_start
            ),
            zlib.crc32(summary),
        )
        self._stream.write(summary)
        self._write_records(
            Footer(
                summary_start=summary_start,
                summary_offset_start=summary_offset_start,
                summary_crc=summary_crc,
            )
        )
        self._stream.write(MAGIC)
        self._stream.flush()

    def _append(self, data: bytes | bytearray | memoryview) -> None:
        """Copy ``data`` to the end of the open chunk (so the caller may reuse its buffer)."""
        end = self._chunk_used + len(data)
        if end > len(self._chunk):  # a message larger than the headroom: grow, rarely
            self._chunk.extend(bytes(end - len(self._chunk)))
        self._chunk[self._chunk_used : end] = data
        self._chunk_used = end

    def _finish_chunk(self) -> None:
        if not self._chunk_used:
            return
        records = memoryview(self._chunk)[: self._chunk_used]
        compressed = self._compressor.compress(records)
        chunk_start = self._stream.tell()
        chunk_length = (
            _CHUNK_PREFIX.size + len(_COMPRESSION) + _RECORDS_LENGTH.size + len(compressed)
        )
        self._stream.write(
            _CHUNK_PREFIX.pack(
                Opcode.CHUNK,
                chunk_length - 1 - 8,
                self._chunk_start_ns,
                self._chunk_end_ns,
                len(records),
                zlib.crc32(records),
                len(_COMPRESSION),
            )
        )
        self._stream.write(_COMPRESSION)
        self._stream.write(_RECORDS_LENGTH.pack(len(compressed)))
        self._stream.write(compressed)
        index_start = self._stream.tell()
        builder = RecordBuilder()
        index_offsets: dict[int, int] = {}
        for channel_id, entries in self._chunk_indexes.items():
            index_offsets[channel_id] = index_start + builder.count
            MessageIndex(channel_id=channel_id, records=entries).write(builder)
        indexes = builder.end()
        self._stream.write(indexes)
        self._chunk_index_records.append(
            ChunkIndex(
                message_start_time=self._chunk_start_ns,
                message_end_time=self._chunk_end_ns,
                chunk_start_offset=chunk_start,
                chunk_length=chunk_length,
                message_index_offsets=index_offsets,
                message_index_length=len(indexes),
                compression=_COMPRESSION.decode(),
                compressed_size=len(compressed),
                uncompressed_size=len(records),
            )
        )
        self._chunk_count += 1
        # The chunk is complete on the stream: hand it to the OS, so a SIGKILL cannot take it.
        self._stream.flush()
        records.release()
        self._chunk_used = 0
        self._chunk_indexes = defaultdict(list)
        self._chunk_messages = 0

    def _write_records(self, *records: object) -> None:
        builder = RecordBuilder()
        for record in records:
            record.write(builder)  # type: ignore[attr-defined]
        self._stream.write(builder.end())


def _encoded(record: object) -> bytes:
    builder = RecordBuilder()
    record.write(builder)  # type: ignore[attr-defined]
    return builder.end()
