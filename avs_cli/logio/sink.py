"""The seam every log format plugs into: a context manager that takes one Tick at a time, and
the lifecycle all three sinks share."""

from __future__ import annotations

import dataclasses
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from types import TracebackType
from typing import Final, Protocol

from avs_cli.core.records import ServoStep
from avs_cli.errors import LogError, OutputError
from avs_cli.logio import msgs
from avs_cli.logio.bag_common import SCENARIO_YAML_KEY, checked_metadata
from avs_cli.logio.convert import (
    ONCE_TOPICS,
    SCENE_TOPICS,
    TOPIC_ROBOT_DESCRIPTION,
    TOPIC_TF_STATIC,
    TOPICS,
    Serialized,
    serialize_scenario,
    serialize_scene,
    serialize_step,
    serialize_tick,
)
from avs_cli.logio.records import FrameTransform, Scene, Tick
from avs_cli.logio.safe_io import output_error, refuse_existing


class LogSink(Protocol):
    """A log being written. Entering it creates the log; leaving it always finishes it."""

    def __enter__(self) -> LogSink: ...

    def write(self, tick: Tick) -> None:
        """Append one control tick (all of its messages at ``tick.stamp_ns``)."""
        ...

    def write_step(self, topic: str, tick: Tick, step: ServoStep) -> None:
        """Append ``step`` as an avs_msgs/msg/ServoStep on the extra topic ``topic`` (e.g. a
        re-run's ``/reprocess/step``), stamped ``tick.stamp_ns``, with its joints and units."""
        ...

    def write_recorded(self, messages: Iterable[Serialized]) -> None:
        """Append messages read from a log of the same serialization (CDR for MCAP and ROS 2
        bags, ROS 1 for ROS 1 bags), their bytes copied unchanged; ``/avs/scenario`` skipped."""
        ...

    def write_static_transforms(self, transforms: Sequence[FrameTransform], stamp_ns: int) -> None:
        """Append a new latched ``/tf_static`` at ``stamp_ns`` holding ``transforms``: every
        fixed transform from then on (a fixed transform changed, e.g. the camera mount after a
        bump), so that the last message alone is the whole static tree."""
        ...

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None: ...


#: What a log cut by a write error still holds.
_KEPT: Final = "the log holds the ticks of its complete chunks (avs recover makes a finished copy)"


