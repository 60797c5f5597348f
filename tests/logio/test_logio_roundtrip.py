"""Write → read round trips: every field of every tick comes back exactly."""

from __future__ import annotations

from dataclasses import fields

import numpy as np
import pytest
from logio_factories import METADATA, SCENARIO_YAML

from avs_cli.logio.convert import ONCE_TOPICS, TICK_TOPICS, TOPICS
from avs_cli.logio.mcap_sink import McapSink
from avs_cli.logio.reader import is_truncated, read_scenario_yaml, read_ticks, summarize
from avs_cli.logio.records import Tick


def assert_same_value(name: str, written: object, read: object) -> None:
    if isinstance(written, np.ndarray):
        read_array = np.asarray(read)
        assert read_array.shape == written.shape, name
        assert read_array.dtype.kind == written.dtype.kind, name
        np.testing.assert_array_equal(read_array, written, err_msg=name, strict=False)
    elif hasattr(written, "__dataclass_fields__"):
        for field in fields(written):  # type: ignore[arg-type]
            assert_same_value(
                f"{name}.{field.name}", getattr(written, field.name), getattr(read, field.name)
            )
    else:
        assert read == written, name
        assert type(read) is type(written), name


def assert_same_tick(written: Tick, read: Tick) -> None:
    assert_same_value("tick", written, read)


def test_every_field_of_every_tick_round_trips_exactly(write_log) -> None:
    path, ticks = write_log(12)
    read = list(read_ticks(path))
    assert len(read) == len(ticks)
    for written, back in zip(ticks, read, strict=True):
        assert_same_tick(written, back)


def test_images_round_trip_bit_exact_at_512_by_512(write_log) -> None:
    path, ticks = write_log(5, shape=(512, 512), noise_image=True)
    for written, back in zip(ticks, read_ticks(path), strict=True):
        assert back.image.dtype == np.uint8
        assert back.image.tobytes() == written.image.tobytes()


def test_floats_round_trip_bit_exact_including_nan_and_inf(tmp_path, make_tick) -> None:
    tick = make_tick(0)
    tick.servo.J_a_hat[0, :3] = [np.nan, np.inf, -0.0]
    with McapSink(tmp_path / "nan.mcap", METADATA) as sink:
        sink.write(tick)
    (back,) = read_ticks(tmp_path / "nan.mcap")
    assert back.servo.J_a_hat.tobytes() == tick.servo.J_a_hat.tobytes()


def test_non_square_images_keep_rows_and_columns(write_log) -> None:
    path, ticks = write_log(2, shape=(30, 70))
    assert [t.image.shape for t in read_ticks(path)] == [(30, 70), (30, 70)]


def test_ticks_without_tracked_points_round_trip(write_log) -> None:
    path, ticks = write_log(2, n_points=0)
    for written, back in zip(ticks, read_ticks(path), strict=True):
        assert_same_tick(written, back)


def test_a_log_without_ticks_is_finished_and_carries_its_scenario(tmp_path) -> None:
    path = tmp_path / "empty.mcap"
    with McapSink(path, METADATA):
        pass
    assert list(read_ticks(path)) == []
    assert not is_truncated(path)
    assert read_scenario_yaml(path) == SCENARIO_YAML
    assert summarize(path).count("/avs/scenario") == 1


@pytest.mark.parametrize("count", [1, 4, 30])
def test_summary_counts_one_message_per_tick_topic_per_tick(write_log, count) -> None:
    path, ticks = write_log(count)
    summary = summarize(path)
    assert not summary.truncated
    assert summary.start_ns == ticks[0].stamp_ns
    assert summary.end_ns == ticks[-1].stamp_ns
    assert {t.topic: t.message_count for t in summary.topics} == {
        topic: 1 if topic in ONCE_TOPICS else count for topic in TOPICS
    }
    assert summary.message_count == len(ONCE_TOPICS) + len(TICK_TOPICS) * count
