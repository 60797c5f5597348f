"""What an open-loop re-run reads of a log: each tick's image and recorded /avs/step, nothing else.

:func:`read_servo_frames` walks the same records as :func:`~avs_cli.logio.reader.read_ticks`
and yields a frame exactly where ``read_ticks`` yields a tick (a tick counts once all of its
required topics are in the file, so a tick split by a cut is dropped in both), but it decodes
only ``/camera/image`` and ``/avs/step``: the joint states, ``/tf`` and ``/truth/step`` are
passed over undecoded (about half of the decoding time of a tick). ``avs reprocess --no-log``
and ``avs compare --offline`` read this; a re-run that writes a log copies every message and
reads :func:`~avs_cli.logio.reader.read_recorded_ticks` instead.

A re-run needs every tick: a damaged chunk (see :mod:`~avs_cli.logio.reader`) is a LogError
here, not a warning.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np

from avs_cli.core.records import ServoStep
from avs_cli.errors import LogError
from avs_cli.logio import reader
from avs_cli.logio.convert import (
    IMAGE_ENCODING,
    REQUIRED_TICK_TOPICS,
    TICK_TOPICS,
    TOPIC_IMAGE,
    TOPIC_SERVO_STEP,
    cdr_decoder,
    servo_step_from_message,
)

#: The topics a frame decodes; the other tick topics are only counted.
FRAME_TOPICS: Final = frozenset({TOPIC_IMAGE, TOPIC_SERVO_STEP})


@dataclass(frozen=True, eq=False)
class ServoFrame:
    """One recorded tick as the servo saw it: ``image`` (H, W) uint8 (a read-only view on the
    message bytes), the recorded step (its ``command_applied`` is what moved the robot), the
    controlled joints (the column order of Ĵ and u) and the stamp [ns, simulated]."""

    stamp_ns: int
    image: np.ndarray
    servo: ServoStep
    controlled_joints: tuple[str, ...]


def deserialize(data: bytes | memoryview, msgtype: str) -> Any:
    """A frame topic's message from its CDR bytes (:func:`~avs_cli.logio.convert.cdr_decoder`)."""
    return cdr_decoder()(data, msgtype)


def _image(message: Any, stamp_ns: int) -> np.ndarray:
    if message.encoding != IMAGE_ENCODING or message.step != message.width:
        raise LogError(
            f"image at {stamp_ns} ns is {message.encoding} with step {message.step};"
            f" expected {IMAGE_ENCODING} with step = width"
        )
    return message.data.reshape(message.height, message.width)


def read_servo_frames(path: str | Path) -> Iterator[ServoFrame]:
    """Every whole tick's frame, in the order written (see the module docstring)."""
    path = Path(path)
    if reader.log_format(path) != "mcap":
        for tick in reader.read_ticks(path):
            yield ServoFrame(tick.stamp_ns, tick.image, tick.servo, tick.controlled_joints)
        return
    with reader._RecordScan(reader._mcap_file(path)) as scan:
        seen: dict[int, set[str]] = {}
        decoded: dict[int, dict[str, Any]] = {}
        for channel, schema_name, message in scan.messages():
            topic = channel.topic
            if topic not in REQUIRED_TICK_TOPICS:
                continue
            damage = getattr(scan, "damage", ())
            if damage:
                raise LogError(f"{path}: {damage[0].describe()}: a re-run needs every tick")
            expected = TICK_TOPICS[topic]
            if schema_name != expected:
                raise LogError(f"{scan.path}: topic {topic} has type {schema_name!r}, expected {expected}")
            stamp = message.log_time
            topics = seen.setdefault(stamp, set())
            topics.add(topic)
            if topic in FRAME_TOPICS:
                decoded.setdefault(stamp, {})[topic] = deserialize(message.data, expected)
            if len(topics) == len(REQUIRED_TICK_TOPICS):
                del seen[stamp]
                parts = decoded.pop(stamp)
                step_msg = parts[TOPIC_SERVO_STEP]
                yield ServoFrame(
                    stamp_ns=stamp,
                    image=_image(parts[TOPIC_IMAGE], stamp),
                    servo=servo_step_from_message(step_msg),
                    controlled_joints=tuple(step_msg.joint_names),
                )
        damage = getattr(scan, "damage", ())
        if damage:
            raise LogError(f"{path}: {damage[0].describe()}: a re-run needs every tick")
        if seen and scan.has_footer():
            stamp, topics = next(iter(seen.items()))
            missing = ", ".join(sorted(REQUIRED_TICK_TOPICS - topics))
            raise LogError(f"{scan.path}: the tick at {stamp} ns lacks {missing}")

