"""The fault layer: each fault does to the image or the command what its definition says."""

from __future__ import annotations

import dataclasses
import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from sim_helpers import DARK_THRESHOLD, disc_centroids, small_config

from avs_cli.sim import faults as F
from avs_cli.sim.world import World

PERIOD_S = 0.033
ALWAYS = F.Window(0.0, 1e9)
PAPER_BLUR = Path(__file__).resolve().parents[2] / "scenarios" / "faults" / "blur.yaml"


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


# ---- the noise bank (one draw per run, a fresh arrangement per tick) ----------------------
GREY = 128


def bank_frames(fault, ticks, shape=(128, 128), seed=0):
    """``ticks`` noise fields (float, grey levels) the bank lays on a flat mid-grey image."""
    bank = F.NoiseBank(fault, np.random.default_rng(seed), shape, F.NOISE_BANK_FRAMES)
    flat = np.full(shape, GREY, np.uint8)
    return np.array([bank.apply(flat).astype(float) - GREY for _ in range(ticks)])


def correlation(a, b):
    a, b = a - a.mean(), b - b.mean()
    return float((a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum()))


def test_bank_noise_has_the_rounded_gaussian_marginal_of_its_std():
    noise = bank_frames(F.Noise(ALWAYS, std=6.0), 30)
    # the bank holds 8 x 128 x 128 samples: standard errors 0.017 (mean, std), 0.0012 (fraction)
    assert np.all(noise == np.rint(noise)) and abs(noise.mean()) < 0.06
    assert abs(noise.std() - np.sqrt(6.0**2 + 1 / 12)) < 0.06  # rounding adds 1/12 to the variance
    within = float(math.erf(6.5 / 6.0 / math.sqrt(2)))  # P(|round(6 z)| <= 6)
    assert abs(np.mean(np.abs(noise) <= 6) - within) < 0.005


def test_bank_noise_is_uncorrelated_between_neighbouring_pixels_and_between_ticks():
    noise = bank_frames(F.Noise(ALWAYS, std=6.0), 30)
    assert abs(correlation(noise[:, :, 1:], noise[:, :, :-1])) < 0.02  # along the rows
    assert abs(correlation(noise[:, 1:], noise[:, :-1])) < 0.02  # down the columns
    for lag in (1, 2, 5):
        assert abs(correlation(noise[lag:], noise[:-lag])) < 0.01, lag  # the same pixel later


def test_no_tick_of_bank_noise_is_a_slightly_shifted_copy_of_another():
    # what would pull a template match: tick j's field ~ tick i's moved by a few pixels
    noise = bank_frames(F.Noise(ALWAYS, std=6.0), 16, shape=(96, 96))
    worst = 0.0
    for i in range(len(noise)):
        for j in range(i + 1, len(noise)):
            for dy in range(-3, 4):
                for dx in range(-3, 4):
                    a = noise[i][max(0, dy):96 + min(0, dy), max(0, dx):96 + min(0, dx)]
                    b = noise[j][max(0, -dy):96 + min(0, -dy), max(0, -dx):96 + min(0, -dx)]
                    worst = max(worst, abs(correlation(a, b)))
    assert worst < 0.08  # one standard error is 0.0104; a shifted copy would give 1


def test_bank_salt_and_pepper_hits_its_rate_half_salt_half_pepper():
    noise = bank_frames(F.Noise(ALWAYS, model="salt_pepper", rate=0.1), 10)
    salt, pepper = np.mean(noise == 255 - GREY), np.mean(noise == -GREY)
    assert abs(salt - 0.05) < 0.004 and abs(pepper - 0.05) < 0.004
    assert np.mean(noise != 0) == pytest.approx(salt + pepper)


def test_bank_noise_saturates_exactly_like_adding_it_and_clipping():
    def bank():  # two banks of one seed lay the same fields
        return F.NoiseBank(F.Noise(ALWAYS, std=20.0), np.random.default_rng(1), (64, 64), F.NOISE_BANK_FRAMES)

    noise = bank().apply(np.full((64, 64), 128, np.uint8)).astype(int) - 128  # |n| < 128: unclipped
    ramp = np.tile(np.linspace(0, 255, 64).astype(np.uint8), (64, 1))
    out = bank().apply(ramp)
    assert (out == 0).any() and (out == 255).any()
    assert np.array_equal(out, np.clip(ramp.astype(int) + noise, 0, 255))


