"""Shared fixtures: short, low-resolution scenarios so closed loops stay quick."""

from pathlib import Path

import pytest

from avs_cli.experiment.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[1]
PAPER = ROOT / "scenarios" / "hosoda1998.yaml"

#: 6 s at 160x160: one 0.1 m move right (1-4 s), the paper's numbers otherwise.
SHORT = [
    "duration_s=6.0",
    "camera.width_px=160",
    "camera.height_px=160",
    "tracker.template_px=11",
    "tracker.search_px=6",
    "tracker.min_marker_area_px=4",
    "target.motions=[{kind: translate, axis: right, amount: 0.1, start_s: 1.0, end_s: 4.0}]",
]


@pytest.fixture(scope="session")
def short_overrides():
    return list(SHORT)


@pytest.fixture(scope="session")
def short_scenario():
    return load_scenario(PAPER, SHORT)
