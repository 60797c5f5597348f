"""A ROS 1 bag whose writer was killed: read its complete chunks, write an indexed copy.

rosbags' rosbag1 writer (like ROS 1's own) writes ``index_pos = 0`` into the bag header when it
opens the file and the index (connection records, chunk infos) only when it closes; a killed
run leaves chunks but no index, and every reader that seeks through the index refuses the bag.
The chunks themselves are whole records in file order, each carrying the connection records
of the topics it first used, so a sequential scan recovers every message of every complete
chunk: what ``rosbag reindex`` does. :func:`reindex` writes those messages into a finished bag
with the same connections (type, md5sum, definition, caller id, latching) and the same
roslz4-readable lz4 chunks as :class:`~avs_cli.logio.rosbag1_sink.Rosbag1Sink`.

Why our own code: no library does this without ROS. ``rosbag reindex`` needs a ROS 1
installation (and Python 2 era packages); rosbags' rosbag1 reader requires the index and has
no salvage mode; the MCAP tools (``mcap recover``) read MCAP only. For MCAP logs we use the
library: ``mcap recover`` (the Go CLI) and the ``mcap`` package's non-seeking reader salvage a
killed run's chunks the same way.

Record layout (ROS bag format 2.0): ``#ROSBAG V2.0\\n``, then records of
``uint32 header_len, header (uint32 len + b"name=value" fields), uint32 data_len, data``;
``op`` 0x03 bag header, 0x05 chunk (``compression``, ``size``), inside a chunk 0x07
connection (data: a second header with topic, type, md5sum, message_definition, ...) and
0x02 message data (``conn``, ``time``), after a chunk 0x04 index data, at the end 0x06 chunk
info and 0x07 connections.
"""

from __future__ import annotations

import bz2
import io
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import lz4.frame
from rosbags.rosbag1 import Writer
from rosbags.rosbag1.reader import Header, ReaderError, RecordType

from avs_cli.errors import LogError
from avs_cli.logio.convert import REQUIRED_TICK_TOPICS, TICK_TOPICS
from avs_cli.logio.rosbag1_sink import CHUNK_SIZE_BYTES, roslz4_compress

MAGIC: Final = b"#ROSBAG V2.0\n"


@dataclass(frozen=True)
class Ros1Connection:
    """A connection record as the bag holds it."""

    id: int
    topic: str
    msgtype: str
    md5sum: str
    msgdef: str
    callerid: str | None
    latching: int | None


def _string(header: Header, name: str) -> str | None:
    return header[name].decode() if name in header else None


def is_unindexed(path: str | Path) -> bool:
    """True for a ROS 1 bag whose header still says ``index_pos = 0`` (its writer never
    finished: a killed run)."""
    try:
        with open(path, "rb") as src:
            if src.read(len(MAGIC)) != MAGIC:
                return False
            header = Header.read(src, RecordType.BAGHEADER)
            return header.get_uint64("index_pos") == 0
    except (OSError, ReaderError):
        return False


def _decompress(compression: str, data: bytes, path: Path) -> bytes:
    if compression == "none":
        return data
    try:
        if compression == "lz4":
            return lz4.frame.decompress(data)
        if compression == "bz2":
            return bz2.decompress(data)
    except (RuntimeError, OSError, ValueError, EOFError) as error:  # lz4: RuntimeError, bz2: OSError
        raise LogError(f"{path}: a {compression} chunk does not decompress (the bag is corrupt): {error}") from None
    raise LogError(f"{path}: chunk compression {compression!r} is not one ROS 1 bags use")


def scan(path: str | Path) -> Iterator[tuple[Ros1Connection, int, bytes]]:
    """(connection, stamp [ns], serialized message) of every message in the complete chunks of
    the ROS 1 bag at ``path``, in file order; stops cleanly where the file was cut."""
    path = Path(path)
    connections: dict[int, Ros1Connection] = {}
    with open(path, "rb") as src:
        if src.read(len(MAGIC)) != MAGIC:
            raise LogError(f"{path} is not a ROS 1 bag (no '#ROSBAG V2.0' at its start)")
        while True:
            try:
                header = Header.read(src)
                data_len = int.from_bytes(_exact(src, 4), "little")
                data = _exact(src, data_len)
            except (ReaderError, EOFError):
                return  # the cut: a record that never reached the disk whole
            if header.get_uint8("op") != RecordType.CHUNK:
                continue  # bag header, index data, chunk infos, trailing connections
            chunk = _decompress(header["compression"].decode(), data, path)
            yield from _chunk_messages(io.BytesIO(chunk), connections, path)


