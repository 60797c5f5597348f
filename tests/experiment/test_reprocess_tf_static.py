"""avs reprocess after a camera bump: every recorded /tf_static reaches the re-run log, at its
stamp and byte for byte, in every format (read back with the standard readers)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.highlevel import AnyReader
from testkit import PAPER, TINY

from avs_cli.errors import LogError
from avs_cli.experiment.reprocess import reprocess
from avs_cli.experiment.run import run_scenario
from avs_cli.experiment.scenario import load_scenario
from avs_cli.logio.convert import TOPIC_ROBOT_DESCRIPTION, TOPIC_TF_STATIC, Serialized, typestore
from avs_cli.logio.reader import read_metadata, read_scene_messages, read_ticks
from avs_cli.logio.records import FrameTransform, Scene
from avs_cli.logio.sinks import open_sink

#: TINY at 64x64 px (2 s, 61 ticks) with the camera knocked on its mount at 1 s
BUMPED = [
    *TINY,
    "camera.width_px=64",
    "camera.height_px=64",
    "faults=[{kind: camera_bump, translation_m: [0.003, 0.0, 0.0], rotation_deg: [0.0, 0.3, 0.0], at_s: 1.0}]",
]
#: id → the log options of the format
FORMATS = {
    "mcap": ["log.format=mcap"],
    "rosbag2-mcap": ["log.format=rosbag2", "log.storage=mcap"],
    "rosbag2-sqlite3": ["log.format=rosbag2", "log.storage=sqlite3"],
    "rosbag1": ["log.format=rosbag1"],
}


@pytest.fixture(scope="module")
def bumped_logs(tmp_path_factory):
    """format id → the live log of the bumped run in that format (made once each)."""
    made: dict[str, Path] = {}

    def make(fmt: str) -> Path:
        if fmt not in made:
            scenario = load_scenario(PAPER, [*BUMPED, *FORMATS[fmt]])
            out = tmp_path_factory.mktemp(f"bump-{fmt}") / "run"
            made[fmt] = run_scenario(scenario, out, figures=False, stop_on_signals=False).log_path
        return made[fmt]

    return make


def topic_messages(path: Path, topic: str) -> list[tuple[int, bytes]]:
    """(log time [ns], bytes) of every message on ``topic``, in log-time order, read with
    mcap's reader (an MCAP file) or rosbags' AnyReader (a bag)."""
    if path.is_file() and path.suffix == ".mcap":
        with open(path, "rb") as f:
            return [(m.log_time, bytes(m.data)) for _, _, m in make_reader(f).iter_messages(topics=[topic])]
    with AnyReader([path], default_typestore=typestore()) as reader:
        connections = [c for c in reader.connections if c.topic == topic]
        if not connections:
            return []
        return [(stamp, bytes(data)) for _, stamp, data in reader.messages(connections=connections)]


def mcap_file_order_log_times(path: Path) -> list[int]:
    """The log times of an MCAP file's messages in the order the file holds them."""
    with open(path, "rb") as f:
        return [m.log_time for _, _, m in make_reader(f).iter_messages(log_time_order=False)]


@pytest.mark.parametrize("fmt", list(FORMATS))
def test_the_rerun_log_of_a_bumped_run_carries_every_tf_static_at_its_stamp_byte_for_byte(
    fmt, bumped_logs, tmp_path
):
    log = bumped_logs(fmt)
    recorded = topic_messages(log, TOPIC_TF_STATIC)
    stamps = [t.stamp_ns for t in read_ticks(log)]
    bump_tick = int(np.ceil(1.0 / 0.033 - 1e-9))  # at_s: 1.0, the first tick at or after it
    assert [stamp for stamp, _ in recorded] == [stamps[0], stamps[bump_tick]]  # the mount, then the bump's
    assert recorded[0][1] != recorded[1][1]
    result = reprocess(log, out_dir=tmp_path / "rp", figure=False)
    assert result.log_path is not None
    assert topic_messages(result.log_path, TOPIC_TF_STATIC) == recorded
    assert topic_messages(result.log_path, TOPIC_ROBOT_DESCRIPTION) == topic_messages(log, TOPIC_ROBOT_DESCRIPTION)
    assert len(topic_messages(result.log_path, TOPIC_ROBOT_DESCRIPTION)) == 1


