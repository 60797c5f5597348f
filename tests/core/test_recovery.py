"""The pipeline's answers to a view that goes wrong: jumps, re-acquisition, masked features, the
monitor, and a command that is never NaN or infinite."""

from __future__ import annotations

import cv2
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from avs_cli.core import monitor as mon
from avs_cli.core import recovery as rec
from avs_cli.core.features import FeatureConfig, affine_model, fit_affine
from avs_cli.core.step import ServoParams, initial_state, servo_step
from avs_cli.core.tracker import TrackerConfig, register

SIZE = 128
CENTRES = np.array([[40.0, 40.0], [88.0, 40.0], [88.0, 88.0], [40.0, 88.0]])
CONFIG = TrackerConfig(template_px=11, search_px=5)
J_A0 = np.array([[5, 0, 0, 5, 0, 1], [0, -5, -1, 1, -5, 1], [1, 1, 1, 1, 0, 2], [-5, 1, 1, 1, 1, 1]], float)
J_X0 = np.tile(np.eye(2, 6) * 3.0, (4, 1)) + 0.1


def scene(centres: np.ndarray, hidden: tuple[int, ...] = ()) -> np.ndarray:
    image = np.full((SIZE, SIZE), 217, np.uint8)
    for i, (c, r) in enumerate(centres):
        if i not in hidden:
            cv2.circle(image, (int(round(c * 16)), int(round(r * 16))), 4 * 16, 0, -1, cv2.LINE_AA, shift=4)
    return image


def test_a_point_that_jumps_away_from_the_others_motion_is_lost_by_consistency():
    previous = CENTRES.copy()
    moved = CENTRES + [2.0, 1.0]
    moved[3] += [9.0, 0.0]
    jumped = rec.consistency_losses(previous, moved, np.ones(4, bool), limit_px=4.0)
    assert jumped.tolist() == [False, False, False, True]


def test_points_that_move_together_are_all_consistent():
    angle = np.radians(3.0)
    R = np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    moved = (CENTRES - 64.0) @ R.T * 1.02 + 64.0 + [3.0, -2.0]
    assert not rec.consistency_losses(CENTRES, moved, np.ones(4, bool), limit_px=0.5).any()


def test_the_tracker_reports_a_hidden_marker_lost_by_score_and_keeps_its_last_position():
    recovery = rec.RecoveryConfig(consistency_px=4.0, reacquire_search_px=20)
    state = rec.with_wide_tiles(register(scene(CENTRES), CENTRES, CONFIG), recovery)
    state, points, _, lost, status = rec.track_checked(state, scene(CENTRES, hidden=(1,)), CONFIG, recovery)
    assert lost.tolist() == [False, True, False, False]
    assert status.tolist() == [rec.TRACK_HELD, rec.TRACK_LOST_SCORE, rec.TRACK_HELD, rec.TRACK_HELD]
    np.testing.assert_array_equal(points[1], CENTRES[1])


def test_a_template_that_follows_a_look_alike_off_its_marker_is_lost_by_consistency():
    recovery = rec.RecoveryConfig(consistency_px=2.0)
    state = register(scene(CENTRES), CENTRES, CONFIG)
    moved = CENTRES.copy()
    moved[2] += [4.0, 0.0]  # marker 2 replaced by a look-alike 4 px to its right; the rest still
    _, points, _, lost, status = rec.track_checked(state, scene(moved), CONFIG, recovery)
    assert status.tolist() == [rec.TRACK_HELD, rec.TRACK_HELD, rec.TRACK_LOST_JUMP, rec.TRACK_HELD]
    assert lost[2] and np.array_equal(points[2], CENTRES[2])
    _, _, _, lost_paper, _ = rec.track_checked(state, scene(moved), CONFIG, rec.RecoveryConfig())
    assert not lost_paper.any()  # the paper's tracker follows the look-alike


def test_a_lost_template_is_found_again_where_the_held_points_motion_puts_it():
    recovery = rec.RecoveryConfig(consistency_px=4.0, reacquire_search_px=20)
    state = rec.with_wide_tiles(register(scene(CENTRES), CENTRES, CONFIG), recovery)
    state, _, _, lost, _ = rec.track_checked(state, scene(CENTRES, hidden=(1,)), CONFIG, recovery)
    assert lost[1]
    for step in range(1, 4):  # the others follow a 3 px/tick move; marker 1 reappears at step 3
        shifted = CENTRES + [3.0 * step, 0.0]
        state, points, _, lost, status = rec.track_checked(
            state, scene(shifted, hidden=() if step == 3 else (1,)), CONFIG, recovery)
    assert status[1] == rec.TRACK_REACQUIRED and not lost.any()
    np.testing.assert_allclose(points[1], CENTRES[1] + [9.0, 0.0], atol=0.5)