def _exact(src: io.BufferedIOBase, size: int) -> bytes:
    data = src.read(size)
    if len(data) != size:
        raise EOFError
    return data


def _chunk_messages(chunk: io.BytesIO, connections: dict[int, Ros1Connection], path: Path):
    size = len(chunk.getbuffer())
    while chunk.tell() < size:
        header = Header.read(chunk)
        op = header.get_uint8("op")
        data = _exact(chunk, int.from_bytes(_exact(chunk, 4), "little"))
        if op == RecordType.CONNECTION:
            conn = header.get_uint32("conn")
            info = Header.read(io.BytesIO(len(data).to_bytes(4, "little") + data))
            latching = _string(info, "latching")
            connections[conn] = Ros1Connection(
                id=conn,
                topic=header["topic"].decode(),
                msgtype=info["type"].decode(),
                md5sum=info["md5sum"].decode(),
                msgdef=info["message_definition"].decode(),
                callerid=_string(info, "callerid"),
                latching=int(latching) if latching is not None else None,
            )
        elif op == RecordType.MSGDATA:
            conn = header.get_uint32("conn")
            if conn not in connections:
                raise LogError(f"{path}: a message on connection {conn} precedes its connection record")
            yield connections[conn], header.get_time("time"), data


def _complete_tick_stamps(source: Path) -> set[int]:
    """Stamps [ns] at which the bag holds every message a tick needs (the cut may split one)."""
    topics: dict[int, set[str]] = {}
    for conn, stamp_ns, _ in scan(source):
        if conn.topic in TICK_TOPICS:
            topics.setdefault(stamp_ns, set()).add(conn.topic)
    return {stamp for stamp, seen in topics.items() if REQUIRED_TICK_TOPICS <= seen}


def reindex(source: str | Path, destination: str | Path) -> tuple[int, int]:
    """Write the messages of the complete chunks of the unfinished ROS 1 bag ``source`` into
    a finished, indexed bag ``destination`` (which must not exist), less a tick the cut split;
    returns the number of messages and of whole ticks copied. LogError if no tick is whole."""
    source, destination = Path(source), Path(destination)
    if os.path.lexists(destination) or _same_file(source, destination):
        raise LogError(f"recover would overwrite {destination}; choose another --out")
    complete = _complete_tick_stamps(source)
    if not complete:
        raise LogError(f"{source} holds no whole tick: nothing to recover (nothing written)")
    writer = Writer(destination)
    writer.set_compression(Writer.CompressionFormat.LZ4)
    writer.compressor = roslz4_compress  # as Rosbag1Sink: chunks ROS 1's roslz4 reads
    writer.chunk_threshold = CHUNK_SIZE_BYTES
    added = {}
    copied = 0
    try:
        writer.open()
        for conn, stamp_ns, data in scan(source):
            if conn.topic in TICK_TOPICS and stamp_ns not in complete:
                continue
            if conn.id not in added:
                added[conn.id] = writer.add_connection(
                    conn.topic,
                    conn.msgtype.replace("/", "/msg/", 1) if "/msg/" not in conn.msgtype else conn.msgtype,
                    msgdef=conn.msgdef,
                    md5sum=conn.md5sum,
                    callerid=conn.callerid,
                    latching=conn.latching,
                )
            writer.write(added[conn.id], stamp_ns, data)
            copied += 1
    except OSError as error:
        raise LogError(f"cannot write {destination}: {error.strerror}") from error
    finally:
        if writer.bio is not None:
            writer.close()
    return copied, len(complete)


def _same_file(a: Path, b: Path) -> bool:
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False
