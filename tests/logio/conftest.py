"""Fixtures for the log I/O tests."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest
from logio_factories import METADATA, MakeTick, build_tick, synthetic_scene

from avs_cli.logio.mcap_sink import McapSink
from avs_cli.logio.records import Tick


@pytest.fixture
def make_tick() -> MakeTick:
    rng = np.random.default_rng(20240611)
    return lambda k, **kwargs: build_tick(k, rng, **kwargs)


@pytest.fixture
def write_log(tmp_path: Path, make_tick: MakeTick) -> Callable[..., tuple[Path, list[Tick]]]:
    """Write ``count`` synthetic ticks to a fresh log (with a synthetic Scene unless
    ``scene=False``); return its path and the ticks."""

    def write(
        count: int, name: str = "run.mcap", scene: bool = True, **kwargs: object
    ) -> tuple[Path, list[Tick]]:
        path = tmp_path / name
        ticks = [make_tick(k, **kwargs) for k in range(count)]
        viewer_scene = synthetic_scene(ticks[0].image.shape) if scene and ticks else None
        with McapSink(path, METADATA, scene=viewer_scene) as sink:
            for tick in ticks:
                sink.write(tick)
        return path, ticks

    return write