def test_with_every_part_off_the_checked_tracker_is_the_papers_tracker():
    off = rec.RecoveryConfig()
    state = register(scene(CENTRES), CENTRES, CONFIG)
    image = scene(CENTRES + [1.3, -0.7], hidden=(2,))
    from avs_cli.core.tracker import track

    _, p0, s0, l0 = track(state, image, CONFIG)
    _, p1, s1, l1, status = rec.track_checked(state, image, CONFIG, off)
    assert p0.tobytes() == p1.tobytes() and np.array_equal(s0, s1, equal_nan=True) and np.array_equal(l0, l1)
    assert status.tolist() == [0, 0, 1, 0]


def test_three_held_points_give_the_exact_affine_features_and_predict_the_lost_one():
    desired = CENTRES + [0.3, -0.2]
    model = affine_model(desired, desired.mean(axis=0), FeatureConfig())
    angle = np.radians(2.0)
    A = 1.05 * np.array([[np.cos(angle), np.sin(angle)], [-np.sin(angle), np.cos(angle)]])
    origin = desired.mean(axis=0)
    points = (desired - origin) @ A.T + origin + [4.0, -3.0]
    truth = fit_affine(points, model, FeatureConfig())
    stale = points.copy()
    stale[2] += [30.0, 30.0]  # a lost template reports a position that is no longer true
    held = np.array([True, True, False, True])
    fit, filled, used = rec.fit_held(stale, held, model, FeatureConfig())
    assert used == 3 and fit.valid
    np.testing.assert_allclose(fit.x_a, truth.x_a, atol=1e-9)
    np.testing.assert_allclose(filled[2], points[2], atol=1e-9)


def test_two_held_points_are_not_enough_for_the_affine_fit():
    desired = CENTRES.copy()
    model = affine_model(desired, desired.mean(axis=0), FeatureConfig())
    fit, _, used = rec.fit_held(desired, np.array([True, False, False, True]), model, FeatureConfig())
    assert used == 2 and not fit.valid


def test_the_monitor_holds_while_blind_and_stops_after_the_streak():
    config = mon.MonitorConfig(enabled=True, no_points_ticks=3)
    state = mon.MonitorState()
    holds = []
    for k in range(4):
        verdict = mon.before_control(state, config, k, trusted=False, point_error_rms_px=0.0)
        state = verdict.state
        holds.append((verdict.hold, state.stop_reason))
    assert holds == [(True, ""), (True, ""), (True, "no_points"), (True, "no_points")]
    assert state.stop_step == 2


def test_the_monitor_stops_on_error_growth_and_not_below_its_floor():
    config = mon.MonitorConfig(enabled=True, error_growth=3.0, error_window_ticks=5, error_floor_px=10.0)
    state = mon.MonitorState()
    for k, e in enumerate([2.0, 2.0, 5.0, 9.0, 12.0]):
        state = mon.before_control(state, config, k, True, e).state
    assert state.stop_reason == "error_growth" and state.stop_step == 4


def test_the_monitor_stops_on_a_streak_of_clipped_commands_and_on_an_ill_conditioned_estimate():
    config = mon.MonitorConfig(enabled=True, clipped_streak_ticks=2, max_condition=1e3)
    state = mon.MonitorState()
    u = np.ones(6)
    state = mon.after_control(state, config, 0, u, True, (J_A0,)).state
    assert not state.stopped
    assert mon.after_control(state, config, 1, u, True, (J_A0,)).state.stop_reason == "clipped_streak"
    singular = J_A0.copy()
    singular[3] = singular[2] * (1 + 1e-9)
    stopped = mon.after_control(mon.MonitorState(), config, 0, u, False, (singular,)).state
    assert stopped.stop_reason == "ill_conditioned"


def test_a_disabled_monitor_never_holds():
    verdict = mon.before_control(mon.MonitorState(), mon.MonitorConfig(), 0, False, 1e9)
    assert not verdict.hold and not verdict.state.stopped


