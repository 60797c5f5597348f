"""rerun's own MCAP importer on an avs log: the camera becomes a Pinhole (from CameraInfo) in
the TF tree, the arm's geometry comes from /robot_description, /tf and /tf_static become
transforms. Skipped where the ``rerun`` command is missing."""

from __future__ import annotations

import re
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from testkit import PAPER, TINY

from avs_cli.experiment.run import run_scenario
from avs_cli.experiment.scenario import load_scenario

RERUN = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
pytestmark = pytest.mark.skipif(not Path(RERUN).exists(), reason="the rerun command is not installed")


@pytest.fixture(scope="module")
def entities(tmp_path_factory) -> dict[str, set[str]]:
    """entity path -> archetype:component names of the .rrd rerun converts the log into."""
    folder = tmp_path_factory.mktemp("rerun")
    log = run_scenario(load_scenario(PAPER, TINY), folder / "run", figures=False).log_path
    rrd = folder / "run.rrd"
    subprocess.run([RERUN, "mcap", "convert", str(log), "-o", str(rrd)], check=True, capture_output=True, timeout=300)
    printed = subprocess.run(
        [RERUN, "rrd", "print", str(rrd)], check=True, capture_output=True, text=True, timeout=300
    ).stdout
    found: dict[str, set[str]] = {}
    for entity, columns in re.findall(r" - (/\S+) - data columns: \[([^\]]*)\]", printed):
        found.setdefault(entity, set()).update(columns.split())
    return found


def test_rerun_turns_camera_info_into_a_pinhole_of_the_image_size(entities) -> None:
    assert {"Pinhole:image_from_camera", "Pinhole:resolution",
            "Pinhole:parent_frame"} <= entities["/camera/camera_info"]


def test_rerun_reads_the_image_and_its_optical_frame(entities) -> None:
    image = entities["/camera/image"]
    assert "CoordinateFrame:frame" in image
    # rerun's importer files every single-channel image (mono8 too) as a DepthImage, on
    # purpose since its February 2026 change "Fix mono8/mono16 image channel classification";
    # still so in 0.46.1: the image is there, its archetype is rerun's choice
    assert {"Image:buffer", "DepthImage:buffer"} & image


def test_rerun_builds_the_tf_tree_and_the_arm_from_the_urdf(entities) -> None:
    for topic in ("/tf", "/tf_static"):
        assert {"Transform3D:parent_frame", "Transform3D:child_frame", "Transform3D:quaternion"} <= entities[topic]
    geometry = [e for e in entities if "/visual_geometries/" in e]
    links = {e.split("/visual_geometries/")[1].split("/")[0] for e in geometry}
    assert {"base_link", "S1_link", "W2_link"} <= links
