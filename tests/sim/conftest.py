"""Fixtures for the simulation tests."""

from __future__ import annotations

import pytest
from sim_helpers import small_config

from avs_cli.sim.config import SimConfig


@pytest.fixture
def config() -> SimConfig:
    return small_config()