def test_an_injectors_noise_is_the_same_for_the_same_seed_tick_after_tick(world):
    def run(seed):
        injector = F.FaultInjector((F.Noise(ALWAYS, std=6.0),), seed, PERIOD_S)
        return [injector.observe(k, world, world.render)[0] for k in range(4)]

    a, b, c = run(3), run(3), run(4)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=True))
    assert not any(np.array_equal(x, y) for x, y in zip(a, c, strict=True))
    assert not np.array_equal(a[0], a[1])  # a new arrangement every tick


# ---- the blur's box path -----------------------------------------------------------------
@pytest.mark.parametrize("angle_deg", [0.0, 90.0, 180.0, -90.0, 270.0, 360.0, 0.5])
@pytest.mark.parametrize("length_px", [2, 3, 5, 7, 8, 11, 31])
def test_an_axis_aligned_blur_is_a_box_filter_equal_to_filtering_with_its_kernel(length_px, angle_deg):
    blur = F.Blur(ALWAYS, length_px=length_px, angle_deg=angle_deg)
    assert F._line_filter(length_px, angle_deg).box  # the box path is taken
    image = (np.random.default_rng(length_px).random((48, 64)) * 255).astype(np.uint8)
    reference = cv2.filter2D(image, -1, blur.kernel(), borderType=cv2.BORDER_REPLICATE)
    # stated tolerance: 1 grey level where the sum falls on a half; none is seen here
    assert np.max(np.abs(blur.apply(image).astype(int) - reference)) <= 1
    assert np.mean(blur.apply(image) != reference) < 1e-3


# ---- the blur's sum of shifted images (oblique lines) ---------------------------------------
@pytest.mark.parametrize("length_px, angle_deg", [(7, 30.0), (7, 45.0), (15, 45.0), (11, -60.0), (31, 30.0)])
def test_an_oblique_blur_equals_filtering_with_its_kernel_at_a_paper_size_image(length_px, angle_deg):
    blur = F.Blur(ALWAYS, length_px=length_px, angle_deg=angle_deg)
    assert not F._line_filter(length_px, angle_deg).box  # the sum path is taken
    image = (np.random.default_rng(0).random((512, 512)) * 255).astype(np.uint8)
    expected = cv2.filter2D(image, -1, blur.kernel(), borderType=cv2.BORDER_REPLICATE)
    # stated tolerance: 1 grey level where the sum falls on a half
    assert np.max(np.abs(blur.apply(image).astype(int) - expected)) <= 1
    assert np.mean(blur.apply(image) != expected) < 1e-3


@settings(max_examples=300, deadline=None)
@given(length_px=st.integers(2, 31), angle_deg=st.floats(-180.0, 180.0),
       shape=st.tuples(st.integers(1, 40), st.integers(1, 50)), seed=st.integers(0, 2**32 - 1))
def test_a_blur_at_any_length_and_angle_is_within_a_grey_level_of_filtering_with_its_kernel(
        length_px, angle_deg, shape, seed):
    blur = F.Blur(ALWAYS, length_px=length_px, angle_deg=angle_deg)
    image = np.random.default_rng(seed).integers(0, 256, shape, dtype=np.uint8)
    expected = cv2.filter2D(image, -1, blur.kernel(), borderType=cv2.BORDER_REPLICATE)
    result = blur.apply(image)
    assert result.dtype == np.uint8 and result.shape == image.shape
    assert np.max(np.abs(result.astype(int) - expected)) <= 1


