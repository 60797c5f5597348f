"""avs replay's rerun recording: columns, static things once, every sink the same recording,
--spawn refused at once without a display."""

import math
from pathlib import Path

import numpy as np
import pytest
from testkit import one_line_error
from typer.testing import CliRunner

from avs_cli.cli import app

pytest.importorskip("rerun", reason="rerun-sdk not installed (a dependency of avs)")

runner = CliRunner()


def chunks(path: Path) -> list[tuple[str, tuple[str, ...], object]]:
    """(entity, timelines, record batch) of every chunk of a recording, in file order."""
    from rerun.chunk import RrdReader

    return [(c.entity_path, tuple(sorted(c.timeline_names)), c.to_record_batch()) for c in RrdReader(path).stream()]


def test_two_sinks_get_the_same_recording_columns_and_static_things_once(tiny_logs, tmp_path):
    import rerun as rr

    from avs_cli.experiment.replay import replay_rerun
    from avs_cli.experiment.scenario import scenario_from_yaml
    from avs_cli.logio.reader import read_scenario_yaml

    log = tiny_logs("eq14")
    first, second = tmp_path / "a.rrd", tmp_path / "b.rrd"
    count = replay_rerun(log, first, extra_sinks=[rr.FileSink(str(second))])
    assert count == 61
    a, b = chunks(first), chunks(second)
    summary = [(e, tl, rb.num_rows, rb.schema.names) for e, tl, rb in a]
    assert summary == [(e, tl, rb.num_rows, rb.schema.names) for e, tl, rb in b]
    for (_, _, x), (_, _, y) in zip(a, b):
        assert x.drop_columns(["rerun.controls.RowId"]).equals(y.drop_columns(["rerun.controls.RowId"]))
    timed = {e for e, tl, _ in a if "sim_time" in tl}
    static = {e for e, tl, _ in a if not tl}
    # the time series came as columns: a few chunks per entity, not one per tick
    per_entity = {}
    for e, tl, rb in a:
        if "sim_time" in tl:
            per_entity[e] = per_entity.get(e, 0) + rb.num_rows
    assert per_entity["/features/d_x"] == 61 and per_entity["/world/camera/image"] == 61
    assert sum(1 for e, tl, _ in a if e == "/features/d_x") <= 2
    # static, once: the scenario, the pinhole, the image format, the desired points, the target
    assert {"/scenario", "/world/camera/image", "/world/camera/image/desired", "/world/target/plate",
            "/world/target/markers"} <= static
    assert "/world/camera/image/desired" not in timed
    pinhole = [rb for e, tl, rb in a if e == "/world/camera/image" and "Pinhole:image_from_camera" in rb.schema.names]
    assert len(pinhole) == 1
    scenario = scenario_from_yaml(read_scenario_yaml(log), "log")
    matrix = np.asarray(pinhole[0].column("Pinhole:image_from_camera").to_pylist()[0]).reshape(-1)
    focal = 0.5 * scenario.camera.height_px / math.tan(math.radians(scenario.camera.fov_deg) / 2.0)
    assert focal in [pytest.approx(v) for v in matrix]  # the true camera model, for the viewer
    text = next(rb for e, _, rb in a if e == "/scenario").column("TextDocument:text").to_pylist()[0]
    assert f"name: {scenario.name}" in str(text)


def test_spawn_without_a_display_fails_at_once_with_one_line(tiny_logs, monkeypatch):
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    line = one_line_error(runner.invoke(app, ["replay", str(tiny_logs("eq14")), "--spawn"]))
    assert "display" in line and "DISPLAY" in line


def test_the_image_column_is_the_array_reruns_own_conversion_makes():
    import rerun as rr

    from avs_cli.experiment.rerun_columns import image_buffers

    for images in (np.random.default_rng(3).integers(0, 256, (5, 12 * 7), dtype=np.uint8),
                   np.random.default_rng(4).integers(0, 256, (3, 64 * 64), dtype=np.uint8)[:, ::2]):  # strided
        ours = image_buffers(rr, images)
        theirs = rr.components.ImageBufferBatch(images).as_arrow_array()
        assert ours.type == theirs.type and ours.equals(theirs)


def test_the_images_go_in_small_blocks_each_at_its_own_tick(tiny_logs, tmp_path):
    # sent as they are gathered (IMAGE_BLOCK_TICKS at a time, their memory used again), at the
    # ticks of the other entities, and the pixels are the log's
    from avs_cli.experiment.replay import replay_rerun
    from avs_cli.experiment.rerun_columns import IMAGE_BLOCK_TICKS
    from avs_cli.logio.reader import read_ticks

    log = tiny_logs("eq14")
    replay_rerun(log, tmp_path / "a.rrd")
    images = [(rb.column("tick").to_pylist(), rb.column("Image:buffer").to_pylist())
              for e, tl, rb in chunks(tmp_path / "a.rrd") if e == "/world/camera/image" and "tick" in tl]
    assert len(images) >= 2 and all(len(ticks) <= IMAGE_BLOCK_TICKS for ticks, _ in images)
    got = {tick: np.asarray(pixels[0], np.uint8) for ticks, blobs in images for tick, pixels in zip(ticks, blobs)}
    expected = {t.servo.step: np.asarray(t.image).reshape(-1) for t in read_ticks(log)}
    assert sorted(got) == sorted(expected) and all(np.array_equal(got[k], expected[k]) for k in expected)
    features = [rb.column("tick").to_pylist() for e, tl, rb in chunks(tmp_path / "a.rrd") if e == "/features/d_x"]
    assert sorted(sum(features, [])) == sorted(expected)
