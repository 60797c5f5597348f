"""Shared fixtures: short, low-resolution scenarios so closed loops stay quick."""

from pathlib import Path

import pytest
from testkit import PAPER, SHORT, TINY

from avs_cli.experiment.scenario import load_scenario


@pytest.fixture(scope="session")
def short_overrides():
    return list(SHORT)


@pytest.fixture(scope="session")
def short_scenario():
    return load_scenario(PAPER, SHORT)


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
