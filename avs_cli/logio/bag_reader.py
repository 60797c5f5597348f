"""Reading ROS 2 and ROS 1 bags back with rosbags' AnyReader: the same Ticks as from MCAP.

AnyReader builds its types from the definitions each bag embeds (ROS 1: the Noetic ones, with
``Header.seq``), checks their hashes, and deserialises CDR or ROS 1 as the bag needs. Field
names are the same in both, so :func:`~avs_cli.logio.convert.tick_from_messages` rebuilds a
Tick from either. The tick messages are decoded by :mod:`.unwire` (one decoder per topic,
built on the bag's own type store), the bag's deserialiser taking what no plan fits.
"""

from __future__ import annotations

import tempfile
import warnings
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import yaml
from rosbags.highlevel import AnyReader

from avs_cli.core.records import ServoStep
from avs_cli.errors import LogError, LogWarning
from avs_cli.logio import ros1_recover
from avs_cli.logio.bag_common import ROSBAG2_METADATA, SCENARIO_YAML_KEY
from avs_cli.logio.convert import (
    REQUIRED_TICK_TOPICS,
    SCENE_TOPICS,
    TICK_TOPICS,
    TOPIC_SCENARIO,
    TOPIC_TF_STATIC,
    TOPICS,
    Serialized,
    servo_step_from_message,
    tick_from_messages,
    typestore,
)
from avs_cli.logio.msgs import SERVO_STEP_TYPE
from avs_cli.logio.records import Tick
from avs_cli.logio.unwire import MessageDecoder


@contextmanager
def open_bag(path: Path) -> Iterator[AnyReader]:
    """An open AnyReader on the bag at ``path``; its failures become one-line LogErrors.

    A ROS 1 bag of a killed run (no index) is read through an indexed copy of its complete
    chunks, made in a temporary folder (:mod:`.ros1_recover`).
    """
    with tempfile.TemporaryDirectory(prefix="avs-reindex-") as tmp:
        target = Path(path)
        if target.is_file() and ros1_recover.is_unindexed(target):
            target = Path(tmp) / target.name
            ros1_recover.reindex(path, target)
        try:
            reader = AnyReader([target], default_typestore=typestore())
            reader.open()
        except Exception as error:  # rosbags raises AnyReaderError, ReaderError, KeyError, ...
            raise LogError(f"{path}: cannot read the bag: {error}") from error
        try:
            yield reader
        except (LogError, GeneratorExit):
            raise
        except Exception as error:  # a corrupt bag while reading: rosbags' ReaderError (chunk
            # checksum mismatch), zstd/lz4 errors, apsw.CorruptError, sqlite3.DatabaseError,
            # struct/Overflow errors from a damaged record: one line, never a traceback
            raise LogError(f"{path}: the bag is corrupt: {_one_line(error)}") from error
        finally:
            reader.close()


def _one_line(error: BaseException) -> str:
    text = " ".join(str(error).split()) or type(error).__name__
    return f"{type(error).__name__}: {text}" if type(error).__module__ not in ("builtins",) else text


def _deserialize(reader: AnyReader, path: Path, data: bytes, topic: str, msgtype: str) -> Any:
    try:
        return reader.deserialize(data, msgtype)
    except Exception as error:  # rosbags' serde raises plain struct/index errors too
        raise LogError(f"{path}: cannot decode a {msgtype} message on {topic}: {error}") from error


class _BagDecoders:
    """One :class:`~avs_cli.logio.unwire.MessageDecoder` per topic of an open bag (a topic's
    messages share their layouts), each falling back to the bag's own deserialiser."""

    def __init__(self, reader: AnyReader, path: Path) -> None:
        self._reader = reader
        self._path = path
        self._decoders: dict[str, MessageDecoder] = {}

    def __call__(self, data: bytes, topic: str, msgtype: str) -> Any:
        decoder = self._decoders.get(topic)
        if decoder is None:
            reader, path = self._reader, self._path

            def fallback(raw: bytes | memoryview, typename: str) -> Any:
                return _deserialize(reader, path, bytes(raw), topic, typename)

            decoder = MessageDecoder(reader.typestore, fallback, ros1=not reader.is2)
            self._decoders[topic] = decoder
        return decoder(data, msgtype)


def read_bag_ticks(path: Path, keep_messages: bool = True) -> Iterator[tuple[Tick, tuple[Serialized, ...]]]:
    """Every whole tick of the bag, in time order, with its messages as the bag holds them
    (see :func:`avs_cli.logio.reader.read_recorded_ticks`); without ``keep_messages`` only
    the topics a Tick is rebuilt from are read, and the messages are ()."""
    with open_bag(path) as reader:
        connections = [c for c in reader.connections if c.topic in TICK_TOPICS]
        for connection in connections:
            expected = TOPICS[connection.topic]
            if connection.msgtype != expected:
                raise LogError(
                    f"{path}: topic {connection.topic} has type {connection.msgtype!r},"
                    f" expected {expected}"
                )
        if not keep_messages:
            connections = [c for c in connections if c.topic in REQUIRED_TICK_TOPICS]
            if not connections:
                return  # AnyReader.messages reads every topic when given none
        pending: dict[int, dict[str, Any]] = {}
        raw: dict[int, list[Serialized]] = {}
        decode = _BagDecoders(reader, path)
        for connection, stamp_ns, data in reader.messages(connections=connections):
            topic = connection.topic
            if keep_messages:
                raw.setdefault(stamp_ns, []).append(Serialized(topic, connection.msgtype, data, stamp_ns))
            if topic not in REQUIRED_TICK_TOPICS:
                continue
            parts = pending.setdefault(stamp_ns, {})
            parts[topic] = decode(data, topic, connection.msgtype)
            if len(parts) == len(REQUIRED_TICK_TOPICS):
                del pending[stamp_ns]
                yield tick_from_messages(stamp_ns, parts), tuple(raw.pop(stamp_ns, ()))
        if pending:
            stamp, parts = next(iter(pending.items()))
            missing = ", ".join(sorted(REQUIRED_TICK_TOPICS - parts.keys()))
            raise LogError(f"{path}: the tick at {stamp} ns lacks {missing}")


