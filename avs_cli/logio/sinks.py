"""The log formats behind one table: format name → sink class and log file name.

``open_sink(fmt, out_dir, metadata)`` gives the sink of a format writing into ``out_dir``;
every sink takes the same Ticks and writes the same topics, stamps and messages.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Final, Literal

from avs_cli.errors import LogError
from avs_cli.logio.convert import Serialized
from avs_cli.logio.mcap_sink import McapSink
from avs_cli.logio.records import Scene
from avs_cli.logio.rosbag1_sink import Rosbag1Sink
from avs_cli.logio.rosbag2_sink import Rosbag2Sink, Storage
from avs_cli.logio.sink import LogSink

LogFormat = Literal["mcap", "rosbag2", "rosbag1"]

_Factory = Callable[[Path, Mapping[str, str], Storage, Scene | None, Sequence[Serialized]], LogSink]
#: Format → a factory (path, metadata, rosbag2 storage, scene, latched) → sink.
SINKS: Final[dict[str, _Factory]] = {
    "mcap": lambda path, metadata, storage, scene, latched: McapSink(
        path, metadata, scene=scene, latched=latched
    ),
    "rosbag2": lambda path, metadata, storage, scene, latched: Rosbag2Sink(
        path, metadata, storage, scene, latched
    ),
    "rosbag1": lambda path, metadata, storage, scene, latched: Rosbag1Sink(
        path, metadata, scene=scene, latched=latched
    ),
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