@pytest.mark.parametrize("length_px, angle_deg", [(7, 30.0), (31, 30.0), (21, -75.0), (31, 45.0)])
def test_a_blurred_bright_pixel_is_the_kernel_footprint_mirrored(length_px, angle_deg):
    blur = F.Blur(ALWAYS, length_px=length_px, angle_deg=angle_deg)
    kernel = blur.kernel()
    taps = np.count_nonzero(kernel)
    image = np.zeros((64, 64), np.uint8)
    image[32, 32] = taps  # each tap then adds exactly 1 grey level
    # correlation: the output is the kernel turned half a turn, centred on the pixel
    half = kernel.shape[0] // 2
    expected = np.zeros_like(image)
    expected[32 - half:32 + half + 1, 32 - half:32 + half + 1] = kernel[::-1, ::-1] > 0
    assert np.array_equal(blur.apply(image), expected)


def test_an_oblique_blur_of_a_colour_image_blurs_each_channel_as_filtering_with_its_kernel():
    blur = F.Blur(ALWAYS, length_px=17, angle_deg=-20.0)
    image = np.random.default_rng(2).integers(0, 256, (40, 50, 3), dtype=np.uint8)
    expected = cv2.filter2D(image, -1, blur.kernel(), borderType=cv2.BORDER_REPLICATE)
    result = blur.apply(image)
    assert result.shape == image.shape and np.max(np.abs(result.astype(int) - expected)) <= 1


# ---- the blur over a flat surround --------------------------------------------------------
@settings(max_examples=300, deadline=None)
@given(length_px=st.integers(2, 31), angle_deg=st.floats(-180.0, 180.0),
       shape=st.tuples(st.integers(1, 120), st.integers(1, 120)), level=st.integers(0, 255),
       box=st.tuples(st.floats(0, 1), st.floats(0, 1), st.floats(0, 0.6), st.floats(0, 0.6)),
       seed=st.integers(0, 2**32 - 1))
def test_a_blur_of_an_image_with_a_flat_surround_is_bit_for_bit_the_whole_images_filter(
        length_px, angle_deg, shape, level, box, seed):
    # something anywhere (at the border too) on one grey level: only near it is filtered
    rows, cols = shape
    image = np.full(shape, level, np.uint8)
    y, x = int(box[0] * (rows - 1)), int(box[1] * (cols - 1))
    h, w = max(1, int(box[2] * rows)), max(1, int(box[3] * cols))
    image[y:y + h, x:x + w] = np.random.default_rng(seed).integers(0, 256, image[y:y + h, x:x + w].shape)
    blur = F.Blur(ALWAYS, length_px=length_px, angle_deg=angle_deg)
    line = F._line_filter(length_px, angle_deg)
    expected = F._filter(image, line)
    assert np.array_equal(blur.apply(image), expected)
    assert np.array_equal(blur.apply(image.copy(), in_place=True), expected)  # as the fault layer calls it


@settings(max_examples=300, deadline=None)
@given(shape=st.tuples(st.integers(1, 70), st.integers(1, 70)), level=st.integers(0, 255),
       spots=st.lists(st.tuples(st.floats(0, 1), st.floats(0, 1), st.integers(0, 255)), max_size=4),
       strided=st.booleans())
def test_the_differing_box_holds_every_pixel_off_the_level_and_little_more(shape, level, spots, strided):
    image = np.full(shape, level, np.uint8)
    for fy, fx, grey in spots:
        image[int(fy * (shape[0] - 1)), int(fx * (shape[1] - 1))] = grey
    if strided:
        image = np.full((shape[0], shape[1] + 3), level, np.uint8)[:, :shape[1]]
        for fy, fx, grey in spots:
            image[int(fy * (shape[0] - 1)), int(fx * (shape[1] - 1))] = grey
    rows, cols = np.nonzero(image != level)
    found = F._differing_box(image, level)
    if rows.size == 0:
        assert found is None
        return
    x, y, w, h = found
    assert (y, y + h) == (rows.min(), rows.max() + 1)  # rows: tight
    assert x <= cols.min() and cols.max() < x + w  # columns: whole words of 4 at most
    assert cols.min() - x < 4 and x + w - 1 - cols.max() < 4 and 0 <= x and x + w <= image.shape[1]


