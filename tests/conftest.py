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


#: 2 s at 160x160 (60 ticks): one 0.05 m move right (0.5-1.8 s). For re-run and compare tests.
TINY = [o for o in SHORT if not o.startswith(("duration_s", "target.motions"))] + [
    "duration_s=2.0",
    "target.motions=[{kind: translate, axis: right, amount: 0.05, start_s: 0.5, end_s: 1.8}]",
]


@pytest.fixture(scope="session")
def tiny_overrides():
    return list(TINY)


@pytest.fixture(scope="session")
def tiny_logs(tmp_path_factory):
    """law → log.mcap of a tiny closed-loop run with that control law (made once per session)."""
    from avs_cli.experiment.run import run_scenario

    made = {}

    def make(law: str = "eq14") -> Path:
        if law not in made:
            scenario = load_scenario(PAPER, TINY + [f"controller.law={law}"])
            made[law] = run_scenario(scenario, tmp_path_factory.mktemp(f"tiny-{law}"), figures=False).log_path
        return made[law]

    return make
