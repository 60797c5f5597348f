"""The ROS 1 bag sink: one ``.bag`` (format 2.0) with lz4 chunks that ROS 1's rosbag reads.

Same topics and stamps as the other sinks, but ROS 1 messages: the Noetic definitions (Header
has ``seq``, here the tick index), ROS 1 serialization and canonical md5sums, from
:func:`~avs_cli.logio.convert.ros1_typestore` (a tick's messages serialised by
:mod:`~avs_cli.logio.wire`, the same bytes as the type store's). Written with rosbags' rosbag1 writer, with one
fix: rosbags compresses lz4 chunks with ``lz4.frame``'s defaults (linked blocks, the content
size stored, no content checksum), and ROS 1's ``roslz4`` decoder refuses all three, so
``rosbag play`` fails on such a bag. :func:`roslz4_compress` writes the frame roslz4 reads.

The scenario YAML goes out as the first ``/avs/scenario`` message (ROS 1 bags have no
metadata record); it, ``/tf_static`` and ``/robot_description`` are latched (``latching=1``
in their connection headers), as ROS 1 publishers of them are. The bag's index is written
when the sink closes: a killed run leaves a bag that needs ``rosbag reindex``.
"""

from __future__ import annotations

from typing import Final

import lz4.frame
from rosbags.interfaces import Connection
from rosbags.rosbag1 import Writer

from avs_cli.core.records import ServoStep
from avs_cli.logio import msgs, wire
from avs_cli.logio.bag_common import SCENARIO_YAML_KEY
from avs_cli.logio.convert import (
    ONCE_TOPICS,
    TOPIC_SCENARIO,
    Serialized,
    ros1_typestore,
    scene_messages,
    serialize_step,
    serialize_tick,
)
from avs_cli.logio.records import Tick
from avs_cli.logio.sink import SinkBase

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


class Rosbag1Sink(SinkBase):
    """Writes ticks to a ROS 1 bag; a context manager (see :class:`LogSink`).

    The constructor only stores its arguments; ``__enter__`` creates the bag (replacing a
    previous file at ``path``), ``__exit__`` always finishes it (last chunk, index).
    """

    KIND = "rosbag1"

    def _open_writer(self, metadata: dict[str, str]) -> Writer:
        writer = Writer(self._path)
        writer.set_compression(Writer.CompressionFormat.LZ4)
        writer.compressor = roslz4_compress  # see the module docstring
        writer.chunk_threshold = CHUNK_SIZE_BYTES
        writer.open()
        return writer

    def _tick_messages(self, tick: Tick) -> list[Serialized]:
        return serialize_tick(tick, self._scene, wire.ROS1, seq=self._seq)

    def _serialize_scene(self, stamp_ns: int) -> list[Serialized]:
        if self._scene is None:
            return []
        store = ros1_typestore()
        return [
            Serialized(topic, msgtype, store.serialize_ros1(message, msgtype), stamp_ns)
            for topic, msgtype, message in scene_messages(self._scene, store, stamp_ns, seq=0)
        ]

    def _step_message(self, topic: str, tick: Tick, step: ServoStep) -> Serialized:
        """The header's ``seq`` is that of the last tick written (the tick the step belongs to)."""
        return serialize_step(topic, tick, step, wire.ROS1, seq=max(self._seq - 1, 0))

    def _scenario_message(self, stamp_ns: int) -> Serialized:
        store = ros1_typestore()
        message = store.types[msgs.STRING_TYPE](data=self._metadata[SCENARIO_YAML_KEY])
        return Serialized(TOPIC_SCENARIO, msgs.STRING_TYPE, store.serialize_ros1(message, msgs.STRING_TYPE), stamp_ns)

    def _new_connection(self, writer: Writer, topic: str, msgtype: str) -> Connection:
        return writer.add_connection(
            topic,
            msgtype,
            typestore=ros1_typestore(),
            callerid=CALLER_ID,
            latching=1 if topic in ONCE_TOPICS else None,  # /tf_static, /robot_description too
        )
