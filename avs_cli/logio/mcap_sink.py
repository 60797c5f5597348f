"""The MCAP log sink: one ROS 2 (CDR) MCAP file per run, readable by Foxglove and ROS tools.

Layout: header (profile ``ros2``), the metadata record ``avs`` (uncompressed, right after the
header, so even a file killed in its first second carries it), then zstd chunks holding the
schemas, channels, ``/avs/scenario`` and every tick's messages, then the summary and footer.
Topics and types: see :mod:`avs_cli.logio.convert`.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from types import TracebackType
from typing import IO, Final

from mcap.well_known import MessageEncoding, Profile, SchemaEncoding
from mcap.writer import CompressionType, Writer

from avs_cli.errors import LogError
from avs_cli.logio import msgs
from avs_cli.logio.convert import TOPICS, Serialized, serialize_scenario, serialize_tick, typestore
from avs_cli.logio.records import Tick

#: Name of the MCAP metadata record with the run's key/value metadata.
METADATA_NAME: Final = "avs"
#: Metadata key holding the fully resolved scenario YAML (also sent on /avs/scenario).
SCENARIO_YAML_KEY: Final = "scenario_yaml"
#: Uncompressed chunk size [bytes]. A chunk reaches the disk only when complete, so this is
#: what a killed run can lose: 1 MiB is ~4 ticks of 512x512 mono8, well under a second at 30 Hz.
CHUNK_SIZE_BYTES: Final = 1024 * 1024


class McapSink:
    """Writes ticks to an MCAP file; a context manager.

    The constructor only stores its arguments. ``__enter__`` creates the file and writes the
    header and the metadata; ``__exit__`` always finishes the file (summary, footer), also when
    the ``with`` block raised, so a failed run leaves a complete log up to where it stopped.

    ``metadata`` (str → str) must hold ``"scenario_yaml"``; it is written as the metadata
    record ``"avs"`` and its YAML as the first message on ``/avs/scenario``, stamped with the
    first tick's stamp (the run's start in simulated time; 0 if no tick is ever written).
    Every message's log time = publish time = header stamp = ``tick.stamp_ns``.
    """

    def __init__(self, path: str | Path, metadata: Mapping[str, str]) -> None:
        self._path = Path(path)
        self._metadata = dict(metadata)
        self._stream: IO[bytes] | None = None
        self._writer: Writer | None = None
        self._channel_ids: dict[str, int] = {}
        self._scenario_written = False
        self._sequence = 0

    def __enter__(self) -> McapSink:
        if self._writer is not None:
            raise LogError(f"McapSink for {self._path} is already open")
        for key, value in self._metadata.items():
            if not isinstance(key, str) or not isinstance(value, str):
                raise LogError(f"MCAP metadata must map str to str; {key!r} maps to {value!r}")
        if SCENARIO_YAML_KEY not in self._metadata:
            raise LogError(
                f"MCAP metadata lacks {SCENARIO_YAML_KEY!r}: a log must carry its scenario"
            )
        typestore()  # build the CDR code now, not in the first tick's time budget
        try:
            self._stream = open(self._path, "wb")  # noqa: SIM115 - closed in __exit__
        except OSError as error:
            raise LogError(f"cannot create log {self._path}: {error.strerror}") from error
        try:
            writer = Writer(
                self._stream, chunk_size=CHUNK_SIZE_BYTES, compression=CompressionType.ZSTD
            )
            writer.start(profile=Profile.ROS2)
            writer.add_metadata(METADATA_NAME, self._metadata)
            for topic, msgtype in TOPICS.items():
                schema_id = writer.register_schema(
                    msgtype, SchemaEncoding.ROS2, msgs.SCHEMAS[msgtype].encode()
                )
                self._channel_ids[topic] = writer.register_channel(
                    topic, MessageEncoding.CDR, schema_id
                )
            self._stream.flush()
        except OSError as error:
            self._stream.close()
            self._stream = None
            raise LogError(f"cannot write log {self._path}: {error.strerror}") from error
        self._writer = writer
        return self

    def write(self, tick: Tick) -> None:
        """Append one tick: image, joint states, TF, servo step and truth, all at its stamp."""
        if self._writer is None or self._stream is None:
            raise LogError(f"McapSink.write called outside the sink's with block ({self._path})")
        messages = serialize_tick(tick)
        if not self._scenario_written:
            self._write_scenario(tick.stamp_ns)
        for message in messages:
            self._add(message)
        self._sequence += 1
        # Push any completed chunk to the OS, so a SIGKILL cannot take it with the process.
        self._stream.flush()

    def __exit__(
        self,
        exc_type: type[BaseException] | None,
        exc: BaseException | None,
        traceback: TracebackType | None,
    ) -> None:
        if self._writer is None or self._stream is None:
            return
        try:
            if not self._scenario_written:
                self._write_scenario(0)
            self._writer.finish()
        except (OSError, LogError) as error:
            # Don't mask the error that ended the with block; report ours only if it's the first.
            if exc is None:
                raise LogError(f"cannot finish log {self._path}: {error}") from error
        finally:
            self._stream.close()
            self._writer = self._stream = None

    def _write_scenario(self, stamp_ns: int) -> None:
        self._scenario_written = True
        self._add(serialize_scenario(self._metadata[SCENARIO_YAML_KEY], stamp_ns))

    def _add(self, message: Serialized) -> None:
        assert self._writer is not None
        try:
            self._writer.add_message(
                channel_id=self._channel_ids[message.topic],
                log_time=message.stamp_ns,
                publish_time=message.stamp_ns,
                # A memoryview is fine here (it is only written), and saves copying the image.
                data=message.data,  # type: ignore[arg-type]
                sequence=self._sequence,
            )
        except OSError as error:
            raise LogError(f"cannot write log {self._path}: {error.strerror}") from error
