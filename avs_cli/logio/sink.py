"""The seam every log format plugs into: a context manager that takes one Tick at a time."""

from __future__ import annotations

from collections.abc import Iterable
from types import TracebackType
from typing import Protocol

from avs_cli.core.records import ServoStep
from avs_cli.logio.convert import Serialized
from avs_cli.logio.records import Tick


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

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None: ...