def read_bag_steps(path: Path, topic: str) -> Iterator[tuple[int, ServoStep]]:
    """(stamp [ns], step) of every ServoStep on ``topic``; see
    :func:`avs_cli.logio.reader.read_steps`."""
    with open_bag(path) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        for connection in connections:
            if connection.msgtype != SERVO_STEP_TYPE:
                raise LogError(
                    f"{path}: topic {topic} has type {connection.msgtype!r},"
                    f" expected {SERVO_STEP_TYPE}"
                )
        if not connections:
            return  # AnyReader.messages reads every topic when given none
        decode = _BagDecoders(reader, path)
        for connection, stamp_ns, data in reader.messages(connections=connections):
            decoded = decode(data, topic, connection.msgtype)
            yield stamp_ns, servo_step_from_message(decoded)


def read_bag_scene_messages(path: Path) -> tuple[Serialized, ...]:
    """The bag's every /tf_static and first /robot_description message as the bag holds them,
    in time order; see :func:`avs_cli.logio.reader.read_scene_messages` (a bag's index finds
    them anywhere: only these topics are read)."""
    found: list[Serialized] = []
    with open_bag(path) as reader:
        for topic in sorted(SCENE_TOPICS, key=list(TOPICS).index):  # the order avs writes them
            connections = [c for c in reader.connections if c.topic == topic]
            for connection in connections:
                if connection.msgtype != TOPICS[topic]:
                    raise LogError(
                        f"{path}: topic {topic} has type {connection.msgtype!r}, expected {TOPICS[topic]}"
                    )
            if not connections:
                continue  # AnyReader.messages reads every topic when given none
            for connection, stamp_ns, data in reader.messages(connections=connections):
                found.append(Serialized(topic, connection.msgtype, bytes(data), stamp_ns))
                if topic != TOPIC_TF_STATIC:  # every /tf_static: a camera bump writes another
                    break
    found.sort(key=lambda message: message.stamp_ns)  # stable: at one stamp, the order avs writes
    return tuple(found)


def read_bag_scenario_yaml(path: Path) -> str:
    """The scenario YAML of the bag: its /avs/scenario message, else rosbag2 custom_data."""
    with open_bag(path) as reader:
        connections = [c for c in reader.connections if c.topic == TOPIC_SCENARIO]
        for connection, _, data in reader.messages(connections=connections):
            return str(_deserialize(reader, path, data, connection.topic, connection.msgtype).data)
    custom = read_bag_custom_data(path)
    if SCENARIO_YAML_KEY in custom:
        return custom[SCENARIO_YAML_KEY]
    raise LogError(f"{path} holds no scenario (no {TOPIC_SCENARIO} message): not an avs log")


def read_bag_custom_data(path: Path) -> dict[str, str]:
    """A ROS 2 bag's ``custom_data`` (empty for ROS 1 bags and bags without it)."""
    metadata_path = Path(path) / ROSBAG2_METADATA
    if not metadata_path.is_file():
        return {}
    try:
        info = yaml.safe_load(metadata_path.read_text())["rosbag2_bagfile_information"]
    except (OSError, yaml.YAMLError, KeyError, TypeError) as error:
        raise LogError(f"{metadata_path}: unreadable rosbag2 metadata: {error}") from error
    return {str(k): str(v) for k, v in (info.get("custom_data") or {}).items()}


def bag_topic_counts(
    path: Path, from_storage: bool = False
) -> tuple[list[tuple[str, str, int]], int | None, int | None]:
    """[(topic, type, message count)], first and last stamp [ns] (None when empty).

    The counts are the bag's own (a ROS 2 bag's metadata.yaml, a ROS 1 bag's index) unless
    ``from_storage``: then every message is read and counted, and a topic whose stored count
    differs from the metadata's is a LogWarning (a metadata.yaml over another run's storage).
    """
    with open_bag(path) as reader:
        declared = {c.id: c.msgcount for c in reader.connections}
        counts = dict(declared)
        start_ns = end_ns = None
        if from_storage:
            counts = {c.id: 0 for c in reader.connections}
            for connection, stamp_ns, _ in reader.messages():
                counts[connection.id] += 1
                start_ns = stamp_ns if start_ns is None else min(start_ns, stamp_ns)
                end_ns = stamp_ns if end_ns is None else max(end_ns, stamp_ns)
            for connection in reader.connections:
                if counts[connection.id] != declared[connection.id]:
                    warnings.warn(
                        f"{path}: {connection.topic}: the bag's metadata says"
                        f" {declared[connection.id]} messages, its storage holds"
                        f" {counts[connection.id]} (counted from the storage)",
                        LogWarning,
                        stacklevel=2,
                    )
        topics = [(c.topic, c.msgtype, counts[c.id]) for c in reader.connections]
        if sum(n for _, _, n in topics) == 0:
            return topics, None, None
        if from_storage:
            return topics, start_ns, end_ns
        # rosbags' end_time is one past the last message
        return topics, reader.start_time, reader.end_time - 1
