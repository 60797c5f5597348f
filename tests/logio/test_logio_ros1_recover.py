"""A ROS 1 bag whose writer was killed: read up to its last complete chunk, reindexed copy."""

from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np
import pytest
from logio_factories import METADATA, build_tick
from rosbags.highlevel import AnyReader

from avs_cli.errors import LogError
from avs_cli.logio import ros1_recover
from avs_cli.logio.reader import is_truncated, read_ticks, summarize
from avs_cli.logio.recover import recover_log
from avs_cli.logio.rosbag1_sink import Rosbag1Sink

TICKS = 100  # 25.6 KB noise images: a few 1 MiB chunks
SYSTEM_PYTHON = "/usr/bin/python3"


def killed_copy(finished: Path, killed: Path, keep_fraction: float) -> None:
    """What a killed writer leaves: the bag header still says index_pos = 0 (the writer sets
    it only when it closes) and the file ends somewhere in its chunks."""
    data = bytearray(finished.read_bytes())
    field = data.index(b"index_pos=") + len(b"index_pos=")
    data[field : field + 8] = bytes(8)
    killed.write_bytes(bytes(data[: int(len(data) * keep_fraction)]))


@pytest.fixture(scope="module")
def bags(tmp_path_factory):
    folder = tmp_path_factory.mktemp("ros1")
    rng = np.random.default_rng(3)
    ticks = [build_tick(k, rng, shape=(160, 160), noise_image=True) for k in range(TICKS)]
    finished = folder / "run.bag"
    with Rosbag1Sink(finished, METADATA) as sink:
        for tick in ticks:
            sink.write(tick)
    killed = folder / "killed.bag"
    killed_copy(finished, killed, 0.6)
    return ticks, finished, killed


def test_a_finished_bag_is_not_truncated_and_a_killed_one_is(bags):
    _, finished, killed = bags
    assert not is_truncated(finished) and not ros1_recover.is_unindexed(finished)
    assert is_truncated(killed) and summarize(killed).truncated


def test_a_killed_bag_yields_the_ticks_of_its_complete_chunks(bags):
    ticks, _, killed = bags
    read = list(read_ticks(killed))
    assert 0 < len(read) < TICKS
    for original, back in zip(ticks, read):
        assert back.stamp_ns == original.stamp_ns
        np.testing.assert_array_equal(back.image, original.image)
        np.testing.assert_array_equal(back.servo.J_a_hat, original.servo.J_a_hat)


def test_recover_writes_an_indexed_bag_that_rosbags_opens_with_the_same_ticks(bags, tmp_path):
    _, _, killed = bags
    fixed = tmp_path / "fixed.bag"
    recovered = recover_log(killed, fixed)
    assert recovered.messages > 0 and recovered.ticks == len(list(read_ticks(killed)))
    assert not is_truncated(fixed)
    with AnyReader([fixed]) as reader:
        topics = {c.topic for c in reader.connections}
    assert {"/camera/image", "/avs/step", "/avs/scenario"} <= topics
    assert [t.stamp_ns for t in read_ticks(fixed)] == [t.stamp_ns for t in read_ticks(killed)]


def test_recover_of_a_finished_bag_is_refused(bags, tmp_path):
    _, finished, _ = bags
    with pytest.raises(LogError, match="finished ROS 1 bag"):
        recover_log(finished, tmp_path / "x.bag")


def test_the_original_ros1_rosbag_reads_the_recovered_bag(bags, tmp_path):
    probe = subprocess.run([SYSTEM_PYTHON, "-c", "import rosbag, roslz4"], capture_output=True) \
        if Path(SYSTEM_PYTHON).exists() else None
    if probe is None or probe.returncode != 0:
        pytest.skip("the ROS 1 rosbag package (Debian python3-rosbag) is not installed")
    _, _, killed = bags
    fixed = tmp_path / "fixed.bag"
    recover_log(killed, fixed)
    code = (
        "import sys, rosbag\n"
        "bag = rosbag.Bag(sys.argv[1])\n"
        "n = sum(1 for _ in bag.read_messages(topics=['/camera/image']))\n"
        "print(n)\n"
    )
    done = subprocess.run([SYSTEM_PYTHON, "-c", code, str(fixed)], capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert int(done.stdout.strip()) == len(list(read_ticks(fixed)))
