"""rosbags-convert (the rosbags command) converts avs logs between the formats, and avs reads
the converted logs back tick for tick."""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from logio_factories import build_tick, write_every_variant
from test_logio_roundtrip import assert_same_tick

from avs_cli.logio.reader import read_ticks

CONVERT = shutil.which("rosbags-convert") or str(Path(sys.executable).with_name("rosbags-convert"))
pytestmark = pytest.mark.skipif(not Path(CONVERT).exists(), reason="rosbags-convert is not installed")


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    rng = np.random.default_rng(9)
    ticks = [build_tick(k, rng, shape=(40, 56)) for k in range(5)]
    return ticks, write_every_variant(tmp_path_factory.mktemp("convert"), ticks)


@pytest.mark.parametrize(("source", "destination"), [("rosbag1", "ros2"), ("mcap", "ros1.bag")])
def test_rosbags_convert_turns_an_avs_log_into_the_other_ros_format(logs, tmp_path, source, destination):
    ticks, paths = logs
    out = tmp_path / destination
    subprocess.run(
        [CONVERT, "--src", str(paths[source]), "--dst", str(out)], check=True, capture_output=True, timeout=120
    )
    back = list(read_ticks(out))
    assert len(back) == len(ticks)
    for written, read in zip(ticks, back, strict=True):
        assert_same_tick(written, read)
