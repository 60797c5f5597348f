"""Expected failures surface as one-line LogErrors; foreign topics are ignored."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest
from logio_factories import METADATA
from mcap.well_known import MessageEncoding, SchemaEncoding
from mcap.writer import Writer
from test_logio_roundtrip import assert_same_tick

from avs_cli.errors import LogError, OutputError
from avs_cli.logio import msgs
from avs_cli.logio.convert import TOPICS, serialize_scenario, serialize_tick
from avs_cli.logio.mcap_sink import McapSink
from avs_cli.logio.reader import read_metadata, read_ticks


def test_the_constructor_does_not_create_the_file(tmp_path) -> None:
    McapSink(tmp_path / "never.mcap", METADATA)
    assert not (tmp_path / "never.mcap").exists()


def test_writing_outside_the_with_block_raises(tmp_path, make_tick) -> None:
    sink = McapSink(tmp_path / "a.mcap", METADATA)
    with pytest.raises(LogError, match="outside the sink's with block"):
        sink.write(make_tick(0))
    with sink:
        pass
    with pytest.raises(LogError, match="outside the sink's with block"):
        sink.write(make_tick(0))


def test_metadata_without_the_scenario_is_refused(tmp_path) -> None:
    with pytest.raises(LogError, match="lacks 'scenario_yaml'"):
        with McapSink(tmp_path / "a.mcap", {"avs_version": "0.1.0"}):
            pass


def test_metadata_values_must_be_strings(tmp_path) -> None:
    with pytest.raises(LogError, match="must map str to str"):
        with McapSink(tmp_path / "a.mcap", {**METADATA, "seed": 7}):  # type: ignore[dict-item]
            pass


def test_an_uncreatable_log_path_raises(tmp_path) -> None:
    with pytest.raises(OutputError, match="cannot create .*a.mcap: its folder .*missing_dir does not exist"):
        with McapSink(tmp_path / "missing_dir" / "a.mcap", METADATA):
            pass


def test_an_image_that_is_not_2d_uint8_is_refused(tmp_path, make_tick) -> None:
    tick = make_tick(0)
    with McapSink(tmp_path / "a.mcap", METADATA) as sink:
        with pytest.raises(LogError, match="2-D uint8"):
            sink.write(replace(tick, image=tick.image.astype(np.float32)))


def test_a_jacobian_with_the_wrong_column_count_is_refused(make_tick) -> None:
    tick = make_tick(0)
    bad = replace(tick, servo=replace(tick.servo, J_a_hat=np.zeros((4, 5))))
    with pytest.raises(LogError, match="J_a_hat must be 2-D with 6 columns"):
        serialize_tick(bad)


def test_reading_a_file_that_is_not_mcap_raises(tmp_path) -> None:
    path = tmp_path / "not.mcap"
    path.write_text("scenario: nope\n")
    with pytest.raises(LogError, match="not an MCAP file"):
        list(read_ticks(path))


def test_reading_a_missing_file_raises(tmp_path) -> None:
    with pytest.raises(LogError, match="cannot open log"):
        read_metadata(tmp_path / "absent.mcap")


def test_unknown_extra_topics_are_skipped(tmp_path, make_tick) -> None:
    path = tmp_path / "extra.mcap"
    ticks = [make_tick(k) for k in range(3)]
    with open(path, "wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2")
        channel = {}
        for topic, msgtype in {**TOPICS, "/diagnostics": msgs.STRING_TYPE}.items():
            schema = writer.register_schema(
                msgtype, SchemaEncoding.ROS2, msgs.SCHEMAS[msgtype].encode()
            )
            channel[topic] = writer.register_channel(topic, MessageEncoding.CDR, schema)
        for tick in ticks:
            extra = serialize_scenario("not a tick", tick.stamp_ns)
            for message in [extra, *serialize_tick(tick), extra]:
                topic = "/diagnostics" if message is extra else message.topic
                writer.add_message(
                    channel[topic], tick.stamp_ns, bytes(message.data), tick.stamp_ns
                )
        writer.finish()
    read = list(read_ticks(path))
    assert len(read) == 3
    for written, back in zip(ticks, read, strict=True):
        assert_same_tick(written, back)


def test_a_finished_log_with_an_incomplete_tick_raises(tmp_path, make_tick) -> None:
    path = tmp_path / "holes.mcap"
    tick = make_tick(0)
    with open(path, "wb") as f:
        writer = Writer(f)
        writer.start(profile="ros2")
        channel = {}
        for topic, msgtype in TOPICS.items():
            schema = writer.register_schema(
                msgtype, SchemaEncoding.ROS2, msgs.SCHEMAS[msgtype].encode()
            )
            channel[topic] = writer.register_channel(topic, MessageEncoding.CDR, schema)
        for message in serialize_tick(tick)[:-1]:  # no /truth/step
            writer.add_message(
                channel[message.topic], tick.stamp_ns, bytes(message.data), tick.stamp_ns
            )
        writer.finish()
    with pytest.raises(LogError, match="lacks /truth/step"):
        list(read_ticks(path))


def test_a_stamp_beyond_builtin_interfaces_time_is_refused(make_tick) -> None:
    with pytest.raises(LogError, match="does not fit builtin_interfaces/Time"):
        serialize_tick(replace(make_tick(0), stamp_ns=-1))
