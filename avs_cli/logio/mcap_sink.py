"""The MCAP log sink: one ROS 2 (CDR) MCAP file per run, readable by Foxglove and ROS tools.

Written with ``mcap.writer.Writer``. Layout: header (profile ``ros2``), the metadata record
``avs`` (uncompressed, right after the header, so even a file killed in its first second
carries it), then chunks (zstd level 1 by default) holding the schemas, channels, the
once-per-log messages and every tick's messages, then the summary and footer. Topics and
types: see :mod:`avs_cli.logio.convert`. Besides whole ticks a sink takes extra ServoStep
topics (:meth:`SinkBase.write_step`) and messages copied byte for byte from another log
(:meth:`SinkBase.write_recorded`).

Crash safety: the file is written unbuffered, and the library writes a chunk only when it is
complete, so a process killed at any moment leaves every complete chunk on disk: readable up
to the last one (``avs inspect`` says "truncated"; ``avs recover`` or ``mcap recover`` write a
finished copy).
"""

from __future__ import annotations

import types
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Final, Literal, cast

import lz4.frame  # noqa: F401 - mcap's writer needs it for compression="lz4"
import mcap.writer
import zstandard
from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, Writer

from avs_cli import __version__
from avs_cli.errors import LogError
from avs_cli.logio import msgs
from avs_cli.logio.bag_common import METADATA_NAME
from avs_cli.logio.convert import Serialized, typestore
from avs_cli.logio.records import Scene
from avs_cli.logio.safe_io import new_file, output_error
from avs_cli.logio.sink import _KEPT, SinkBase

Compression = Literal["zstd", "lz4", "none"]

#: Uncompressed chunk size [bytes]. A chunk reaches the disk only when complete, so this is
#: what a killed run can lose: 1 MiB is ~4 ticks of 512x512 mono8, well under a second at 30 Hz.
CHUNK_SIZE_BYTES: Final = 1024 * 1024
#: zstd level of the chunks. On render-like 512x512 images with grey-level noise level 1
#: compresses a 1 MiB chunk in ~1 ms, zstd's default level 3 in ~4 ms (~1 ms per tick) for
#: ~10 % fewer bytes.
DEFAULT_ZSTD_LEVEL: Final = 1
COMPRESSIONS: Final[dict[str, CompressionType]] = {
    "zstd": CompressionType.ZSTD,
    "lz4": CompressionType.LZ4,
    "none": CompressionType.NONE,
}
#: The header's library field.
LIBRARY: Final = f"avs {__version__} (mcap-python {mcap.writer.__version__})"


class _Zstd(types.ModuleType):
    """What ``mcap.writer`` calls ``zstandard``: a module whose ``compress(data)`` is at our level.

    The library compresses each chunk with ``zstandard.compress`` (zstd's default level 3)
    and has no option for the level; it looks the module up at call time, so this module,
    put in its place, is the library's compressor at level 1.
    """

    def __init__(self, level: int) -> None:
        super().__init__("zstandard", f"zstandard's compress at level {level}")
        self.compress = zstandard.ZstdCompressor(level=level).compress


mcap.writer.zstandard = _Zstd(DEFAULT_ZSTD_LEVEL)


class _FlushedFile:
    """The file as the library writes to it: each write is flushed to the OS at once, so no
    Python buffer holds the end of a finished chunk when the process is killed. The library
    writes a few times per chunk only, so this costs nothing measurable."""

    def __init__(self, path: Path) -> None:
        self._stream: IO[bytes] = new_file(path)  # closed by close()
        self._offset = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        written = self._stream.write(data)
        self._stream.flush()
        self._offset += len(data)
        return written

    def tell(self) -> int:
        return self._offset

    def flush(self) -> None:
        self._stream.flush()

    def close(self) -> None:
        self._stream.close()


class _McapFile:
    """A ``mcap.writer.Writer`` over the file it owns: header and metadata on open (on disk at
    once, so a run killed in its first second still carries its scenario); ``close`` finishes."""

    def __init__(
        self, path: Path, metadata: Mapping[str, str], chunk_size: int, compression: Compression
    ) -> None:
        self.stream = _FlushedFile(path)
        try:
            # the library uses only write, tell and flush of its output, which _FlushedFile has
            output = cast(IO[bytes], self.stream)
            self.mcap = Writer(output, chunk_size=chunk_size, compression=COMPRESSIONS[compression])
            self.mcap.start(profile=Profile.ROS2, library=LIBRARY)
            self.mcap.add_metadata(METADATA_NAME, dict(metadata))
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
    sequence number is the tick's index. ``scene``, ``latched``: see :class:`SinkBase`.
    ``chunk_size_bytes`` (uncompressed) and ``compression`` (``zstd`` at level 1, ``lz4`` or
    ``none``) are the library's options.
    """

    KIND = "MCAP"

    def __init__(
        self,
        path: str | Path,
        metadata: Mapping[str, str],
        *,
        chunk_size_bytes: int = CHUNK_SIZE_BYTES,
        compression: Compression = "zstd",
        scene: Scene | None = None,
        latched: Sequence[Serialized] = (),
    ) -> None:
        if compression not in COMPRESSIONS:
            raise LogError(f"unknown MCAP compression {compression!r}; expected one of {', '.join(COMPRESSIONS)}")
        if chunk_size_bytes <= 0:
            raise LogError(f"MCAP chunk size must be positive, got {chunk_size_bytes} bytes")
        super().__init__(path, metadata, scene=scene, latched=latched)
        self._chunk_size = chunk_size_bytes
        self._compression: Compression = compression
        self._schema_ids: dict[str, int] = {}

    def _open_writer(self, metadata: dict[str, str]) -> _McapFile:
        typestore()  # build the CDR code now, not in the first tick's time budget
        self._schema_ids = {}
        return _McapFile(self._path, metadata, self._chunk_size, self._compression)

    def _new_connection(self, writer: _McapFile, topic: str, msgtype: str) -> int:
        """A channel id for ``topic``, registering its schema on first use."""
        if msgtype not in self._schema_ids:
            self._schema_ids[msgtype] = writer.mcap.register_schema(
                msgtype, SchemaEncoding.ROS2, msgs.SCHEMAS[msgtype].encode()
            )
        return writer.mcap.register_channel(topic, MessageEncoding.CDR, self._schema_ids[msgtype])

    def _put(self, writer: _McapFile, message: Serialized) -> None:
        try:
            writer.mcap.add_message(
                channel_id=self._connect(writer, message.topic, message.msgtype),
                log_time=message.stamp_ns,
                publish_time=message.stamp_ns,
                # typed bytes, written with BytesIO.write: a recorded message's memoryview will do
                data=cast(bytes, message.data),
                sequence=self._seq,
            )
        except OSError as error:
            raise output_error(self._path, error, kept=_KEPT) from error
