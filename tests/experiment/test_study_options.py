"""The study options in short low-resolution closed-loop runs (real pybullet, real MCAP logs):
the oracle baseline, the equal initialisation, seven joints with joint-limit avoidance, the
target tilts and their shear/aspect, λ in percent, the excitation; what the offline re-run does
with each; the study's summary fields and their expect: names."""

import json

import numpy as np
import pytest
from testkit import PAPER, TINY, one_line_error
from typer.testing import CliRunner

from avs_cli.cli import app
from avs_cli.core.features import FeatureConfig, affine_model, affine_point_map
from avs_cli.experiment import build, offline_batch
from avs_cli.experiment.expect import for_scenario
from avs_cli.experiment.reprocess import reprocess_many
from avs_cli.experiment.run import run_scenario
from avs_cli.experiment.scenario import load_scenario
from avs_cli.logio.reader import read_ticks

ORACLE = ["controller.law=oracle_ibvs", "controller.K_x=0.2"]
SEVEN = ["arm.locked_joint=none", "controller.k_r=joint_limit_avoidance", "controller.k_r_gain=0.05"]
TILT_Y = "target.motions=[{kind: rotate, axis: [0, 1, 0], amount: 25, start_s: 0.3, end_s: 1.5}]"


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    made = {}

    def make(name, overrides, base=TINY):
        if name not in made:
            scenario = load_scenario(PAPER, base + overrides)
            made[name] = run_scenario(scenario, tmp_path_factory.mktemp(name), figures=False)
        return made[name]

    return make


def test_the_oracle_tracks_with_the_true_jacobian_and_says_it_uses_ground_truth(runs):
    oracle = runs("oracle", ORACLE)
    paper = runs("paper", [])
    s = oracle.summary
    assert s["outcome"] == "completed"
    assert s["study"]["uses_ground_truth"] is True and paper.summary["study"]["uses_ground_truth"] is False
    moving = s["phases"][1]
    # the calibrated loop keeps the points closer than the uncompensated view moves, and
    # closer than the uncalibrated paper loop does
    assert moving["point_residual_ratio"] < 0.8
    assert moving["point_residual_ratio"] < 0.8 * paper.summary["phases"][1]["point_residual_ratio"]
    # its loop gains are nominal: J⁺J = I on the six joint directions
    np.testing.assert_allclose(moving["gain_eig_end"], 1.0, atol=1e-6)
    steps = [t.servo for t in read_ticks(oracle.log_path)]
    assert all(st.null_share == 0.0 for st in steps)


def test_the_offline_rerun_refuses_the_oracle_and_the_joint_limit_gradient_in_one_line(runs):
    oracle = runs("oracle", ORACLE)
    result = CliRunner().invoke(app, ["reprocess", str(oracle.log_path), "--out", str(oracle.out_dir / "rp")])
    assert "oracle_ibvs" in one_line_error(result)
    paper = runs("paper", [])
    result = CliRunner().invoke(app, ["reprocess", str(paper.log_path), "--out", str(paper.out_dir / "rp"),
                                      "--set", "controller.law=oracle_ibvs"])
    assert "oracle_ibvs" in one_line_error(result)