def test_the_bumps_tf_static_is_written_among_the_ticks_in_time_order(bumped_logs, tmp_path):
    result = reprocess(bumped_logs("mcap"), out_dir=tmp_path / "rp", figure=False)
    assert result.log_path is not None
    times = mcap_file_order_log_times(result.log_path)
    assert times == sorted(times)


def test_an_unchanged_rerun_of_a_bumped_run_is_identical(bumped_logs, tmp_path):
    assert reprocess(bumped_logs("mcap"), out_dir=tmp_path / "rp", figure=False).identical


def test_the_reader_gives_every_tf_static_and_the_first_robot_description_in_time_order(bumped_logs):
    for fmt in FORMATS:
        messages = read_scene_messages(bumped_logs(fmt))
        assert [m.topic for m in messages] == [TOPIC_TF_STATIC, TOPIC_ROBOT_DESCRIPTION, TOPIC_TF_STATIC], fmt
        assert [m.stamp_ns for m in messages] == sorted(m.stamp_ns for m in messages), fmt


def _latched_sink_log(tmp_path: Path, source: Path, latched: list[Serialized], n_ticks: int) -> Path:
    path = tmp_path / "copy.mcap"
    with open_sink("mcap", path, read_metadata(source), latched=latched) as sink:
        for k, tick in enumerate(read_ticks(source)):
            if k == n_ticks:
                break
            sink.write(tick)
    return path


def test_a_later_latched_tf_static_past_the_last_tick_is_written_when_the_log_is_finished(
    bumped_logs, tmp_path
):
    source = bumped_logs("mcap")
    latched = list(read_scene_messages(source))
    path = _latched_sink_log(tmp_path, source, latched, n_ticks=3)  # stops before the bump
    expected = [(m.stamp_ns, bytes(m.data)) for m in latched if m.topic == TOPIC_TF_STATIC]
    assert topic_messages(path, TOPIC_TF_STATIC) == expected


def test_a_second_latched_robot_description_is_refused(bumped_logs, tmp_path):
    description = next(m for m in read_scene_messages(bumped_logs("mcap")) if m.topic == TOPIC_ROBOT_DESCRIPTION)
    with pytest.raises(LogError, match="more than one latched /robot_description"):
        open_sink("mcap", tmp_path / "x.mcap", {"scenario_yaml": ""}, latched=[description, description])


def test_a_log_with_its_own_scene_and_copied_tf_static_still_refuses_a_new_one(bumped_logs, tmp_path):
    latched = [m for m in read_scene_messages(bumped_logs("mcap")) if m.topic == TOPIC_TF_STATIC]
    scene = Scene(static_transforms=(FrameTransform("world", "base_link", np.eye(4)),))
    metadata = read_metadata(bumped_logs("mcap"))
    with open_sink("mcap", tmp_path / "x.mcap", metadata, scene=scene, latched=latched) as sink:
        with pytest.raises(LogError, match="no /tf_static of this log's own"):
            sink.write_static_transforms(scene.static_transforms, 0)


def test_a_killed_runs_mcap_without_its_summary_gives_the_same_scene_messages_by_a_scan(bumped_logs, tmp_path):
    log = bumped_logs("mcap")
    data = log.read_bytes()
    magic_bytes, footer_body_bytes = 8, 8 + 8 + 4
    summary_start = int.from_bytes(data[-magic_bytes - footer_body_bytes :][:8], "little")
    assert 0 < summary_start < len(data)
    cut = tmp_path / "log.mcap"
    cut.write_bytes(data[:summary_start])  # the data section only: no summary, no footer
    assert read_scene_messages(cut) == read_scene_messages(log)
    assert len(read_scene_messages(cut)) == 3
