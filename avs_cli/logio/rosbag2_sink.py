"""The ROS 2 bag sink: a rosbag2 directory (``metadata.yaml`` + MCAP or sqlite3 storage).

Written with rosbags' rosbag2 writer, with the same topics, stamps and CDR messages as
:class:`~avs_cli.logio.mcap_sink.McapSink`, and the same embedded message definitions. Two
choices keep the bag playable by ``ros2 bag`` on Humble as well as Jazzy:

- metadata version 8: version 9 writes ``offered_qos_profiles`` as a YAML list, which
  Humble's parser (expecting a string) rejects;
- every topic carries an offered QoS profile (reliable, keep last; ``/avs/scenario`` also
  transient local, so a late subscriber still gets the scenario), so ``ros2 bag play`` can
  match it instead of guessing.

The run's metadata (scenario YAML, version, ...) goes into ``custom_data``; the scenario also
goes out as the first ``/avs/scenario`` message. MCAP storage is zstd-compressed (level 1)
per chunk (1 MiB); sqlite3 storage is uncompressed. ``metadata.yaml`` is written when the sink
closes: a killed run leaves the storage file without it (the MCAP storage one is still readable
by :func:`avs_cli.logio.reader.read_ticks`).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from pathlib import Path
from types import TracebackType
from typing import Final, Literal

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
    serialize_scenario,
    serialize_step,
    serialize_tick,
    typestore,
)
from avs_cli.logio.mcap_writer import DEFAULT_ZSTD_LEVEL
from avs_cli.logio.records import Tick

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


def offered_qos(topic: str) -> Qos:
    """The QoS profile a publisher of ``topic`` would offer (the scenario: latched)."""
    return Qos(
        history=QosHistory.KEEP_LAST,
        depth=QOS_DEPTH,
        reliability=QosReliability.RELIABLE,
        durability=(
            QosDurability.TRANSIENT_LOCAL if topic == TOPIC_SCENARIO else QosDurability.VOLATILE
        ),
        deadline=_DEFAULT_TIME,
        lifespan=_DEFAULT_TIME,
        liveliness=QosLiveliness.AUTOMATIC,
        liveliness_lease_duration=_DEFAULT_TIME,
        avoid_ros_namespace_conventions=False,
    )


class Rosbag2Sink:
    """Writes ticks to a ROS 2 bag directory; a context manager (see :class:`LogSink`).

    The constructor only stores its arguments; ``__enter__`` creates the bag (replacing a
    previous bag at ``path``), ``__exit__`` always finishes it (storage index, metadata.yaml).
    """

    def __init__(
        self, path: str | Path, metadata: Mapping[str, str], storage: Storage = "mcap"
    ) -> None:
        if storage not in STORAGE_PLUGINS:
            raise LogError(f"unknown rosbag2 storage {storage!r}; expected mcap or sqlite3")
        self._path = Path(path)
        self._metadata = dict(metadata)
        self._storage: Storage = storage
        self._writer: Writer | None = None
        self._connections: dict[str, Connection] = {}
        self._scenario_written = False

    def __enter__(self) -> Rosbag2Sink:
        if self._writer is not None:
            raise LogError(f"Rosbag2Sink for {self._path} is already open")
        metadata = checked_metadata("rosbag2", self._metadata)
        try:
            replace_previous_log(self._path)
            writer = Writer(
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
                # avs_cli.logio.mcap_writer).
                writer.storage.compressor = zstandard.ZstdCompressor(  # type: ignore[union-attr]
                    level=DEFAULT_ZSTD_LEVEL
                ).compress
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
            raise LogError(f"Rosbag2Sink.write called outside its with block ({self._path})")
        messages = serialize_tick(tick)
        if not self._scenario_written:
            self._write_scenario(self._writer, tick.stamp_ns)
        for message in messages:
            self._add(self._writer, message)

    def write_step(self, topic: str, tick: Tick, step: ServoStep) -> None:
        """Append ``step`` as a ServoStep on the extra topic ``topic`` (see McapSink.write_step)."""
        if self._writer is None:
            raise LogError(
                f"Rosbag2Sink.write_step called outside its with block ({self._path})"
            )
        message = serialize_step(topic, tick, step)
        if not self._scenario_written:
            self._write_scenario(self._writer, tick.stamp_ns)
        self._add(self._writer, message)

    def write_recorded(self, messages: Iterable[Serialized]) -> None:
        """Append CDR messages read from another log, bytes unchanged (see
        McapSink.write_recorded)."""
        if self._writer is None:
            raise LogError(
                f"Rosbag2Sink.write_recorded called outside its with block ({self._path})"
            )
        for message in messages:
            if message.topic == TOPIC_SCENARIO:
                continue
            if not self._scenario_written:
                self._write_scenario(self._writer, message.stamp_ns)
            self._add(self._writer, message)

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
        self._add(writer, serialize_scenario(self._metadata[SCENARIO_YAML_KEY], stamp_ns))

    def _connect(self, writer: Writer, topic: str, msgtype: str) -> Connection:
        """The connection of ``topic``, added on first use."""
        if topic not in self._connections:
            if msgtype not in msgs.SCHEMAS:
                raise LogError(f"{self._path}: no message definition for {msgtype} ({topic})")
            self._connections[topic] = writer.add_connection(
                topic,
                msgtype,
                msgdef=msgs.SCHEMAS[msgtype],
                rihs01=typestore().hash_rihs01(msgtype),
                offered_qos_profiles=[offered_qos(topic)],
            )
        return self._connections[topic]

    def _add(self, writer: Writer, message: Serialized) -> None:
        try:
            writer.write(
                self._connect(writer, message.topic, message.msgtype),
                message.stamp_ns,
                message.data,
            )
        except OSError as error:
            raise LogError(f"cannot write log {self._path}: {error.strerror}") from error