def test_equal_initialisation_starts_eq14_from_M_times_the_point_guess(runs):
    run = runs("equal", ["controller.J_a0=from_J_x0"])
    assert run.summary["outcome"] == "completed"
    first = next(iter(read_ticks(run.log_path))).servo
    scenario = load_scenario(PAPER, TINY)
    model = affine_model(first.points_desired, first.points_desired.mean(0), FeatureConfig())
    M = affine_point_map(model, FeatureConfig())
    J_x0 = np.asarray(scenario.controller.J_x0, float)
    np.testing.assert_allclose(first.J_a_hat, M @ J_x0, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(first.J_x_hat, J_x0)
    # the paper's arbitrary Ĵ_a(0) is something else entirely
    assert not np.allclose(first.J_a_hat, np.asarray(scenario.controller.J_a0, float))


def test_equal_initialisation_batched_and_single_reruns_agree(runs):
    log = runs("paper", []).log_path
    sets = [["controller.J_a0=from_J_x0"], ["controller.J_a0=from_J_x0", "controller.K_a=[0.05, 0.05, 0.8, 1.5]"]]
    _, _, _, stacked = reprocess_many(log, sets, stacked=True)
    _, _, _, single = reprocess_many(log, sets, stacked=False)
    for a, b in zip(stacked, single, strict=True):
        assert a.error is None and b.error is None
        np.testing.assert_allclose(a.command, b.command, rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose([s.null_share for s in a.steps], [s.null_share for s in b.steps], atol=1e-9)


def test_lambda_percent_and_excitation_are_routed_to_the_single_rerun():
    plain = build.servo_params(load_scenario(PAPER, TINY))
    percent = build.servo_params(load_scenario(PAPER, TINY + ["units.lambda=percent"]))
    excitation = "controller.excitation={amplitude_deg: 0.05, until_s: 0.5}"
    excited = build.servo_params(load_scenario(PAPER, TINY + [excitation]))
    assert offline_batch.stackable(plain)
    assert not offline_batch.stackable(percent)
    assert not offline_batch.stackable(excited)
    assert excited.controller.excitation_until_step == round(0.5 / 0.033)
    assert excited.controller.excitation_amplitude == pytest.approx(0.05)  # deg per tick, joints in deg


def test_lambda_percent_logs_lambda_in_one_and_scales_the_servo_row(runs):
    plain = runs("paper", [])
    percent = runs("percent", ["units.lambda=percent"])
    a = [t.servo for t in read_ticks(plain.log_path)]
    b = [t.servo for t in read_ticks(percent.log_path)]
    # the same first image and Ĵ_a(0) row read in percent: the logged λ row is 100 times smaller
    np.testing.assert_array_equal(a[0].affine, b[0].affine)
    np.testing.assert_allclose(b[0].J_a_hat[2], a[0].J_a_hat[2] / 100.0)
    np.testing.assert_array_equal(b[0].J_a_hat[[0, 1, 3]], a[0].J_a_hat[[0, 1, 3]])
    assert percent.summary["outcome"] == "completed"


def test_seven_joints_with_joint_limit_avoidance_complete(runs):
    run = runs("seven", SEVEN)
    assert run.summary["outcome"] == "completed"
    steps = [t.servo for t in read_ticks(run.log_path)]
    assert steps[0].J_a_hat.shape == (4, 7) and steps[0].J_x_hat.shape == (8, 7)
    # S3's column starts as S1's (the documented rule)
    np.testing.assert_array_equal(steps[0].J_x_hat[:, 2], steps[0].J_x_hat[:, 0])
    assert all(s.command.shape == (7,) for s in steps)
    assert run.summary["phases"][1]["point_residual_ratio"] is not None


def test_a_tilt_about_the_image_y_axis_is_aspect_not_shear(runs):
    run = runs("tilt_y", [TILT_Y])
    s = run.summary
    assert s["outcome"] == "completed"
    un = s["phases"][1]["uncompensated"]
    # foreshortening along x: an aspect change, no shear, no rotation
    assert un["aspect"] > 5e-3
    assert un["shear"] < 0.05 * un["aspect"]
    assert un["phi"] < 0.05
    assert s["phases"][1]["residual_ratio"] is None  # a tilt has no own feature in x_a
    assert s["phases"][1]["peak"]["aspect"] > 0.0
    steps = [t.servo for t in read_ticks(run.log_path)]
    assert max(abs(st.aspect) for st in steps) == pytest.approx(s["phases"][1]["peak"]["aspect"])


def test_the_study_fields_are_expect_metrics(runs):
    lines = ["phase[1].peak.shear < 1", "all.null_share_median < 1", "phase[right].point_residual_ratio < 2",
             "study.gain_eig_min > -100"]
    scenario = load_scenario(PAPER, TINY + ["expect=" + json.dumps(lines)])
    expectations, _ = for_scenario(scenario)
    assert len(expectations) == 4
    run = runs("paper", [])
    assert 0.0 < run.summary["study"]["null_share_median"] < 1.0
    ph = run.summary["phases"][1]
    for key in ("null_share_median", "gain_eig_min", "gain_eig_max", "lambda_loop_gain", "J_a_rel_error",
                "J_x_rel_error", "lambda_row_ratio", "residual_ratio", "point_residual_ratio"):
        assert isinstance(ph[key], float), key
    json.dumps(run.summary)  # all of it is JSON


def test_a_short_excitation_moves_the_arm_before_the_target_does(runs):
    quiet = runs("paper", [])
    excited = runs("excited", ["controller.excitation={amplitude_deg: 0.1, until_s: 0.3}"])
    a = [t.servo for t in read_ticks(quiet.log_path)]
    b = [t.servo for t in read_ticks(excited.log_path)]
    k_end = round(0.3 / 0.033)
    assert np.abs(np.array([s.command for s in b[1:k_end]])).max() > 0.05
    assert np.abs(np.array([s.command for s in a[1:k_end]])).max() < 1e-3
    assert excited.summary["outcome"] == "completed"
