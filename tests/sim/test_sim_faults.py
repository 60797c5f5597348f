"""The fault layer: each fault does to the image or the command what its definition says."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from sim_helpers import DARK_THRESHOLD, disc_centroids, small_config

from avs_cli.sim import faults as F
from avs_cli.sim.world import World

PERIOD_S = 0.033
ALWAYS = F.Window(0.0, 1e9)


@pytest.fixture
def world():
    with World(small_config()) as w:
        yield w


def observe(world, faults, k=0, seed=0, injector=None):
    injector = injector or F.FaultInjector(tuple(faults), seed, PERIOD_S)
    return injector.observe(k, world, world.render)


def test_an_injector_with_no_active_fault_delivers_the_render_untouched(world):
    image, injected = observe(world, [F.Noise(F.Window(5.0, 6.0), std=10.0)])
    assert np.array_equal(image, world.render())
    assert injected.active == () and injected.image_age_ticks == 0 and not injected.frame_repeated


def test_an_occluded_marker_vanishes_and_the_others_stay(world):
    clean = world.render()
    image, injected = observe(world, [F.Occlusion(ALWAYS, markers=(1,))])
    assert len(disc_centroids(clean)) == 4 and len(disc_centroids(image)) == 3
    c = np.rint(world.project_markers()[1]).astype(int)
    assert image[c[1], c[0]] == 217 and injected.occluded_markers == (1,)
    others = np.abs(image.astype(int) - clean) > 0
    assert not others[:, : c[0] - 20].any()  # nothing changed left of marker 1's neighbourhood


def test_a_region_occlusion_fills_the_rectangle_with_its_grey(world):
    image, _ = observe(world, [F.Occlusion(ALWAYS, region_px=(10, 20, 30, 5), grey=40)])
    assert np.all(image[20:25, 10:40] == 40) and not np.all(image[25:30, 10:40] == 40)


def test_gaussian_noise_has_the_requested_std_and_follows_the_seed(world):
    clean = world.render().astype(float)
    noisy, _ = observe(world, [F.Noise(ALWAYS, std=6.0)], seed=3)
    again, _ = observe(world, [F.Noise(ALWAYS, std=6.0)], seed=3)
    other, _ = observe(world, [F.Noise(ALWAYS, std=6.0)], seed=4)
    plate = (clean > 150) & (clean < 250)  # away from saturation
    assert abs(np.std(noisy[plate] - clean[plate]) - 6.0) < 0.3
    assert np.array_equal(noisy, again) and not np.array_equal(noisy, other)


def test_salt_and_pepper_hits_the_requested_fraction_of_pixels(world):
    clean = world.render()
    image, _ = observe(world, [F.Noise(ALWAYS, model="salt_pepper", rate=0.1)])
    hit = (image != clean) | (image == 0) | (image == 255)
    changed = np.mean(image != clean)
    assert 0.05 < changed < 0.1 + 1e-9 and set(np.unique(image[image != clean])) <= {0, 255}
    assert hit.any()


def test_lighting_ramps_in_and_saturates(world):
    clean = world.render().astype(float)
    fault = F.Lighting(F.Window(0.0, 10 * PERIOD_S), gain=1.5, offset=-20.0, ramp_s=4 * PERIOD_S)
    injector = F.FaultInjector((fault,), 0, PERIOD_S)
    half, injected = injector.observe(2, world, world.render)
    assert injected.level == (0.5,)
    expected = np.clip(np.rint(clean * 1.25 - 10.0), 0, 255)
    assert np.max(np.abs(half - expected)) <= 1
    full, _ = injector.observe(5, world, world.render)
    assert full.max() == 255 and np.max(np.abs(full - np.clip(np.rint(clean * 1.5 - 20), 0, 255))) <= 1


def test_motion_blur_smears_the_markers_along_its_direction_only(world):
    clean = world.render()
    image, _ = observe(world, [F.Blur(ALWAYS, length_px=9, angle_deg=0.0)])
    dark_rows_clean = np.flatnonzero((clean < DARK_THRESHOLD).any(axis=1))
    dark_rows = np.flatnonzero((image < 200).any(axis=1))
    assert set(dark_rows) <= set(range(dark_rows_clean.min() - 1, dark_rows_clean.max() + 2))
    assert (image < 200).sum(axis=1).max() > (clean < 200).sum(axis=1).max()  # wider along rows


def test_a_dropped_frame_repeats_the_previous_one(world):
    injector = F.FaultInjector((F.DropFrames(ALWAYS, rate=1.0),), 0, PERIOD_S)
    first, _ = injector.observe(0, world, world.render)
    world.command(np.full(6, 0.01))
    for _ in range(3):
        world.advance()
    second, injected = injector.observe(1, world, world.render)
    assert np.array_equal(first, second) and injected.frame_repeated and injected.image_age_ticks == 1
    assert not np.array_equal(world.render(), first)


def test_latency_delivers_the_image_k_ticks_old(world):
    injector = F.FaultInjector((F.Latency(ALWAYS, frames=2),), 0, PERIOD_S)
    renders = []
    world.command(np.full(6, 0.01))
    for k in range(4):
        renders.append(world.render())
        image, injected = injector.observe(k, world, world.render)
        world.advance()
    assert np.array_equal(image, renders[1]) and injected.image_age_ticks == 2


def test_a_camera_bump_moves_the_camera_in_its_own_frame_for_good(world):
    before = world.w_T_c()
    bump = F.bump_transform((0.01, 0.0, 0.0), (0.0, 2.0, 0.0))
    injector = F.FaultInjector((F.CameraBump(F.Window(PERIOD_S, 1e9), bump),), 0, PERIOD_S)
    injector.observe(0, world, world.render)
    np.testing.assert_allclose(world.w_T_c(), before)
    _, injected = injector.observe(1, world, world.render)
    np.testing.assert_allclose(world.w_T_c(), before @ bump, atol=1e-12)
    injector.observe(2, world, world.render)  # once only
    np.testing.assert_allclose(world.w_T_c(), before @ bump, atol=1e-12)
    assert injected.active == ("camera_bump[0]",)


def test_actuator_faults_act_on_their_joint_within_their_window():
    faults = (F.Actuator(F.Window(1.0, 2.0), joint=4, stuck=True),
              F.Actuator(F.Window(1.5, 2.0), joint=0, gain=0.5, offset_rad=0.01))
    injector = F.FaultInjector(faults, 0, PERIOD_S)
    u = np.arange(1.0, 7.0)
    assert np.array_equal(injector.command(0.5, u)[0], u)
    assert injector.command(1.2, u)[0].tolist() == [1, 2, 3, 4, 0, 6]
    out, active = injector.command(1.7, u)
    assert out.tolist() == [0.51, 2, 3, 4, 0, 6] and active == ["actuator[0]", "actuator[1]"]


def test_the_blur_kernel_is_a_normalised_line():
    k = F.Blur(ALWAYS, length_px=7, angle_deg=90.0).kernel()
    assert k.shape == (7, 7) and abs(k.sum() - 1.0) < 1e-6 and np.count_nonzero(k[:, 3]) == 7
    assert cv2.countNonZero(k) == 7
