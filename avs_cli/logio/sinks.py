"""The log formats behind one table: format name → sink class and log file name.

``open_sink(fmt, out_dir, metadata)`` gives the sink of a format writing into ``out_dir``;
every sink takes the same Ticks and writes the same topics, stamps and messages.
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Final, Literal

from avs_cli.errors import LogError
from avs_cli.logio.convert import Serialized
from avs_cli.logio.mcap_sink import McapSink
from avs_cli.logio.records import FrameTransform, Scene, ServoStep, Tick
from avs_cli.logio.sink import LogSink

if TYPE_CHECKING:
    from avs_cli.logio.rosbag2_sink import Storage

LogFormat = Literal["mcap", "rosbag2", "rosbag1"]

_Factory = Callable[[Path, Mapping[str, str], "Storage", Scene | None, Sequence[Serialized]], LogSink]


def _rosbag2(path: Path, metadata: Mapping[str, str], storage: Storage, scene: Scene | None,
             latched: Sequence[Serialized]) -> LogSink:
    # the bag writers load with their format only: rosbags' ROS 2 writer and its YAML are
    # ~0.04 s of every run's import otherwise (of the workers' server's, on a batch's critical path)
    from avs_cli.logio.rosbag2_sink import Rosbag2Sink

    return Rosbag2Sink(path, metadata, storage, scene, latched)


def _rosbag1(path: Path, metadata: Mapping[str, str], storage: Storage, scene: Scene | None,
             latched: Sequence[Serialized]) -> LogSink:
    from avs_cli.logio.rosbag1_sink import Rosbag1Sink

    return Rosbag1Sink(path, metadata, scene=scene, latched=latched)


#: Format → a factory (path, metadata, rosbag2 storage, scene, latched) → sink.
SINKS: Final[dict[str, _Factory]] = {
    "mcap": lambda path, metadata, storage, scene, latched: McapSink(
        path, metadata, scene=scene, latched=latched
    ),
    "rosbag2": _rosbag2,
    "rosbag1": _rosbag1,
}
#: Format → the log's name inside a run's output folder (rosbag2: a directory).
LOG_NAMES: Final[dict[str, str]] = {
    "mcap": "log.mcap",
    "rosbag2": "log_rosbag2",
    "rosbag1": "log.bag",
}


def log_path(fmt: LogFormat, out_dir: Path) -> Path:
    """Where a run writing ``fmt`` puts its log in ``out_dir``."""
    if fmt not in LOG_NAMES:
        raise LogError(f"unknown log format {fmt!r}; expected one of {', '.join(LOG_NAMES)}")
    return Path(out_dir) / LOG_NAMES[fmt]


def open_sink(
    fmt: LogFormat,
    path: Path,
    metadata: Mapping[str, str],
    storage: Storage = "mcap",
    scene: Scene | None = None,
    latched: Sequence[Serialized] = (),
) -> LogSink:
    """The (not yet entered) sink writing ``fmt`` to ``path``; ``scene``: what the log
    carries for viewers (see :class:`~avs_cli.logio.records.Scene`); ``latched``: /tf_static
    and /robot_description copied from another log of the format (see
    :class:`~avs_cli.logio.sink.SinkBase`)."""
    if fmt not in SINKS:
        raise LogError(f"unknown log format {fmt!r}; expected one of {', '.join(SINKS)}")
    return SINKS[fmt](Path(path), metadata, storage, scene, latched)


class DiscardSink:
    """A :class:`~avs_cli.logio.sink.LogSink` that writes nothing: the sink of a run whose log
    nobody keeps (``avs batch --no-logs``, ``avs study``), which then skips serializing and
    compressing every tick. At 512 x 512 that is 0.5 ms of a 3.8 ms tick, and 3 ms with camera
    noise (noisy images hardly compress: 89 KiB per tick against 2.4 KiB)."""

    def __enter__(self) -> DiscardSink:
        return self

    def write(self, tick: Tick) -> None:
        pass

    def write_step(self, topic: str, tick: Tick, step: ServoStep) -> None:
        pass

    def write_recorded(self, messages: Iterable[Serialized]) -> None:
        pass

    def write_static_transforms(self, transforms: Sequence[FrameTransform], stamp_ns: int) -> None:
        pass

    def __exit__(self, *exc_info: object) -> None:
        return None