class SinkBase:
    """The lifecycle every sink shares (a :class:`LogSink`).

    The constructor only stores its arguments; ``__enter__`` refuses a path that exists
    (a log is never overwritten: it goes into a fresh folder, see :mod:`.safe_io`), opens the
    format's writer (:meth:`_open_writer`: anything with ``write(connection, stamp_ns, data)``
    and ``close()``) and adds our connections;
    ``__exit__`` always finishes the log and never masks the error that ended the ``with``
    block. The scenario goes out once, before the first message, at that message's stamp,
    and with it the ``scene`` (if given: /tf_static, /robot_description; CameraInfo beside
    every image and template boxes in the overlays). ``latched``: /tf_static and
    /robot_description messages read from another log of this serialization
    (:func:`~avs_cli.logio.reader.read_scene_messages`), written with their bytes and stamps
    unchanged, in place of the scene's for their topics (how a re-run's log carries its
    recording's): the first of each after the scenario; any later /tf_static (a camera bump's
    new mount) when the log reaches its stamp, i.e. before the first other message stamped at
    or after it (where a live log's :meth:`write_static_transforms` puts it), the rest when
    the log is finished. /robot_description is once per log: a second one is a LogError.
    Subclasses provide :meth:`_open_writer` and :meth:`_new_connection`; messages are CDR unless a
    subclass overrides :meth:`_scenario_message`, :meth:`_tick_messages`, :meth:`_step_message`.
    """

    KIND: str = "log"

    def __init__(
        self,
        path: str | Path,
        metadata: Mapping[str, str],
        scene: Scene | None = None,
        latched: Sequence[Serialized] = (),
    ) -> None:
        for message in latched:
            if message.topic not in SCENE_TOPICS or message.msgtype != TOPICS[message.topic]:
                raise LogError(
                    f"{path}: a latched message must be one of {', '.join(sorted(SCENE_TOPICS))}"
                    f" with its type, got {message.topic} ({message.msgtype})"
                )
        self._path = Path(path)
        self._metadata = dict(metadata)
        self._scene = scene
        #: the first latched message of each topic: written with the scenario
        self._latched: dict[str, Serialized] = {}
        #: the later /tf_static ones, oldest first: each written when the log reaches its stamp
        self._latched_later: list[Serialized] = []
        for message in latched:
            if message.topic not in self._latched:
                self._latched[message.topic] = message
            elif message.topic == TOPIC_TF_STATIC:
                self._latched_later.append(message)
            else:
                raise LogError(f"{path}: more than one latched {message.topic} message")
        # stable: two at one stamp keep their order, as the recording wrote them
        self._latched_later.sort(key=lambda message: message.stamp_ns)
        self._writer = None
        self._connections: dict = {}
        self._scenario_written = False
        #: ticks written so far (ROS 1 headers carry it as ``seq``)
        self._seq = 0

    # -- what each format provides -------------------------------------------------------
    def _open_writer(self, metadata: dict[str, str]):  # pragma: no cover - abstract
        raise NotImplementedError

    def _new_connection(self, writer, topic: str, msgtype: str):  # pragma: no cover - abstract
        """Register ``topic`` with the format's writer; returns what ``_add`` writes to."""
        raise NotImplementedError

    def _connect(self, writer, topic: str, msgtype: str):
        """The connection of ``topic``, added on first use (only types we have definitions of)."""
        if topic not in self._connections:
            if msgtype not in msgs.SCHEMAS:
                raise LogError(f"{self._path}: no message definition for {msgtype} ({topic})")
            self._connections[topic] = self._new_connection(writer, topic, msgtype)
        return self._connections[topic]

    # CDR, as MCAP and ROS 2 bags hold it; the ROS 1 sink overrides these three
    def _scenario_message(self, stamp_ns: int) -> Serialized:
        return serialize_scenario(self._metadata[SCENARIO_YAML_KEY], stamp_ns)

    def _scene_topics(self) -> frozenset[str]:
        """The topics of SCENE_TOPICS this sink writes (those its Scene has data for, and the
        latched messages')."""
        scene = self._scene
        present = {
            TOPIC_TF_STATIC: scene is not None and bool(scene.static_transforms),
            TOPIC_ROBOT_DESCRIPTION: scene is not None and bool(scene.robot_description),
        }
        return frozenset(topic for topic, there in present.items() if there) | self._latched.keys()

    def _serialize_scene(self, stamp_ns: int) -> list[Serialized]:
        """The scene's own once-per-log messages, in this sink's serialization."""
        return serialize_scene(self._scene, stamp_ns) if self._scene is not None else []

    def _scene_messages(self, stamp_ns: int) -> list[Serialized]:
        own = {m.topic: m for m in self._serialize_scene(stamp_ns) if m.topic not in self._latched}
        messages = {**own, **self._latched}
        return [messages[topic] for topic in ONCE_TOPICS if topic in messages]

    def _tick_messages(self, tick: Tick) -> list[Serialized]:
        return serialize_tick(tick, self._scene)

    def _step_message(self, topic: str, tick: Tick, step: ServoStep) -> Serialized:
        return serialize_step(topic, tick, step)

    # -- the shared lifecycle ------------------------------------------------------------
    def __enter__(self):
        if self._writer is not None:
            raise LogError(f"{type(self).__name__} for {self._path} is already open")
        metadata = checked_metadata(self.KIND, self._metadata)
        refuse_existing(self._path, "log")
        try:
            writer = self._open_writer(metadata)
            scene_topics = self._scene_topics()
            for topic, msgtype in TOPICS.items():
                if topic not in SCENE_TOPICS or topic in scene_topics:
                    self._connect(writer, topic, msgtype)
        except OSError as error:
            raise output_error(self._path, error) from error
        except (LogError, OutputError):
            raise
        except Exception as error:  # rosbags raises its own WriterError
            raise LogError(f"cannot create log {self._path}: {error}") from error
        self._writer = writer
        return self

    def _open(self, method: str):
        if self._writer is None:
            raise LogError(f"{type(self).__name__}.{method} called outside the sink's with block ({self._path})")
        return self._writer

    def write(self, tick) -> None:
        """Append one tick: image, joint states, TF, servo step and truth, all at its stamp."""
        writer = self._open("write")
        messages = self._tick_messages(tick)
        self._ensure_scenario(writer, tick.stamp_ns)
        for message in messages:
            self._add(writer, message)
        self._seq += 1

    def write_step(self, topic: str, tick, step) -> None:
        """Append ``step`` as a ServoStep on the extra topic ``topic`` (see McapSink.write_step)."""
        writer = self._open("write_step")
        message = self._step_message(topic, tick, step)
        self._ensure_scenario(writer, tick.stamp_ns)
        self._add(writer, message)

    def write_recorded(self, messages: Iterable[Serialized]) -> None:
        """Append the messages of one tick read from another log of this format, bytes
        unchanged; the once-per-log topics (``/avs/scenario``, ``/tf_static``,
        ``/robot_description``) are skipped: this log writes its own."""
        writer = self._open("write_recorded")
        for message in messages:
            if message.topic in ONCE_TOPICS:
                continue
            self._ensure_scenario(writer, message.stamp_ns)
            self._add(writer, message)
        self._seq += 1

    def write_static_transforms(self, transforms: Sequence[FrameTransform], stamp_ns: int) -> None:
        """A new /tf_static (see :meth:`LogSink.write_static_transforms`), serialized as the
        scene's first one; it needs a scene that had fixed transforms (the topic exists)."""
        writer = self._open("write_static_transforms")
        if self._scene is None or TOPIC_TF_STATIC not in self._connections or TOPIC_TF_STATIC in self._latched:
            raise LogError(f"{self._path}: no /tf_static of this log's own to update")
        self._ensure_scenario(writer, stamp_ns)
        self._scene = dataclasses.replace(self._scene, static_transforms=tuple(transforms))
        for message in self._serialize_scene(stamp_ns):
            if message.topic == TOPIC_TF_STATIC:
                self._add(writer, message)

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
            self._ensure_scenario(writer, 0)
            self._write_latched_later(writer, None)
            writer.close()
        except Exception as error:  # OSError, rosbags' WriterError, our LogError
            # Don't mask the error that ended the with block; report ours only if it's the first.
            if exc is None:
                if isinstance(error, OSError):
                    raise output_error(self._path, error, kept=_KEPT) from error
                raise LogError(f"cannot finish log {self._path}: {error}") from error

    def _ensure_scenario(self, writer, stamp_ns: int) -> None:
        if not self._scenario_written:
            self._scenario_written = True
            # _put: a later latched /tf_static waits for the ticks, even one at this stamp
            self._put(writer, self._scenario_message(stamp_ns))
            for message in self._scene_messages(stamp_ns):
                self._put(writer, message)

    def _write_latched_later(self, writer, stamp_ns: int | None) -> None:
        """The later latched /tf_static messages stamped at or before ``stamp_ns`` (None: all)."""
        while self._latched_later and (stamp_ns is None or self._latched_later[0].stamp_ns <= stamp_ns):
            self._put(writer, self._latched_later.pop(0))

    def _add(self, writer, message: Serialized) -> None:
        if self._latched_later:
            self._write_latched_later(writer, message.stamp_ns)
        self._put(writer, message)

    def _put(self, writer, message: Serialized) -> None:
        try:
            writer.write(self._connect(writer, message.topic, message.msgtype), message.stamp_ns, message.data)
        except OSError as error:
            raise output_error(self._path, error, kept=_KEPT) from error
