"""The three log formats (MCAP, ROS 2 bag, ROS 1 bag): same topics, stamps and messages.

Each format is written from the same synthetic ticks and read back with the project's reader
and with rosbags' AnyReader directly; the ROS 1 bag also with the original ROS 1 ``rosbag``
package when the system Python has it (Debian's python3-rosbag).
"""

from __future__ import annotations

import json
import subprocess
import textwrap
from dataclasses import fields, is_dataclass
from pathlib import Path
from typing import Any, get_args

import lz4.frame
import numpy as np
import pytest
import yaml
from logio_factories import METADATA, SCENARIO_YAML, VARIANTS, build_tick, write_every_variant
from rosbags.highlevel import AnyReader
from test_logio_roundtrip import assert_same_tick

from avs_cli.errors import LogError, OutputError
from avs_cli.experiment.scenario import LogModel
from avs_cli.logio import msgs
from avs_cli.logio.convert import ONCE_TOPICS, TOPICS, deserialize, typestore
from avs_cli.logio.reader import (
    is_truncated,
    log_format,
    read_metadata,
    read_scenario_yaml,
    read_ticks,
    summarize,
)
from avs_cli.logio.rosbag1_sink import roslz4_compress
from avs_cli.logio.sinks import LOG_NAMES, SINKS, open_sink

TICKS = 8
SYSTEM_PYTHON = "/usr/bin/python3"


@pytest.fixture(scope="module")
def ticks():
    rng = np.random.default_rng(11)
    return [build_tick(k, rng, shape=(40, 56)) for k in range(TICKS)]


@pytest.fixture(scope="module")
def logs(tmp_path_factory, ticks) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("formats")
    return write_every_variant(folder, ticks)


def plain(message: Any) -> Any:
    """A decoded message as nested lists/dicts, without ROS 1's Header.seq, field names in
    lower case (ROS 1's CameraInfo spells D, K, R, P)."""
    if is_dataclass(message):
        return {
            f.name.lower(): plain(getattr(message, f.name))
            for f in fields(message)
            if f.name not in {"seq", "__msgtype__"}
        }
    if isinstance(message, np.ndarray):
        return message.tolist()
    if isinstance(message, list):
        return [plain(m) for m in message]
    return message


def anyreader_messages(path: Path) -> list[tuple[str, int, Any]]:
    with AnyReader([path], default_typestore=typestore()) as reader:
        return [
            (connection.topic, stamp, plain(reader.deserialize(data, connection.msgtype)))
            for connection, stamp, data in reader.messages()
        ]


def mcap_messages(path: Path) -> list[tuple[str, int, Any]]:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return [
            (channel.topic, message.log_time, plain(deserialize(message.data, schema.name)))
            for schema, channel, message in make_reader(f).iter_messages(log_time_order=True)
        ]


@pytest.mark.parametrize("variant", VARIANTS)
def test_every_format_round_trips_every_tick_through_the_project_reader(logs, ticks, variant):
    read = list(read_ticks(logs[variant]))
    assert len(read) == len(ticks)
    for written, back in zip(ticks, read, strict=True):
        assert_same_tick(written, back)


@pytest.mark.parametrize("variant", VARIANTS)
def test_every_format_is_recognised_and_summarised_the_same(logs, ticks, variant):
    fmt = VARIANTS[variant][0]
    assert log_format(logs[variant]) == fmt
    summary = summarize(logs[variant])
    assert summary.format == fmt and not summary.truncated and not is_truncated(logs[variant])
    assert (summary.start_ns, summary.end_ns) == (ticks[0].stamp_ns, ticks[-1].stamp_ns)
    assert {t.topic: (t.msgtype, t.message_count) for t in summary.topics} == {
        topic: (msgtype, 1 if topic in ONCE_TOPICS else TICKS)
        for topic, msgtype in TOPICS.items()
    }


@pytest.mark.parametrize("variant", VARIANTS)
def test_every_format_carries_the_scenario_as_its_first_message(logs, ticks, variant):
    assert read_scenario_yaml(logs[variant]) == SCENARIO_YAML
    first_topic, first_stamp, first = mcap_or_bag_messages(logs[variant])[0]
    assert (first_topic, first_stamp, first["data"]) == ("/avs/scenario", ticks[0].stamp_ns, SCENARIO_YAML)


def mcap_or_bag_messages(path: Path) -> list[tuple[str, int, Any]]:
    return mcap_messages(path) if path.suffix == ".mcap" else anyreader_messages(path)


