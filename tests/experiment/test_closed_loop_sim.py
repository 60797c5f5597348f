"""Closed loops in the rendered simulation: short scenarios at low resolution."""

import json

import numpy as np
import pytest

from avs_cli.experiment.run import run_scenario
from avs_cli.logio.reader import read_ticks


@pytest.fixture(scope="module")
def short_run(short_scenario, tmp_path_factory):
    return run_scenario(short_scenario, tmp_path_factory.mktemp("run"))


def test_a_short_run_writes_every_output(short_run):
    names = {p.name for p in short_run.out_dir.iterdir()}
    assert {"log.mcap", "summary.json", "scenario.yaml", "affine.png", "points.png"} <= names
    assert json.loads((short_run.out_dir / "summary.json").read_text())["outcome"] == "completed"


def test_the_loop_follows_a_move_right_and_brings_the_view_back(short_run):
    phases = short_run.summary["phases"]
    move = phases[1]
    assert move["most_moved_feature"] == "d_x"
    assert move["peak"]["d_x"] > 1.0  # the target really moved in the image
    assert move["back"], move
    assert not short_run.summary["tracker_lost_any"]


def test_the_log_holds_one_step_per_tick_with_stamps_in_sim_time(short_run, short_scenario):
    ticks = list(read_ticks(short_run.log_path))
    assert len(ticks) == short_scenario.n_ticks
    stamps = np.array([t.stamp_ns for t in ticks])
    period_ns = round(short_scenario.period_s * 1e9)
    assert stamps[0] == short_scenario.log.start_epoch_ns
    assert np.all(np.diff(stamps) == period_ns)


def test_the_logged_estimate_obeys_eq4_from_logged_values(short_run):
    # Anyone holding the log can re-derive Ĵ(k) from Ĵ(k-1), Δx and the applied command.
    ticks = list(read_ticks(short_run.log_path))
    for prev, cur in zip(ticks[10:40], ticks[11:41]):
        if cur.servo.estimator_skipped:
            continue
        u = prev.servo.command_applied
        dx = (cur.servo.points - prev.servo.points).reshape(-1)
        J = prev.servo.J_x_hat
        expected = J + np.outer((dx - J @ u) / (1.0 + u @ u), u)
        np.testing.assert_allclose(cur.servo.J_x_hat, expected, rtol=0, atol=1e-12)


def test_the_true_jacobian_predicts_the_point_motion_better_than_the_initial_guess(short_run):
    ticks = list(read_ticks(short_run.log_path))
    # during the first second the target is still: point motion is the arm's own
    err_true, err_init = [], []
    J0 = ticks[0].servo.J_x_hat
    for prev, cur in zip(ticks[1:30], ticks[2:31]):
        u = prev.servo.command_applied
        dx = (cur.truth.points_true - prev.truth.points_true).reshape(-1)
        err_true.append(np.linalg.norm(dx - prev.truth.J_x_true @ u))
        err_init.append(np.linalg.norm(dx - J0 @ u))
    assert np.sum(err_true) <= np.sum(err_init) + 1e-9


def test_the_same_scenario_and_seed_give_the_same_step_messages(short_scenario, tmp_path):
    noisy = short_scenario.model_copy(update={"duration_s": 1.5,
                                                "target": short_scenario.target.model_copy(update={"motions": []}),
                                                "camera": short_scenario.camera.model_copy(update={"noise_std": 2.0})})
    a = run_scenario(noisy, tmp_path / "a", figures=False)
    b = run_scenario(noisy, tmp_path / "b", figures=False)
    from mcap.reader import make_reader

    def step_payloads(path):
        with open(path, "rb") as f:
            return [(m.log_time, m.data) for _, c, m in make_reader(f).iter_messages(topics=["/avs/step"])]

    pa, pb = step_payloads(a.log_path), step_payloads(b.log_path)
    assert len(pa) == noisy.n_ticks
    assert pa == pb