finite = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    J_scale=st.sampled_from([1e-12, 1e-3, 1.0, 1e3, 1e12]),
    K=st.floats(1e-6, 10.0),
    shift=st.tuples(finite, finite),
)
def test_the_whole_step_never_commands_nan_or_infinity_with_the_monitor_on(seed, J_scale, K, shift):
    rng = np.random.default_rng(seed)
    params = ServoParams(
        J_a0=rng.normal(size=(4, 6)) * J_scale,
        J_x0=rng.normal(size=(8, 6)) * J_scale,
        tracker=CONFIG,
        recovery=rec.RecoveryConfig(consistency_px=4.0, reacquire_search_px=12, masked_features=True),
        monitor=mon.MonitorConfig(enabled=True, no_points_ticks=2, max_condition=1e8),
        initial_points=CENTRES,
    )
    from dataclasses import replace

    params = replace(params, controller=replace(params.controller, K_a=np.eye(4) * K, K_x=np.eye(8) * K))
    state = initial_state(scene(CENTRES), params)
    images = [scene(CENTRES + np.clip(np.asarray(shift) * 1e-5, -20, 20)),
              rng.integers(0, 256, (SIZE, SIZE), dtype=np.uint8),
              scene(CENTRES, hidden=(0, 1, 2)),
              np.zeros((SIZE, SIZE), np.uint8)]
    for image in images:
        state, step = servo_step(state, image, params)
        assert np.all(np.isfinite(step.command)) and np.all(np.isfinite(step.command_applied))


def _moved(seed: int, count: int, jump_px: float, coincide: bool) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """previous, points (a similarity of previous plus sub-pixel noise, one point moved by
    ``jump_px`` more), held: a random view of the consistency check's inputs."""
    rng = np.random.default_rng(seed)
    previous = rng.uniform(20.0, 500.0, (count, 2))
    if coincide:  # a near-degenerate fit: two points (almost) on top of each other
        previous[1] = previous[0] + rng.normal(0.0, 1e-6, 2)
    angle, scale = rng.uniform(-0.05, 0.05), rng.uniform(0.95, 1.05)
    rotation = scale * np.array([[np.cos(angle), -np.sin(angle)], [np.sin(angle), np.cos(angle)]])
    points = previous @ rotation.T + rng.uniform(-8.0, 8.0, 2) + rng.normal(0.0, 0.2, (count, 2))
    direction = rng.normal(size=2)
    points[rng.integers(count)] += jump_px * direction / np.linalg.norm(direction)
    held = rng.random(count) < 0.85
    return previous, points, held


@settings(max_examples=300, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    count=st.integers(3, 8),
    jump_px=st.sampled_from([0.0, 0.5, 2.0, 2.999999, 3.0, 3.0000001, 4.0, 40.0]),
    limit_px=st.sampled_from([0.3, 1.0, 3.0, 8.0]),
    coincide=st.booleans(),
)
def test_the_quick_consistency_check_decides_as_the_exact_one(seed, count, jump_px, limit_px, coincide):
    previous, points, held = _moved(seed, count, jump_px, coincide)
    with np.errstate(divide="ignore", invalid="ignore"):  # fewer than two others held: no fit
        residuals = rec._leave_one_out_residuals(previous, points, held)
    largest = float(np.max(residuals[held & np.isfinite(residuals)], initial=1.0))
    compiled = rec._consistency
    # the given limit, and limits a hair's breadth either side of the largest exact residual
    for limit in (limit_px, largest, np.nextafter(largest, 0.0), np.nextafter(largest, np.inf), largest + 1e-7):
        exact = rec._consistency_losses_exact(previous, points, held, limit)
        np.testing.assert_array_equal(rec.consistency_losses(previous, points, held, limit), exact)
        sure = rec._surely_consistent(previous, points, held, limit)
        if sure:
            assert not exact.any()
        if compiled is not None:  # the Python check, where the C one answered above
            rec._consistency = None
            try:
                assert rec._surely_consistent(previous, points, held, limit) == sure
            finally:
                rec._consistency = compiled


def test_the_quick_consistency_check_answers_a_plain_motion_and_leaves_the_rest_to_the_exact_one():
    previous, points, held = _moved(seed=3, count=4, jump_px=0.0, coincide=False)
    held[:] = True
    assert rec._surely_consistent(previous, points, held, 3.0)  # the common tick: no exact check
    jumped = points.copy()
    jumped[2] += [5.0, 0.0]
    assert not rec._surely_consistent(previous, jumped, held, 3.0)
    assert rec.consistency_losses(previous, jumped, held, 3.0).tolist() == [False, False, True, False]
    coincident = previous.copy()
    coincident[1] = coincident[0]
    assert not rec._surely_consistent(coincident, points, held, 3.0)  # degenerate: exact decides