@pytest.mark.parametrize("variant", ["rosbag2-mcap", "rosbag2-sqlite3", "rosbag1"])
def test_rosbags_reads_the_same_messages_from_each_bag_as_from_the_mcap(logs, variant):
    assert anyreader_messages(logs[variant]) == mcap_messages(logs["mcap"])


@pytest.mark.parametrize("variant", ["rosbag2-mcap", "rosbag2-sqlite3"])
def test_the_ros2_bag_keeps_the_run_metadata_in_custom_data(logs, variant):
    assert read_metadata(logs[variant]) == METADATA


@pytest.mark.parametrize("variant", ["rosbag2-mcap", "rosbag2-sqlite3"])
def test_the_ros2_bag_metadata_is_version_8_with_qos_as_a_string_for_humble(logs, variant):
    # Version 9 writes offered_qos_profiles as a YAML list; Humble's parser wants a string.
    info = yaml.safe_load((logs[variant] / "metadata.yaml").read_text())
    info = info["rosbag2_bagfile_information"]
    assert info["version"] == 8
    assert info["storage_identifier"] == VARIANTS[variant][1]
    for entry in info["topics_with_message_count"]:
        qos_text = entry["topic_metadata"]["offered_qos_profiles"]
        assert isinstance(qos_text, str)
        (profile,) = yaml.safe_load(qos_text)
        assert profile["reliability"] == 1  # reliable
        expected_durability = 1 if entry["topic_metadata"]["name"] in ONCE_TOPICS else 2  # transient local
        assert profile["durability"] == expected_durability


def test_the_ros2_bag_embeds_the_same_schemas_as_the_mcap(logs):
    with AnyReader([logs["rosbag2-mcap"]]) as reader:
        assert {c.topic: c.msgdef.data for c in reader.connections} == {
            topic: msgs.SCHEMAS[msgtype] for topic, msgtype in TOPICS.items()
        }


#: md5sums ``rosmsg md5`` prints for the standard types on Noetic.
NOETIC_MD5 = {
    "sensor_msgs/msg/Image": "060021388200f6f0f447d0fcd9c64743",
    "sensor_msgs/msg/JointState": "3066dcd76a6cfaef579bd0f34173e9fd",
    "tf2_msgs/msg/TFMessage": "94810edda583a504dfda3829e70d7eec",
    "std_msgs/msg/String": "992ce8a1687cec8c8bd883ec73ca41d1",
    "sensor_msgs/msg/CameraInfo": "c9a58c1b0b154e0e6da7578cb991d214",
    "visualization_msgs/msg/ImageMarker": "1de93c67ec8858b831025a08fbf1b35c",
}


def test_the_ros1_bag_uses_noetic_definitions_and_canonical_md5sums(logs):
    with AnyReader([logs["rosbag1"]]) as reader:
        digests = {c.msgtype: c.digest for c in reader.connections}
        definitions = {c.msgtype: c.msgdef.data for c in reader.connections}
        steps = [
            reader.deserialize(data, c.msgtype)
            for c, _, data in reader.messages()
            if c.topic == "/avs/step"
        ]
    assert {k: digests[k] for k in NOETIC_MD5} == NOETIC_MD5
    assert "uint32 seq" in definitions["avs_msgs/msg/ServoStep"]  # Noetic's Header
    assert [s.header.seq for s in steps] == list(range(TICKS))


def lz4_frame_flags(path: Path) -> int:
    """The FLG byte of the first lz4 chunk's frame in a ROS 1 bag."""
    data = path.read_bytes()
    start = data.index(lz4.frame.compress(b"")[:4], 4096)  # lz4 frame magic after the header
    return data[start + 4]


def test_ros1_chunks_use_the_lz4_frame_roslz4_reads(logs):
    # roslz4 refuses linked blocks, a stored content size and a missing content checksum,
    # which are lz4.frame's (and so rosbags') defaults.
    flags = lz4_frame_flags(logs["rosbag1"])
    assert flags >> 6 == 0b01  # frame version
    assert flags & 0b0010_0000  # blocks independent
    assert not flags & 0b0001_0000  # no block checksums
    assert not flags & 0b0000_1000  # no content size
    assert flags & 0b0000_0100  # content checksum


def test_roslz4_frames_decompress_with_lz4():
    payload = bytes(range(256)) * 5000
    assert lz4.frame.decompress(roslz4_compress(payload)) == payload


def test_the_sink_table_covers_every_format_the_scenario_allows():
    formats = set(get_args(LogModel.model_fields["format"].annotation))
    assert set(SINKS) == formats == set(LOG_NAMES)


