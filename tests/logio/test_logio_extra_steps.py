"""Extra ServoStep topics and byte-for-byte copies, in every format; our MCAP writer's files.

A re-run log holds the recorded ticks unchanged plus the re-run's steps on another topic:
the sinks' ``write_recorded`` and ``write_step``, read back by ``read_ticks`` / ``read_steps``.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from logio_factories import METADATA, VARIANTS, build_tick, write_every_variant
from mcap.reader import make_reader
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer
from mcap_ros2.decoder import DecoderFactory
from test_logio_roundtrip import assert_same_tick, assert_same_value

from avs_cli.errors import LogError
from avs_cli.logio.convert import ONCE_TOPICS, TICK_TOPICS
from avs_cli.logio.mcap_sink import McapSink
from avs_cli.logio.reader import read_recorded_ticks, read_steps, read_ticks, summarize
from avs_cli.logio.sinks import open_sink

TICKS = 6
EXTRA = "/rerun/step"


@pytest.fixture(scope="module")
def ticks():
    rng = np.random.default_rng(5)
    return [build_tick(k, rng, shape=(40, 56)) for k in range(TICKS)]


@pytest.fixture(scope="module")
def other_steps(ticks):
    rng = np.random.default_rng(6)
    return [build_tick(t.servo.step, rng, shape=(4, 4)).servo for t in ticks]


@pytest.fixture(scope="module")
def originals(tmp_path_factory, ticks) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("originals")
    return write_every_variant(folder, ticks)


@pytest.fixture(scope="module")
def copies(tmp_path_factory, originals, other_steps) -> dict[str, Path]:
    """Each original copied with write_recorded, plus other_steps on EXTRA."""
    folder = tmp_path_factory.mktemp("copies")
    paths = {}
    for variant, (fmt, storage, name) in VARIANTS.items():
        paths[variant] = folder / name
        with open_sink(fmt, paths[variant], METADATA, storage) as sink:
            for recorded, step in zip(read_recorded_ticks(originals[variant]), other_steps, strict=True):
                sink.write_recorded(recorded.messages)
                sink.write_step(EXTRA, recorded.tick, step)
    return paths


@pytest.mark.parametrize("variant", VARIANTS)
def test_a_copied_log_reads_back_the_recorded_ticks_unchanged(copies, ticks, variant):
    read = list(read_ticks(copies[variant]))
    assert len(read) == TICKS
    for written, back in zip(ticks, read, strict=True):
        assert_same_tick(written, back)


@pytest.mark.parametrize("variant", VARIANTS)
def test_a_copied_log_holds_the_recorded_message_bytes_unchanged(originals, copies, variant):
    def raw(path: Path) -> list[tuple[str, int, bytes]]:
        return [
            (m.topic, m.stamp_ns, bytes(m.data))
            for recorded in read_recorded_ticks(path)
            for m in recorded.messages
        ]

    original = raw(originals[variant])
    assert {topic for topic, _, _ in original} >= {"/camera/image", "/tf", "/avs/step"}
    assert raw(copies[variant]) == original


@pytest.mark.parametrize("variant", VARIANTS)
def test_the_extra_step_topic_reads_back_every_step_at_its_tick_stamp(copies, ticks, other_steps, variant):
    read = list(read_steps(copies[variant], EXTRA))
    assert [stamp for stamp, _ in read] == [t.stamp_ns for t in ticks]
    for written, (_, back) in zip(other_steps, read, strict=True):
        assert_same_value("step", written, back)
    assert summarize(copies[variant]).count(EXTRA) == TICKS
    assert summarize(copies[variant]).count("/avs/scenario") == 1


@pytest.mark.parametrize("variant", VARIANTS)
def test_a_log_without_the_extra_topic_yields_no_steps(originals, variant):
    assert list(read_steps(originals[variant], EXTRA)) == []


def test_reading_steps_from_a_topic_of_another_type_is_a_log_error(originals):
    with pytest.raises(LogError, match="/camera/image has type"):
        list(read_steps(originals["mcap"], "/camera/image"))


def test_mcap_ros2_decodes_the_extra_step_topic(copies):
    with open(copies["mcap"], "rb") as f:
        decoded = [
            (channel.topic, message.log_time, ros_msg.step)
            for _, channel, message, ros_msg in make_reader(
                f, decoder_factories=[DecoderFactory()]
            ).iter_decoded_messages(topics=[EXTRA])
        ]
    assert [step for _, _, step in decoded] == list(range(TICKS))


def test_our_mcap_files_pass_the_mcap_readers_crc_and_index_checks(originals, ticks):
    path = originals["mcap"]
    with open(path, "rb") as f:
        records = list(StreamReader(f, validate_crcs=True).records)
        f.seek(0)
        reader = make_reader(f)
        summary = reader.get_summary()
        indexed = [(c.topic, m.log_time) for _, c, m in reader.iter_messages(log_time_order=False)]
    assert summary is not None and summary.statistics is not None
    stats = summary.statistics
    assert stats.message_count == len(indexed) == len(ONCE_TOPICS) + len(TICK_TOPICS) * TICKS
    assert stats.chunk_count == len(summary.chunk_indexes) >= 1
    assert (stats.message_start_time, stats.message_end_time) == (ticks[0].stamp_ns, ticks[-1].stamp_ns)
    assert [m.name for m in summary.metadata_indexes] == ["avs"]
    assert len(records) > 0



@pytest.mark.parametrize("compression", [CompressionType.NONE, CompressionType.LZ4, CompressionType.ZSTD])
def test_the_reader_reads_chunks_of_every_mcap_compression(originals, ticks, tmp_path, compression):
    path = tmp_path / f"{compression.name}.mcap"
    with open(originals["mcap"], "rb") as src, open(path, "wb") as dst:
        source = make_reader(src)
        writer = Writer(dst, compression=compression)
        writer.start(profile="ros2")
        channels: dict[int, int] = {}
        for schema, channel, message in source.iter_messages():
            if channel.id not in channels:
                schema_id = writer.register_schema(schema.name, schema.encoding, schema.data)
                channels[channel.id] = writer.register_channel(channel.topic, channel.message_encoding, schema_id)
            writer.add_message(channels[channel.id], message.log_time, message.data, message.publish_time)
        writer.finish()
    read = list(read_ticks(path))
    assert len(read) == TICKS
    for written, back in zip(ticks, read, strict=True):
        assert_same_tick(written, back)


def test_the_mcap_sink_exposes_the_libraries_chunk_size_and_compression(tmp_path, ticks):
    for compression in ("zstd", "lz4", "none"):
        path = tmp_path / f"{compression}.mcap"
        with McapSink(path, METADATA, chunk_size_bytes=4096, compression=compression) as sink:
            for tick in ticks:
                sink.write(tick)
        with open(path, "rb") as f:
            reader = make_reader(f)
            summary = reader.get_summary()
            assert {c.compression for c in summary.chunk_indexes} == {"" if compression == "none" else compression}
            assert summary.statistics.chunk_count >= TICKS  # a 40x56 image alone fills 4 KiB nearly
        assert [t.servo.step for t in read_ticks(path)] == list(range(TICKS))


def test_the_mcap_sink_refuses_an_unknown_compression(tmp_path):
    with pytest.raises(LogError, match="unknown MCAP compression 'brotli'"):
        McapSink(tmp_path / "x.mcap", METADATA, compression="brotli")