def test_a_noise_free_render_is_filtered_near_the_target_only_and_exactly():
    from avs_cli.experiment import plant
    from avs_cli.experiment.scenario import load_scenario

    with World(plant.sim_config(load_scenario(PAPER_BLUR))) as paper:
        image = paper.render()  # 512 x 512, the target 177 px across
    for length_px, angle_deg in ((7, 30.0), (31, 30.0), (15, 0.0)):
        line = F._line_filter(length_px, angle_deg)
        surround = F._surround(image, line)
        assert surround is not None  # the flat surround is seen
        (top, bottom, left, right), _ = surround
        assert (bottom - top) * (right - left) < 0.5 * image.size
        assert np.array_equal(F.Blur(ALWAYS, length_px=length_px, angle_deg=angle_deg).apply(image),
                              F._filter(image, line))


@settings(max_examples=200, deadline=None)
@given(length_px=st.integers(2, 31), angle_deg=st.floats(-180.0, 180.0),
       shape=st.tuples(st.integers(2, 90), st.integers(2, 90)), level=st.integers(0, 255),
       box=st.tuples(st.floats(0, 1), st.floats(0, 1), st.floats(0, 0.6), st.floats(0, 0.6)),
       grow=st.tuples(*[st.integers(0, 12)] * 4), seed=st.integers(0, 2**32 - 1))
def test_a_blur_told_where_the_render_drew_is_bit_for_bit_the_whole_images_filter(
        length_px, angle_deg, shape, level, box, grow, seed):
    # ``drawn`` is any box holding what differs (the renderer's may be larger): the same result
    rows, cols = shape
    image = np.full(shape, level, np.uint8)
    y, x = int(box[0] * (rows - 1)), int(box[1] * (cols - 1))
    h, w = max(1, int(box[2] * rows)), max(1, int(box[3] * cols))
    image[y:y + h, x:x + w] = np.random.default_rng(seed).integers(0, 256, image[y:y + h, x:x + w].shape)
    x0, y0 = max(0, x - grow[0]), max(0, y - grow[1])
    drawn = (x0, y0, min(cols, x + w + grow[2]) - x0, min(rows, y + h + grow[3]) - y0)
    blur = F.Blur(ALWAYS, length_px=length_px, angle_deg=angle_deg)
    expected = F._filter(image, F._line_filter(length_px, angle_deg))
    assert np.array_equal(blur.apply(image.copy(), in_place=True, drawn=drawn), expected)
    assert np.array_equal(blur.apply(np.full(shape, level, np.uint8), drawn=(0, 0, 0, 0)),
                          F._filter(np.full(shape, level, np.uint8), F._line_filter(length_px, angle_deg)))


def test_the_warp_camera_says_where_it_drew_and_the_fault_layer_blurs_from_it_exactly():
    from avs_cli.experiment import plant
    from avs_cli.experiment.scenario import load_scenario
    from avs_cli.sim.warp_camera import BACKGROUND_GREY

    blur = F.Blur(ALWAYS, length_px=31, angle_deg=60.0)
    with World(plant.sim_config(load_scenario(PAPER_BLUR))) as paper:
        image = paper.render()
        x, y, w, h = paper.drawn_box()
        outside = np.ones(image.shape, bool)
        outside[y:y + h, x:x + w] = False
        assert 0 < w * h < 0.5 * image.size and np.all(image[outside] == BACKGROUND_GREY)
        injector = F.FaultInjector((blur,), 0, PERIOD_S)
        for k in range(3):
            seen, _ = injector.observe(k, paper, paper.render)  # the arm holds still: one image
            assert np.array_equal(seen, F._filter(paper.render(), F._line_filter(31, 60.0)))
        # another render of the world (here: the target drawn elsewhere) is read, not trusted
        shifted = np.roll(image, (60, -90), axis=(0, 1))
        seen, _ = F.FaultInjector((blur,), 0, PERIOD_S).observe(0, paper, lambda: shifted.copy())
        assert np.array_equal(seen, F._filter(shifted, F._line_filter(31, 60.0)))
    config = small_config()
    with World(dataclasses.replace(config, camera=dataclasses.replace(config.camera, renderer="pybullet"))) as other:
        other.render()
        assert other.drawn_box() is None  # pybullet's renderer does not say: the blur reads the image