@pytest.mark.parametrize("variant", VARIANTS)
def test_a_sink_never_overwrites_an_existing_log(tmp_path, make_tick, variant):
    fmt, storage, name = VARIANTS[variant]
    with open_sink(fmt, tmp_path / name, METADATA, storage) as sink:
        for k in range(3):
            sink.write(make_tick(k))
    with pytest.raises(OutputError, match="exists .*does not overwrite it"):
        with open_sink(fmt, tmp_path / name, METADATA, storage) as sink:
            sink.write(make_tick(0))
    assert len(list(read_ticks(tmp_path / name))) == 3


def test_a_bag_sink_does_not_touch_a_folder_of_other_files(tmp_path):
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "notes.txt").write_text("keep me")
    with pytest.raises(OutputError, match="exists"):
        with open_sink("rosbag2", tmp_path / "results", METADATA):
            pass
    assert (tmp_path / "results" / "notes.txt").read_text() == "keep me"


@pytest.mark.parametrize("variant", ["rosbag2-mcap", "rosbag2-sqlite3", "rosbag1"])
def test_a_bag_without_ticks_is_finished_and_carries_its_scenario(tmp_path, variant):
    fmt, storage, name = VARIANTS[variant]
    with open_sink(fmt, tmp_path / name, METADATA, storage):
        pass
    assert list(read_ticks(tmp_path / name)) == []
    assert read_scenario_yaml(tmp_path / name) == SCENARIO_YAML


def test_a_bag_sink_needs_the_scenario_in_its_metadata(tmp_path):
    with pytest.raises(LogError, match="lacks 'scenario_yaml'"):
        with open_sink("rosbag1", tmp_path / "x.bag", {"avs_version": "0"}):
            pass


def test_an_unfinished_ros2_bag_is_read_through_its_mcap_storage(logs, tmp_path, ticks):
    # A killed run leaves the storage file without metadata.yaml.
    folder = tmp_path / "killed_rosbag2"
    folder.mkdir()
    storage = next(logs["rosbag2-mcap"].glob("*.mcap"))
    cut = storage.stat().st_size - 200  # lose the summary and footer
    (folder / storage.name).write_bytes(storage.read_bytes()[:cut])
    assert is_truncated(folder)
    assert read_scenario_yaml(folder) == SCENARIO_YAML
    assert summarize(folder).truncated


ROSBAG1_READER = textwrap.dedent(
    """
    import hashlib, json, sys
    import rosbag
    bag = rosbag.Bag(sys.argv[1])
    info = bag.get_type_and_topic_info()
    out = {"topics": {t: [i.msg_type, i.message_count] for t, i in info.topics.items()},
           "md5": dict(info.msg_types),
           "compression": bag.get_compression_info().compression,
           "stamps": [], "seq": [], "image_md5": [], "scenario": None}
    for topic, msg, stamp in bag.read_messages():
        if topic == "/avs/scenario":
            out["scenario"] = msg.data
        elif topic == "/camera/image":
            out["stamps"].append(stamp.to_nsec())
            out["seq"].append(msg.header.seq)
            out["image_md5"].append(hashlib.md5(msg.data).hexdigest())
    print(json.dumps(out))
    """
)


def test_the_original_ros1_rosbag_package_reads_the_bag(logs, ticks):
    import hashlib

    probe = subprocess.run(
        [SYSTEM_PYTHON, "-c", "import rosbag, roslz4"], capture_output=True, text=True
    ) if Path(SYSTEM_PYTHON).exists() else None
    if probe is None or probe.returncode != 0:
        pytest.skip("ROS 1 rosbag is not importable by the system Python (apt-get install python3-rosbag)")
    done = subprocess.run(
        [SYSTEM_PYTHON, "-c", ROSBAG1_READER, str(logs["rosbag1"])],
        capture_output=True, text=True, timeout=60,
    )
    assert done.returncode == 0, done.stderr
    out = json.loads(done.stdout)
    assert out["compression"] == "lz4"
    assert out["topics"] == {
        topic: [msgtype.replace("/msg/", "/"), 1 if topic in ONCE_TOPICS else TICKS]
        for topic, msgtype in TOPICS.items()
    }
    assert {
        k.replace("/", "/msg/", 1): v for k, v in out["md5"].items() if not k.startswith(("avs", "foxglove"))
    } == NOETIC_MD5
    assert out["scenario"] == SCENARIO_YAML
    assert out["stamps"] == [t.stamp_ns for t in ticks]
    assert out["seq"] == list(range(TICKS))
    assert out["image_md5"] == [hashlib.md5(t.image.tobytes()).hexdigest() for t in ticks]
