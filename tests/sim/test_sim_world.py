"""The pybullet plant: start pose, motors, rendering vs. truth projection, determinism."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest
from sim_helpers import disc_centroids, match_to, small_config

from avs_cli.errors import SimError
from avs_cli.sim.config import ArmConfig, Motion, SimConfig
from avs_cli.sim.world import World

#: Projected marker centres must land on the rendered disc centroids within this [px]
#: (the brief asks ~0.5 px; 0.25 px also catches a half-pixel principal-point slip).
PROJECTION_TOLERANCE_PX = 0.25


def test_the_constructor_does_not_connect_and_use_outside_the_context_fails(config: SimConfig) -> None:
    world = World(config)
    with pytest.raises(SimError, match="context manager"):
        world.render()


def test_a_period_that_is_not_a_whole_number_of_physics_steps_is_rejected() -> None:
    cfg = SimConfig(period_s=0.033, arm=ArmConfig(physics_dt_s=1.0 / 240.0))
    with pytest.raises(SimError, match="integer multiple"):
        World(cfg)


def test_an_unknown_locked_joint_is_rejected() -> None:
    with pytest.raises(SimError, match="locked_joint"):
        World(SimConfig(arm=ArmConfig(locked_joint="S9")))


def test_the_controlled_joints_are_the_six_but_the_locked_one_base_to_tip(config: SimConfig) -> None:
    with World(config) as world:
        assert world.controlled_joints == ("S1", "S2", "E1", "E2", "W1", "W2")
    with World(replace(config, arm=ArmConfig(locked_joint="W2"))) as world:
        assert world.controlled_joints == ("S1", "S2", "S3", "E1", "E2", "W1")


def test_the_start_pose_looks_horizontally_along_plus_x_with_image_up_world_up(config: SimConfig) -> None:
    with World(config) as world:
        w_T_c = world.w_T_c()
        np.testing.assert_allclose(w_T_c[:3, 2], [1.0, 0.0, 0.0], atol=1e-9)  # optical axis
        np.testing.assert_allclose(w_T_c[:3, 0], [0.0, -1.0, 0.0], atol=1e-9)  # image right
        np.testing.assert_allclose(w_T_c[:3, 1], [0.0, 0.0, -1.0], atol=1e-9)  # image down


def test_the_optical_centre_sits_offset_m_along_tool_z_from_the_flange(config: SimConfig) -> None:
    with World(config) as world:
        w_T_f = world.w_T_f()
        expected = w_T_f[:3, 3] + config.camera.offset_m * w_T_f[:3, 2]
        np.testing.assert_allclose(world.w_T_c()[:3, 3], expected, atol=1e-12)


def test_the_target_starts_at_distance_on_the_optical_axis_with_camera_axes(config: SimConfig) -> None:
    with World(config) as world:
        c_T_t = np.linalg.inv(world.w_T_c()) @ world.w_T_t()
        expected = np.eye(4)
        expected[2, 3] = config.target.distance_m
        np.testing.assert_allclose(c_T_t, expected, atol=1e-9)


def test_time_is_an_exact_multiple_of_the_period(config: SimConfig) -> None:
    with World(config) as world:
        for _ in range(7):
            world.advance()
        assert world.tick == 7
        assert world.t_s == 7 * config.period_s


def test_motors_move_toward_the_target_within_the_speed_limit_not_teleported(config: SimConfig) -> None:
    with World(config) as world:
        s1 = world.controlled_joints.index("S1")
        start = world.controlled_positions_rad()
        increment = np.zeros(6)
        increment[s1] = 0.5  # rad; S1 runs at most 1 rad/s
        world.command(increment)
        positions, speeds = [], []
        for _ in range(40):
            world.advance()
            _, _, velocity = world.joint_state()
            positions.append(world.controlled_positions_rad()[s1] - start[s1])
            speeds.append(abs(velocity[0]))
        speed_limit = world.max_velocity_rad_s[0]
        assert 0.0 < positions[0] <= speed_limit * config.period_s * 1.01
        assert max(speeds) <= speed_limit * 1.01
        assert np.all(np.diff(positions) >= -1e-9)
        assert positions[-1] == pytest.approx(0.5, abs=1e-3)


def test_the_locked_joint_is_held_at_its_start_angle_while_others_move(config: SimConfig) -> None:
    with World(config) as world:
        _, q0, _ = world.joint_state()
        world.command(np.array([0.2, 0.1, -0.2, 0.3, 0.1, 0.3]))
        for _ in range(20):
            world.advance()
        _, q, _ = world.joint_state()
        assert abs(q[2] - q0[2]) < math.radians(0.1)  # S3


def test_command_clips_targets_at_the_joint_limits_and_reports_which(config: SimConfig) -> None:
    with World(config) as world:
        lower, upper = world.joint_limits_rad
        clipped = world.command(np.array([0.0, 10.0, 0.0, 0.0, 0.0, 0.0]))
        assert clipped.tolist() == [False, True, False, False, False, False]
        assert world.motor_targets_rad()[1] == upper[1]
        assert world.last_clipped.tolist() == clipped.tolist()


def test_command_rejects_a_wrong_number_of_increments(config: SimConfig) -> None:
    with World(config) as world, pytest.raises(SimError, match="6 joint increments"):
        world.command(np.zeros(7))


def test_render_gives_white_background_grey_plate_and_black_markers(config: SimConfig) -> None:
    with World(config) as world:
        image = world.render()
        assert image.shape == (160, 160) and image.dtype == np.uint8
        assert image[0, 0] == 255
        assert image[80, 80] == round(0.85 * 255) - 1 or image[80, 80] == round(0.85 * 255)
        assert image.min() == 0
        assert len(disc_centroids(image)) == 4


def test_intrinsics_follow_the_vertical_field_of_view(config: SimConfig) -> None:
    with World(config) as world:
        K = world.intrinsics()
        f = 80.0 / math.tan(math.radians(config.camera.fov_deg / 2.0))
        assert K[0, 0] == pytest.approx(f) and K[1, 1] == pytest.approx(f)


def test_projected_marker_centres_land_on_the_rendered_discs_at_the_start(config: SimConfig) -> None:
    with World(config) as world:
        projected = world.project_markers()
        rendered = match_to(disc_centroids(world.render()), projected)
        np.testing.assert_allclose(rendered, projected, atol=PROJECTION_TOLERANCE_PX)


@pytest.mark.parametrize("size", [(160, 120), (161, 121)])
def test_projection_matches_rendering_for_non_square_and_odd_images(size: tuple[int, int]) -> None:
    cfg = small_config(Motion("translate", (1.0, 0.5, 0.0), 0.013, 0.0, 0.066, "triangle"))
    cfg = replace(cfg, camera=replace(cfg.camera, width_px=size[0], height_px=size[1]))
    with World(cfg) as world:
        world.advance()
        projected = world.project_markers()
        rendered = match_to(disc_centroids(world.render()), projected)
        np.testing.assert_allclose(rendered, projected, atol=PROJECTION_TOLERANCE_PX)


def test_projection_matches_rendering_after_the_arm_and_target_moved() -> None:
    cfg = small_config(Motion("rotate", (0.0, 0.0, 1.0), 10.0, 0.0, 1.0))
    with World(cfg) as world:
        world.command(np.radians([1.0, -1.0, 1.5, 2.0, -1.0, 1.0]))
        for _ in range(10):
            world.advance()
        projected = world.project_markers()
        rendered = match_to(disc_centroids(world.render()), projected)
        np.testing.assert_allclose(rendered, projected, atol=PROJECTION_TOLERANCE_PX)


def test_markers_are_ordered_top_left_top_right_bottom_right_bottom_left(config: SimConfig) -> None:
    with World(config) as world:
        (tl, tr, br, bl) = world.project_markers()
        assert tl[0] < tr[0] and bl[0] < br[0]
        assert tl[1] < bl[1] and tr[1] < br[1]


def test_project_markers_at_the_current_joints_equals_the_default(config: SimConfig) -> None:
    with World(config) as world:
        world.command(np.full(6, 0.01))
        world.advance()
        np.testing.assert_array_equal(
            world.project_markers(world.controlled_positions_rad()), world.project_markers()
        )


def test_project_markers_at_other_joints_does_not_disturb_the_physics(config: SimConfig) -> None:
    with World(config) as world:
        before = world.joint_state()
        moved = world.project_markers(world.controlled_positions_rad() + 0.05)
        after = world.joint_state()
        assert not np.allclose(moved, world.project_markers())
        np.testing.assert_array_equal(before[1], after[1])
        np.testing.assert_array_equal(before[2], after[2])


def test_a_target_translation_to_the_right_moves_every_marker_right_in_the_image() -> None:
    cfg = small_config(Motion("translate", (1.0, 0.0, 0.0), 0.05, 0.0, 0.66))
    with World(cfg) as world:
        rendered0 = disc_centroids(world.render())
        projected0 = world.project_markers()
        for _ in range(10):  # to the peak at 0.33 s
            world.advance()
        projected = world.project_markers()
        rendered = match_to(disc_centroids(world.render()), projected)
        assert np.all(projected[:, 0] - projected0[:, 0] > 1.0)
        # the arm settles a hair under gravity, so not exactly equal
        np.testing.assert_allclose(projected[:, 1], projected0[:, 1], atol=0.01)
        assert np.all(np.sort(rendered[:, 0]) - np.sort(rendered0[:, 0]) > 1.0)


def test_same_config_gives_bit_identical_images_and_joint_states() -> None:
    cfg = small_config(
        Motion("translate", (1.0, 0.0, 0.0), 0.05, 0.0, 0.5),
        Motion("rotate", (0.0, 0.0, 1.0), 5.0, 0.2, 0.9),
    )
    commands = np.random.default_rng(3).uniform(-0.01, 0.01, size=(30, 6))

    def run() -> tuple[list[np.ndarray], list[np.ndarray]]:
        images, states = [], []
        with World(cfg) as world:
            for u in commands:
                world.command(u)
                world.advance()
                images.append(world.render())
                _, q, v = world.joint_state()
                states.append(np.concatenate([q, v]))
        return images, states

    (images_a, states_a), (images_b, states_b) = run(), run()
    for a, b in zip(images_a, images_b):
        np.testing.assert_array_equal(a, b)
    for a, b in zip(states_a, states_b):
        np.testing.assert_array_equal(a, b)
