"""The seam every log format plugs into: a context manager that takes one Tick at a time."""

from __future__ import annotations

from types import TracebackType
from typing import Protocol

from avs_cli.logio.records import Tick


class LogSink(Protocol):
    """A log being written. Entering it creates the log; leaving it always finishes it."""

    def __enter__(self) -> LogSink: ...

    def write(self, tick: Tick) -> None:
        """Append one control tick (all of its messages at ``tick.stamp_ns``)."""
        ...

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None: ...