def test_the_scene_side_faults_act_as_light_optics_sensor_whatever_order_they_are_listed_in():
    # listed noise first: the blur still comes before it, so it does not smooth the noise, and
    # the occluder (here a region) is drawn before the blur, whose edge it blurs
    def render():
        return np.full((64, 80), 128, np.uint8)

    listed = (F.Noise(ALWAYS, std=6.0), F.Blur(ALWAYS, length_px=15, angle_deg=30.0),
              F.Occlusion(ALWAYS, region_px=(20, 20, 20, 20), grey=40))
    image, injected = F.FaultInjector(listed, 0, PERIOD_S).observe(0, None, render)
    assert injected.active == ("occlusion[2]", "blur[1]", "noise[0]")
    flat = image[45:, :].astype(float) - 128.0  # away from the occluder and its blurred edge
    assert flat.std() == pytest.approx(np.sqrt(36 + 1 / 12), rel=0.1)  # unsmoothed (blurred: ~1.6)
    edge = image[20:40, 14:20].astype(float)  # the occluder's left edge, smeared by the blur
    assert 45 < np.median(edge) < 120


def test_the_sums_reuse_their_buffers_across_shapes_and_plans():
    # a moving target's crop changes shape every tick, and two blurs' plans need different
    # numbers of buffers: every call gets buffers big enough, and the same answer as a fresh one
    rng = np.random.default_rng(5)
    three, four = F._line_filter(11, 30.0), F._line_filter(31, 30.0)  # 3 and 4 buffers
    assert (three.plan.buffers, four.plan.buffers) == (3, 4)
    F._WORKSPACE.buffers = []
    # big with three buffers, then small with four (a fourth, small buffer), then medium with four
    for line, shape in ((three, (120, 120)), (four, (20, 20)), (four, (60, 60)), (three, (90, 30)),
                        (four, (130, 125))):
        image = rng.integers(0, 256, shape, dtype=np.uint8)
        result = F._sum_shifted(image, line)
        held = F._WORKSPACE.buffers
        F._WORKSPACE.buffers = []  # fresh buffers
        assert np.array_equal(result, F._sum_shifted(image, line))
        F._WORKSPACE.buffers = held


def test_a_noisy_image_or_a_flat_one_is_handled_whole():
    line = F._line_filter(15, 30.0)
    noisy = np.random.default_rng(0).integers(0, 256, (64, 64), dtype=np.uint8)
    assert F._surround(noisy, line) is None
    flat = np.full((64, 64), 77, np.uint8)
    assert np.array_equal(F.Blur(ALWAYS, length_px=15, angle_deg=30.0).apply(flat), flat)
    big = np.full((64, 64), 9, np.uint8)
    big[2:60, 3:61] = noisy[2:60, 3:61]  # what differs covers most of it: filtered whole
    assert F._surround(big, line) is None


def test_an_oblique_blur_gives_the_same_image_every_time_and_leaves_its_input_alone():
    blur = F.Blur(ALWAYS, length_px=21, angle_deg=33.0)
    image = np.random.default_rng(1).integers(0, 256, (96, 128), dtype=np.uint8)
    before = image.copy()
    first = blur.apply(image)
    F.Blur(ALWAYS, length_px=9, angle_deg=-50.0).apply(image[:40, :30])  # other buffers between
    assert np.array_equal(blur.apply(image), first) and np.array_equal(image, before)
    assert not np.shares_memory(first, blur.apply(image))  # each call returns its own image


def test_a_skipped_frame_delivers_nothing_new_and_says_so(world):
    injector = F.FaultInjector((F.DropFrames(ALWAYS, rate=1.0, mode="skip"),), 0, PERIOD_S)
    first, injected = injector.observe(0, world, world.render)
    assert not injected.frame_skipped  # the first tick is never dropped: the servo registers on it
    world.command(np.full(6, 0.01))
    for _ in range(3):
        world.advance()
    held, injected = injector.observe(1, world, world.render)
    assert injected.frame_skipped and not injected.frame_repeated and injected.image_age_ticks == 1
    assert np.array_equal(held, first)  # the image the servo still holds, for the log
