"""Closed loops with the warp renderer (camera.renderer: warp): short low-resolution runs."""

import numpy as np
import pytest
from mcap.reader import make_reader
from testkit import PAPER, SHORT

from avs_cli.experiment.run import run_scenario
from avs_cli.experiment.scenario import load_scenario


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    out = {}
    for renderer in ("warp", "pybullet"):
        scenario = load_scenario(PAPER, [*SHORT, f"camera.renderer={renderer}"])
        out[renderer] = run_scenario(scenario, tmp_path_factory.mktemp(renderer), figures=False)
    return out


def test_the_warp_renderer_closes_the_loop_and_brings_the_view_back(runs):
    summary = runs["warp"].summary
    assert summary["outcome"] == "completed"
    move = summary["phases"][1]
    assert move["most_moved_feature"] == "d_x"
    assert move["peak"]["d_x"] > 1.0
    assert move["back"], move
    assert not summary["tracker_lost_any"]


def test_both_renderers_give_nearly_the_same_run(runs):
    a, b = runs["warp"].summary["phases"][1], runs["pybullet"].summary["phases"][1]
    assert abs(a["peak"]["d_x"] - b["peak"]["d_x"]) < 0.05 * b["peak"]["d_x"]
    assert abs(a["peak_point_error_px"] - b["peak_point_error_px"]) < 0.05 * b["peak_point_error_px"]
    # the image translation d of the two runs stays within a pixel all along: two closed loops
    # (each arm follows its own commands), at 160x160 with 11 px templates; on the same poses
    # at 512x512 the tracked points agree within 0.3 px (benchmarks/renderer_validation.py)
    ta, tb = runs["warp"].trace, runs["pybullet"].trace
    assert np.max(np.abs(ta.affine[:, :2] - tb.affine[:, :2])) < 1.0


def test_the_resolved_scenario_names_the_renderer(runs):
    assert "renderer: warp" in (runs["warp"].out_dir / "scenario.yaml").read_text()


def test_the_same_seed_gives_the_same_noisy_run(tmp_path):
    overrides = [o for o in SHORT if not o.startswith(("duration_s", "target.motions"))]
    scenario = load_scenario(
        PAPER, [*overrides, "duration_s=1.5", "target.motions=[]", "camera.noise_std=2.0", "camera.renderer=warp"]
    )
    a = run_scenario(scenario, tmp_path / "a", figures=False)
    b = run_scenario(scenario, tmp_path / "b", figures=False)

    def step_payloads(path):
        with open(path, "rb") as f:
            return [(m.log_time, m.data)
                    for _, c, m in make_reader(f).iter_messages(topics=["/avs/step", "/camera/image"])]

    pa, pb = step_payloads(a.log_path), step_payloads(b.log_path)
    assert len(pa) == 2 * scenario.n_ticks
    assert pa == pb
