"""A complete copy of a truncated log: what a killed run left, with summary and footer (MCAP)
or index (ROS 1 bag, see :mod:`.ros1_recover`).

Most MCAP readers need the summary section and footer a killed run never wrote. The copy holds
every record the cut file holds whole (metadata, schemas, channels, messages of its complete
chunks, less a tick the cut split), rewritten by ``mcap``'s writer, so every reader opens it.
A chunk that fails its checks (CRC, decompression, framing) is kept out, never re-checksummed
into the copy, and reported. The copy is written to a temp file and renamed into place: the
input is read in full before anything lands at ``destination``, which must not exist, nor be
the input (the same inode) or lie inside an input bag. Nothing complete to copy: LogError,
nothing written.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from mcap.records import Channel, Message, Metadata, Schema
from mcap.well_known import Profile
from mcap.writer import CompressionType, Writer

from avs_cli.errors import LogError
from avs_cli.logio import ros1_recover
from avs_cli.logio.convert import REQUIRED_TICK_TOPICS, TICK_TOPICS
from avs_cli.logio.mcap_sink import CHUNK_SIZE_BYTES
from avs_cli.logio.reader import ChunkDamage, _mcap_file, _RecordScan, log_format
from avs_cli.logio.safe_io import atomic_path, check_apart, new_file, refuse_existing


@dataclass(frozen=True)
class Recovered:
    """What :func:`recover_log` wrote: messages and whole ticks copied, chunks kept out."""

    messages: int
    ticks: int
    damaged: tuple[ChunkDamage, ...] = ()


def _checked_destination(source: Path, destination: Path) -> None:
    check_apart(destination, [source], "--out")
    refuse_existing(destination, "--out")


def recover_mcap(source: str | Path, destination: str | Path) -> Recovered:
    """Write the whole records of the MCAP log ``source`` to a finished ``destination``.

    ``source`` may also be an unfinished ROS 2 bag directory (its MCAP storage file is
    copied). LogError if ``source`` is a bag or unreadable or holds no whole tick;
    OutputError if ``destination`` exists or is (inside) the input.
    """
    source, destination = Path(source), Path(destination)
    if log_format(source) != "mcap":
        raise LogError(f"{source} is a finished bag; recover copies MCAP logs and unfinished ROS 1 bags")
    mcap_source = _mcap_file(source)
    _checked_destination(source, destination)
    _checked_destination(mcap_source, destination)
    complete = _complete_tick_stamps(mcap_source)
    if not complete:
        raise LogError(f"{source} holds no whole tick: nothing to recover (nothing written)")
    with atomic_path(destination, kept="the input is unchanged") as temp:
        result = _copy_mcap(mcap_source, temp, complete)
    return result


def _copy_mcap(mcap_source: Path, destination: Path, complete: set[int]) -> Recovered:
    schema_ids: dict[int, int] = {}
    channel_ids: dict[int, int] = {}
    copied = 0
    ticks: set[int] = set()
    try:
        with _RecordScan(mcap_source) as scan, new_file(destination) as stream:
            writer = Writer(stream, chunk_size=CHUNK_SIZE_BYTES, compression=CompressionType.ZSTD)
            writer.start(profile=Profile.ROS2)
            for record in scan.records():
                if isinstance(record, Metadata):
                    writer.add_metadata(record.name, dict(record.metadata))
                elif isinstance(record, Schema) and record.id not in schema_ids:
                    schema_ids[record.id] = writer.register_schema(
                        record.name, record.encoding, record.data
                    )
                elif isinstance(record, Channel) and record.id not in channel_ids:
                    channel_ids[record.id] = writer.register_channel(
                        record.topic,
                        record.message_encoding,
                        schema_ids.get(record.schema_id, 0),
                        dict(record.metadata),
                    )
                elif isinstance(record, Message) and record.channel_id in channel_ids:
                    topic = scan.channels[record.channel_id].topic
                    if topic in TICK_TOPICS and record.log_time not in complete:
                        continue  # a tick the cut split: a finished log must not end in one
                    writer.add_message(
                        channel_ids[record.channel_id],
                        record.log_time,
                        record.data,
                        record.publish_time,
                        record.sequence,
                    )
                    copied += 1
                    if topic in TICK_TOPICS:
                        ticks.add(record.log_time)
            writer.finish()
            damaged = tuple(scan.damage)
    except OSError as error:
        raise LogError(f"cannot write {destination}: {error.strerror}") from error
    return Recovered(copied, len(ticks), damaged)


def _complete_tick_stamps(path: Path) -> set[int]:
    """Stamps [ns] at which the file holds every message a Tick is rebuilt from."""
    seen: dict[int, set[str]] = {}
    with _RecordScan(path) as scan:
        for channel, _, message in scan.messages():
            if channel.topic in REQUIRED_TICK_TOPICS:
                seen.setdefault(message.log_time, set()).add(channel.topic)
    return {stamp for stamp, topics in seen.items() if topics >= REQUIRED_TICK_TOPICS}


def recover_log(source: str | Path, destination: str | Path) -> Recovered:
    """A complete copy of a killed run's log: an MCAP (or a ROS 2 bag's MCAP storage) through
    :func:`recover_mcap`, an unindexed ROS 1 bag through :func:`~.ros1_recover.reindex`."""
    source, destination = Path(source), Path(destination)
    if log_format(source) == "rosbag1":
        if not ros1_recover.is_unindexed(source):
            raise LogError(f"{source} is a finished ROS 1 bag (it has its index); nothing to recover")
        _checked_destination(source, destination)
        with atomic_path(destination, kept="the input is unchanged") as temp:
            messages, ticks = ros1_recover.reindex(source, temp)
        return Recovered(messages, ticks)
    return recover_mcap(source, destination)
