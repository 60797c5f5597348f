"""The ROS 2 bag sink: a rosbag2 directory (``metadata.yaml`` + MCAP or sqlite3 storage).

Written with rosbags' rosbag2 writer, with the same topics, stamps and CDR messages as
:class:`~avs_cli.logio.mcap_sink.McapSink`, and the same embedded message definitions. Two
choices keep the bag playable by ``ros2 bag`` on Humble as well as Jazzy:

- metadata version 8: version 9 writes ``offered_qos_profiles`` as a YAML list, which
  Humble's parser (expecting a string) rejects;
- every topic carries an offered QoS profile (reliable, keep last; ``/avs/scenario``,
  ``/tf_static`` and ``/robot_description`` also transient local, so a late subscriber still
  gets them), so ``ros2 bag play`` can match it instead of guessing.

The run's metadata (scenario YAML, version, ...) goes into ``custom_data``; the scenario also
goes out as the first ``/avs/scenario`` message. MCAP storage is zstd-compressed (level 1)
per chunk (1 MiB); sqlite3 storage is uncompressed. ``metadata.yaml`` is written when the sink
closes: a killed run leaves the storage file without it (the MCAP storage one is still readable
by :func:`avs_cli.logio.reader.read_ticks`).
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import IO, Final, Literal

import zstandard
from rosbags.interfaces import (
    Connection,
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)
from rosbags.rosbag2 import Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode, StoragePlugin
from rosbags.rosbag2.storage_mcap import McapWriter

from avs_cli.errors import LogError
from avs_cli.logio import msgs
from avs_cli.logio.convert import (
    ONCE_TOPICS,
    Serialized,
    typestore,
)
from avs_cli.logio.mcap_sink import DEFAULT_ZSTD_LEVEL
from avs_cli.logio.records import Scene
from avs_cli.logio.sink import SinkBase

Storage = Literal["mcap", "sqlite3"]

#: rosbag2 metadata version written: the newest one Humble reads (see the module docstring).
METADATA_VERSION: Final = 8
STORAGE_PLUGINS: Final[dict[str, StoragePlugin]] = {
    "mcap": StoragePlugin.MCAP,
    "sqlite3": StoragePlugin.SQLITE3,
}
#: Publisher queue depth offered for every topic [messages].
QOS_DEPTH: Final = 10
_DEFAULT_TIME: Final = QosTime(sec=0, nsec=0)  # 0/0: the middleware's default (no deadline ...)


#: Chunk record: opcode u8, record length u64, message_start_time u64, message_end_time u64,
#: uncompressed_size u64, then uncompressed_crc u32 at this offset from the record's start.
_CHUNK_CRC_OFFSET: Final = 1 + 8 + 8 + 8 + 8


class _ChunkCrcStamper:
    """The compressor of rosbags' MCAP storage, which writes every chunk's uncompressed_crc as
    0 (no check for readers): it compresses at ``level`` and stamps each chunk's CRC in.

    The storage calls its compressor with a chunk's records right before it writes the chunk
    at its stream's current position, so the CRC of chunk n is written (in place) when chunk
    n + 1 is compressed, and the last one's by :meth:`stamp_last` once the file is closed. A
    killed run's last chunk keeps 0, which readers take as "not checked".
    """

    def __init__(self, storage: McapWriter, level: int) -> None:
        self._storage = storage
        self._compress = zstandard.ZstdCompressor(level=level).compress
        self._pending: tuple[int, int] | None = None

    def __call__(self, data: bytes) -> bytes:
        bio = self._storage.bio
        self._stamp(bio)
        self._pending = (bio.tell(), zlib.crc32(data))
        return self._compress(data)

    def _stamp(self, bio: IO[bytes]) -> None:
        if self._pending is None:
            return
        position, crc = self._pending
        self._pending = None
        end = bio.tell()
        bio.seek(position + _CHUNK_CRC_OFFSET)
        bio.write(struct.pack("<I", crc))
        bio.seek(end)

    def stamp_last(self) -> None:
        if self._pending is None:
            return
        with open(self._storage.path, "r+b") as bio:
            bio.seek(0, 2)
            self._stamp(bio)


class _Writer(Writer):
    """rosbags' rosbag2 writer; with a ``stamper`` (MCAP storage) the last chunk's CRC is
    stamped in once the storage is closed."""

    stamper: _ChunkCrcStamper | None = None

    def close(self) -> None:
        super().close()
        if self.stamper is not None:
            self.stamper.stamp_last()


def offered_qos(topic: str) -> Qos:
    """The QoS profile a publisher of ``topic`` would offer (the once-per-log topics
    /avs/scenario, /tf_static, /robot_description: transient local, i.e. latched)."""
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=QOS_DEPTH,
        reliability=QosReliability.RELIABLE,
        durability=(
            QosDurability.TRANSIENT_LOCAL if topic in ONCE_TOPICS else QosDurability.VOLATILE
        ),
        deadline=_DEFAULT_TIME,
        lifespan=_DEFAULT_TIME,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=_DEFAULT_TIME,
        avoid_ros_namespace_conventions=False,
    )


class Rosbag2Sink(SinkBase):
    """Writes ticks to a ROS 2 bag directory; a context manager (see :class:`LogSink`).

    The constructor only stores its arguments; ``__enter__`` creates the bag (replacing a
    previous bag at ``path``), ``__exit__`` always finishes it (storage index, metadata.yaml).
    """

    KIND = "rosbag2"

    def __init__(
        self,
        path: str | Path,
        metadata: Mapping[str, str],
        storage: Storage = "mcap",
        scene: Scene | None = None,
        latched: Sequence[Serialized] = (),
    ) -> None:
        if storage not in STORAGE_PLUGINS:
            raise LogError(f"unknown rosbag2 storage {storage!r}; expected mcap or sqlite3")
        super().__init__(path, metadata, scene=scene, latched=latched)
        self._storage: Storage = storage

    def _open_writer(self, metadata: dict[str, str]) -> Writer:
        writer = _Writer(
            self._path,
            version=METADATA_VERSION,
            storage_plugin=STORAGE_PLUGINS[self._storage],
        )
        if self._storage == "mcap":
            writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
        for key, value in metadata.items():
            writer.set_custom_data(key, value)
        writer.open()
        if self._storage == "mcap":
            # rosbags' MCAP storage compresses each chunk at zstd's default level 3 through
            # this public attribute; level 1 keeps a tick under its write budget (see
            # avs_cli.logio.mcap_sink).
            storage = writer.storage
            assert isinstance(storage, McapWriter), "the MCAP storage plugin was asked for"
            writer.stamper = storage.compressor = _ChunkCrcStamper(storage, DEFAULT_ZSTD_LEVEL)
        return writer

    def _new_connection(self, writer: Writer, topic: str, msgtype: str) -> Connection:
        return writer.add_connection(
            topic,
            msgtype,
            msgdef=msgs.SCHEMAS[msgtype],
            rihs01=typestore().hash_rihs01(msgtype),
            offered_qos_profiles=[offered_qos(topic)],
        )
