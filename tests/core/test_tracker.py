"""Specification of the minimum-SAD template tracker (paper §4.1)."""

from __future__ import annotations

import contextlib
import shutil
import sysconfig
from collections.abc import Iterator

import cv2
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.lib.stride_tricks import sliding_window_view

from avs_cli.core import tracker as tracker_module
from avs_cli.core.tracker import (
    TrackerConfig,
    TrackerState,
    detect_markers,
    register,
    sad_surfaces,
    track,
)
from avs_cli.errors import ServoError

SIZE = 512
#: marker centres (column, row) [px], deliberately non-integer, a square slightly rotated
CENTRES = np.array([[150.3, 140.6], [362.7, 151.2], [351.4, 365.9], [139.8, 352.25]])
#: sub-pixel bits for cv2.circle(shift=...)
AA_SHIFT = 4
DISC_RADIUS_PX = 8.0
BLOB_SIGMA_PX = 3.0
BLOB_DEPTH = 200.0
#: the tracker's two searches: the compiled one (where it is built) and numpy's
SEARCHES = ("compiled", "numpy") if tracker_module._sad is not None else ("numpy",)


@contextlib.contextmanager
def search(name: str) -> Iterator[None]:
    """Track with the named search: the numpy one by taking the compiled one away."""
    compiled = tracker_module._sad
    if name == "numpy":
        tracker_module._sad = None
    try:
        yield
    finally:
        tracker_module._sad = compiled


def disc_image(centres: np.ndarray, radius: float = DISC_RADIUS_PX) -> np.ndarray:
    """White 512×512 image with dark anti-aliased discs at sub-pixel ``centres`` (P, 2)."""
    image = np.full((SIZE, SIZE), 255, np.uint8)
    scale = 1 << AA_SHIFT
    for col, row in centres:
        centre = (round(col * scale), round(row * scale))
        cv2.circle(image, centre, round(radius * scale), 0, -1, cv2.LINE_AA, shift=AA_SHIFT)
    return image


def blob_image(centres: np.ndarray) -> np.ndarray:
    """White 512×512 image with dark Gaussian blobs at ``centres`` (P, 2): an exact sub-pixel
    shift of the scene is a shift of ``centres``."""
    darkness = np.zeros((SIZE, SIZE))
    reach = int(6 * BLOB_SIGMA_PX)  # beyond 6 σ a blob is below half a grey level
    for col, row in centres:
        c0, r0 = int(col) - reach, int(row) - reach
        span = np.arange(2 * reach + 1)
        cols, rows = np.meshgrid(c0 + span, r0 + span)
        blob = np.exp(-((cols - col) ** 2 + (rows - row) ** 2) / (2 * BLOB_SIGMA_PX**2))
        darkness[r0 : r0 + 2 * reach + 1, c0 : c0 + 2 * reach + 1] += blob
    return np.rint(255.0 - BLOB_DEPTH * np.minimum(darkness, 1.0)).astype(np.uint8)


def textured_base(seed: int, size: int = SIZE + 64) -> np.ndarray:
    """Smooth random texture larger than the image, to crop shifted views from."""
    noise = np.random.default_rng(seed).integers(0, 256, (size, size), dtype=np.uint8)
    texture = cv2.GaussianBlur(noise, (0, 0), 2.0)
    return cv2.normalize(texture, None, 0, 255, cv2.NORM_MINMAX)


def view(base: np.ndarray, dx: int, dy: int) -> np.ndarray:
    """The 512×512 view in which the scene appears moved by (+dx, +dy) px."""
    margin = (base.shape[0] - SIZE) // 2
    return base[margin - dy : margin - dy + SIZE, margin - dx : margin - dx + SIZE].copy()


def brute_force_sad(region: np.ndarray, template: np.ndarray) -> np.ndarray:
    """Reference SAD surface: every placement, in int64, no tricks."""
    windows = sliding_window_view(region, template.shape).astype(np.int64)
    return np.abs(windows - template.astype(np.int64)).sum(axis=(2, 3))


def test_detection_finds_the_four_markers_top_left_top_right_bottom_right_bottom_left():
    shuffled = CENTRES[[2, 0, 3, 1]]
    points = detect_markers(disc_image(shuffled), TrackerConfig())
    np.testing.assert_allclose(points, CENTRES, atol=0.25)  # binary-blob centroids


def test_detection_ignores_dark_specks_smaller_than_the_minimum_area():
    image = disc_image(CENTRES)
    image[250:252, 250:252] = 0
    points = detect_markers(image, TrackerConfig())
    np.testing.assert_allclose(points, CENTRES, atol=0.25)  # binary-blob centroids


def test_too_few_markers_raises_a_servo_error_that_names_the_threshold():
    image = disc_image(CENTRES[:3])
    message = r"found 3 dark markers in the first image, need 4: check tracker\.dark_threshold"
    with pytest.raises(ServoError, match=message):
        detect_markers(image, TrackerConfig())


def test_a_template_that_would_leave_the_image_cannot_be_registered():
    image = disc_image(CENTRES)
    with pytest.raises(ServoError, match="leaves the 512x512 image"):
        register(image, np.array([[5.0, 200.0]]), TrackerConfig())


def test_an_even_template_side_is_rejected():
    with pytest.raises(ServoError, match="template_px must be a positive odd integer"):
        TrackerConfig(template_px=20)


def test_the_unmoved_first_image_returns_the_registered_points_exactly():
    image = disc_image(CENTRES)
    config = TrackerConfig()
    points0 = detect_markers(image, config)
    _, points, scores, lost = track(register(image, points0, config), image, config)
    np.testing.assert_array_equal(points, points0)
    np.testing.assert_array_equal(scores, 0.0)
    assert not lost.any()


@pytest.mark.parametrize("dx, dy", [(0, 0), (3, -2), (-12, 12), (7, 11), (-5, -9)])
def test_tracking_recovers_integer_shifts_exactly(dx, dy):
    base = textured_base(seed=1)
    config = TrackerConfig()
    points0 = np.array([[100.0, 100.0], [400.0, 120.0], [390.0, 410.0], [110.0, 380.0]])
    state = register(view(base, 0, 0), points0, config)
    _, points, scores, lost = track(state, view(base, dx, dy), config)
    np.testing.assert_array_equal(points, points0 + [dx, dy])
    np.testing.assert_array_equal(scores, 0.0)
    assert not lost.any()


@settings(max_examples=40, deadline=None)
@given(
    dx=st.floats(-3.0, 3.0, allow_nan=False),
    dy=st.floats(-3.0, 3.0, allow_nan=False),
)
def test_tracking_recovers_subpixel_shifts_of_gaussian_blobs_within_0_15_px(dx, dy):
    config = TrackerConfig()
    state = register(blob_image(CENTRES), CENTRES, config)
    _, points, _, lost = track(state, blob_image(CENTRES + [dx, dy]), config)
    assert not lost.any()
    np.testing.assert_allclose(points, CENTRES + [dx, dy], atol=0.15)


@settings(max_examples=40, deadline=None)
@given(
    dx=st.floats(-3.0, 3.0, allow_nan=False),
    dy=st.floats(-3.0, 3.0, allow_nan=False),
)
def test_tracking_recovers_subpixel_shifts_of_antialiased_discs_within_0_2_px(dx, dy):
    # A disc's SAD grows linearly with the shift (a V, not a parabola): the parabola vertex is
    # biased by up to ~0.09 px, plus the 1/16 px rounding and the rasterisation of cv2.circle.
    config = TrackerConfig()
    state = register(disc_image(CENTRES), CENTRES, config)
    _, points, _, lost = track(state, disc_image(CENTRES + [dx, dy]), config)
    assert not lost.any()
    np.testing.assert_allclose(points, CENTRES + [dx, dy], atol=0.2)


def test_without_subpixel_refinement_the_points_move_by_whole_pixels():
    config = TrackerConfig(subpixel=False)
    state = register(blob_image(CENTRES), CENTRES, config)
    _, points, _, _ = track(state, blob_image(CENTRES + [1.3, -0.8]), config)
    steps = points - CENTRES
    np.testing.assert_allclose(steps, np.rint(steps), atol=1e-12)


def test_the_score_is_the_mean_absolute_difference_per_template_pixel():
    base = textured_base(seed=2)
    config = TrackerConfig(subpixel=False)
    col, row = 200, 210
    state = register(view(base, 0, 0), np.array([[col, row]], float), config)
    image = view(base, 0, 0)
    image[row, col] = 0 if image[row, col] >= 128 else 255
    changed = abs(int(image[row, col]) - int(base[row + 32, col + 32]))
    _, points, scores, lost = track(state, image, config)
    np.testing.assert_array_equal(points, [[col, row]])
    np.testing.assert_allclose(scores, [changed / config.template_px**2])
    assert not lost.any()


def test_a_template_moved_beyond_the_search_window_is_lost_and_keeps_its_last_position():
    config = TrackerConfig()
    state = register(disc_image(CENTRES), CENTRES, config)
    moved = CENTRES.copy()
    moved[1] += [config.search_px + config.template_px, 0.0]
    new_state, points, _, lost = track(state, disc_image(moved), config)
    np.testing.assert_array_equal(lost, [False, True, False, False])
    np.testing.assert_array_equal(points[1], CENTRES[1])
    np.testing.assert_array_equal(new_state.positions[1], CENTRES[1])


def test_an_occluded_template_is_lost_while_the_others_are_tracked():
    config = TrackerConfig()
    image = disc_image(CENTRES)
    state = register(image, CENTRES, config)
    occluded = disc_image(CENTRES + [1.0, 2.0])
    col, row = np.rint(CENTRES[2] + [1.0, 2.0]).astype(int)
    occluded[row - 20 : row + 21, col - 20 : col + 21] = 255
    _, points, scores, lost = track(state, occluded, config)
    np.testing.assert_array_equal(lost, [False, False, True, False])
    assert scores[2] > config.lost_score
    np.testing.assert_array_equal(points[2], CENTRES[2])
    np.testing.assert_allclose(points[[0, 1, 3]], CENTRES[[0, 1, 3]] + [1.0, 2.0], atol=0.15)


def test_a_template_whose_window_leaves_the_image_is_lost_and_keeps_its_last_position():
    config = TrackerConfig()
    image = disc_image(CENTRES)
    state = register(image, CENTRES, config)
    off_image = TrackerState(
        templates=state.templates,
        positions=np.array([[-100.0, -100.0], *CENTRES[1:]]),
        offsets=state.offsets,
        tiles=state.tiles,
    )
    _, points, scores, lost = track(off_image, image, config)
    np.testing.assert_array_equal(lost, [True, False, False, False])
    assert np.isnan(scores[0])
    np.testing.assert_array_equal(points[0], [-100.0, -100.0])


def test_the_search_window_is_clipped_at_the_image_border():
    base = textured_base(seed=3)
    config = TrackerConfig()
    half = config.template_px // 2
    points0 = np.array([[half + 2.0, half + 3.0]])  # window reaches beyond the top-left corner
    state = register(view(base, 0, 0), points0, config)
    _, points, _, lost = track(state, view(base, -2, 4), config)
    np.testing.assert_array_equal(points, points0 + [-2, 4])
    assert not lost.any()


def test_track_returns_a_new_state_and_leaves_the_input_state_unchanged():
    config = TrackerConfig()
    state = register(blob_image(CENTRES), CENTRES, config)
    positions_before = state.positions.copy()
    new_state, points, _, _ = track(state, blob_image(CENTRES + [2.0, 1.0]), config)
    assert new_state is not state
    np.testing.assert_array_equal(state.positions, positions_before)
    np.testing.assert_array_equal(new_state.positions, points)
    assert not np.shares_memory(new_state.positions, points)


def test_a_second_frame_searches_around_the_last_position():
    config = TrackerConfig()
    state = register(blob_image(CENTRES), CENTRES, config)
    step = np.array([10.0, -10.0])  # two steps of 10 px: the total 20 px exceeds ±search_px
    state, _, _, _ = track(state, blob_image(CENTRES + step), config)
    _, points, _, lost = track(state, blob_image(CENTRES + 2 * step), config)
    assert not lost.any()
    np.testing.assert_allclose(points, CENTRES + 2 * step, atol=0.15)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    count=st.integers(1, 5),
    side=st.sampled_from([1, 3, 7, 21]),
    extra_rows=st.integers(0, 30),
    extra_cols=st.integers(0, 30),
)
def test_the_sad_surfaces_equal_a_brute_force_sad_on_random_images(
    seed, count, side, extra_rows, extra_cols
):
    rng = np.random.default_rng(seed)
    regions = rng.integers(0, 256, (count, side + extra_rows, side + extra_cols), dtype=np.uint8)
    templates = rng.integers(0, 256, (count, side, side), dtype=np.uint8)
    tiles = np.repeat(templates.reshape(count, 1, -1), (extra_rows + 1) * (extra_cols + 1), axis=1)
    surfaces = sad_surfaces(regions, tiles)
    for region, template, surface in zip(regions, templates, surfaces):
        np.testing.assert_array_equal(surface, brute_force_sad(region, template))


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), dx=st.integers(-12, 12), dy=st.integers(-12, 12))
def test_the_picked_match_is_the_brute_force_minimum_sad_on_noisy_textured_images(seed, dx, dy):
    rng = np.random.default_rng(seed)
    base = textured_base(seed % 1000)
    config = TrackerConfig(subpixel=False, lost_score=255.0)
    points0 = np.array([[150.0, 160.0], [330.0, 300.0]])
    state = register(view(base, 0, 0), points0, config)
    noise = rng.integers(-40, 41, (SIZE, SIZE))
    image = np.clip(view(base, dx, dy).astype(int) + noise, 0, 255).astype(np.uint8)
    _, points, scores, _ = track(state, image, config)
    half, reach = config.template_px // 2, config.search_px
    for template, (col, row), point, score in zip(
        state.templates, points0.astype(int), points, scores
    ):
        lo_row, lo_col = row - reach - half, col - reach - half
        region = image[lo_row : row + reach + half + 1, lo_col : col + reach + half + 1]
        sad = brute_force_sad(region, template)
        best_row, best_col = np.unravel_index(np.argmin(sad), sad.shape)
        np.testing.assert_array_equal(point, [col - reach + best_col, row - reach + best_row])
        assert score == sad.min() / template.size


def reference_track(
    state: TrackerState, image: np.ndarray, config: TrackerConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The module docstring, literally: brute-force SAD over each clipped window, first
    row-major minimum, parabola per axis; the same float operations in the same order."""
    half, reach = config.template_px // 2, config.search_px
    rows, cols = image.shape
    points = state.positions.copy()
    scores = np.full(len(points), np.nan)
    lost = np.ones(len(points), dtype=bool)
    for i, (col, row) in enumerate(np.rint(state.positions - state.offsets).astype(int)):
        col_lo, col_hi = max(col - reach, half), min(col + reach, cols - 1 - half)
        row_lo, row_hi = max(row - reach, half), min(row + reach, rows - 1 - half)
        if col_lo > col_hi or row_lo > row_hi:
            continue
        region = image[row_lo - half : row_hi + half + 1, col_lo - half : col_hi + half + 1]
        sad = brute_force_sad(region, state.templates[i])
        best_row, best_col = np.unravel_index(np.argmin(sad), sad.shape)
        sub = [0.0, 0.0]
        for axis, best, line in ((0, best_col, sad[best_row]), (1, best_row, sad[:, best_col])):
            if config.subpixel and sad.min() > 0 and 0 < best < len(line) - 1:
                before, at, after = (float(v) for v in line[best - 1 : best + 2])
                curvature = before - 2.0 * at + after
                if curvature > 0.0:
                    sub[axis] = min(max(0.5 * (before - after) / curvature, -0.5), 0.5)
        scores[i] = float(sad.min()) / config.template_px**2
        if scores[i] <= config.lost_score:
            lost[i] = False
            match = np.array([col_lo + int(best_col) + sub[0], row_lo + int(best_row) + sub[1]])
            points[i] = match + state.offsets[i]
    return points, scores, lost


@settings(max_examples=40, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    side=st.sampled_from([1, 3, 7, 15, 17, 21, 31, 33]),
    reach=st.sampled_from([0, 1, 4, 12]),
    subpixel=st.booleans(),
)
def test_track_is_bit_identical_to_the_brute_force_reference_also_at_borders_and_when_lost(
    seed, side, reach, subpixel
):
    # Guards both searches against the docstring's definition, to the last bit of points and
    # scores: numpy's batched SAD (one pass for all templates, clipped windows padded with stale
    # bytes) and the compiled one (SSE2 rows for sides 17-31, masked past the row; plain C for
    # other sides and where a placement's last row would read past the image's end, as at the
    # bottom-right corner here).
    rng = np.random.default_rng(seed)
    config = TrackerConfig(template_px=side, search_px=reach, subpixel=subpixel, lost_score=30.0)
    size, half = 96, side // 2
    base = cv2.GaussianBlur(rng.integers(0, 256, (size, size), dtype=np.uint8), (0, 0), 1.5)
    inner = rng.uniform(half, size - 1 - half, (3, 2))
    corners = np.array([[half + 1.2, half + 0.3], [size - 1.6 - half, size - 1.0 - half]])
    state = register(base, np.vstack([inner, corners]), config)
    state = TrackerState(  # one template whose whole window is outside the image
        templates=np.concatenate([state.templates, state.templates[:1]]),
        positions=np.vstack([state.positions, [[-50.0, 40.0]]]),
        offsets=np.vstack([state.offsets, [[0.0, 0.0]]]),
        tiles=np.concatenate([state.tiles, state.tiles[:1]]),
    )
    shift = np.float32([[1, 0, rng.uniform(-3, 3)], [0, 1, rng.uniform(-3, 3)]])
    image = cv2.warpAffine(base, shift, (size, size), borderMode=cv2.BORDER_REFLECT)
    image = np.clip(image + rng.integers(-30, 31, image.shape), 0, 255).astype(np.uint8)
    _, scores, lost = both_searches_match_the_reference(state, image, config)
    assert lost[-1] and np.isnan(scores[-1])


def both_searches_match_the_reference(
    state: TrackerState, image: np.ndarray, config: TrackerConfig
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Track with each search and assert the points and scores are :func:`reference_track`'s to
    the last bit, and the lost flags its own; returns the reference (points, scores, lost)."""
    expected = reference_track(state, image, config)
    for name in SEARCHES:
        with search(name):
            _, points, scores, lost = track(state, image, config)
        assert points.tobytes() == expected[0].tobytes(), name
        assert scores.tobytes() == expected[1].tobytes(), name
        np.testing.assert_array_equal(lost, expected[2])
    return expected


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    side=st.sampled_from([3, 11, 17, 21, 31, 33]),
    reach=st.integers(1, 8),
    period=st.integers(2, 7),
    levels=st.sampled_from([2, 3, 256]),
)
def test_the_search_keeps_the_first_minimum_among_exact_ties(seed, side, reach, period, levels):
    # A periodic texture of a few grey levels: the template matches exactly, or equally badly,
    # at several places in its window, and partial sums meet the best-so-far row after row.
    # The compiled search drops a candidate once its rows exceed the best SAD so far; it must
    # keep the first minimum in row-major order all the same, as the brute-force reference.
    rng = np.random.default_rng(seed)
    tile = rng.integers(0, levels, (period, period)).astype(np.uint8) * (255 // max(levels - 1, 1))
    size = 2 * (side + reach) + 24
    base = np.tile(tile, (size // period + 1, size // period + 1))[:size, :size]
    config = TrackerConfig(template_px=side, search_px=reach, lost_score=255.0)
    centre = size / 2.0
    state = register(base, np.array([[centre, centre], [centre - 3.0, centre + 2.0]]), config)
    image = np.roll(base, (int(rng.integers(-2, 3)), int(rng.integers(-2, 3))), axis=(0, 1))
    if rng.random() < 0.5:  # and with noise: near-ties
        image = np.clip(image.astype(int) + rng.integers(-1, 2, image.shape), 0, 255).astype(np.uint8)
    both_searches_match_the_reference(state, image, config)


def test_a_state_registered_with_a_wider_search_tracks_as_one_registered_with_this_search():
    base = textured_base(seed=4)
    points0 = np.array([[100.0, 100.0], [400.0, 120.0], [15.0, 410.0]])
    config = TrackerConfig()
    wide = register(view(base, 0, 0), points0, TrackerConfig(search_px=config.search_px + 3))
    exact = register(view(base, 0, 0), points0, config)
    image = view(base, 4, -3)
    for got, expected in zip(track(wide, image, config)[1:], track(exact, image, config)[1:]):
        np.testing.assert_array_equal(got, expected)


def test_the_compiled_search_is_built_where_a_c_compiler_is():
    # setup.py builds it as optional: without this test a failed build would pass unnoticed,
    # every run silently on the slower numpy search
    compiler = (sysconfig.get_config_var("CC") or "cc").split()[0]
    if shutil.which(compiler) is None:
        pytest.skip(f"no C compiler ({compiler}) here: the tracker uses its numpy search")
    assert tracker_module._sad is not None, "avs_cli.core._sad was not built: reinstall (pip install -e .)"
    from avs_cli.core import recovery

    assert recovery._consistency is not None, "avs_cli.core._consistency was not built: reinstall (pip install -e .)"


@settings(max_examples=200, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    side=st.sampled_from([1, 3, 7, 11, 17, 21, 31, 33]),
    reach=st.integers(0, 9),
    subpixel=st.booleans(),
    score_quantile=st.sampled_from([0.0, 0.25, 0.5, 1.0]),
    shift=st.floats(-80.0, 80.0),
)
def test_both_paths_give_the_same_bits_for_any_config_and_position(seed, side, reach, subpixel, score_quantile, shift):
    # the compiled track (windows, search, refinement in C) against the numpy search with the
    # Python loop: templates near and past the image's edges, half-pixel centres (rounding ties),
    # a score limit at a template's own score, centres that are not finite or far away
    rng = np.random.default_rng(seed)
    rows, cols = int(rng.integers(side + 2, 90)), int(rng.integers(side + 2, 90))
    image = rng.integers(0, 256, (rows, cols)).astype(np.uint8)
    count = 6
    points = np.column_stack([rng.uniform(side // 2, cols - 1 - side // 2, count),
                              rng.uniform(side // 2, rows - 1 - side // 2, count)]).round(1)
    state = register(image, points, TrackerConfig(template_px=side, search_px=reach))
    moved = state.positions + shift * rng.normal(size=(count, 2)) / 20.0
    moved[0] = np.round(moved[0]) + 0.5  # exactly half a pixel: round half to even
    moved[1, 0] = [np.nan, np.inf, -np.inf, 1e300][seed % 4]
    state = type(state)(**{**state.__dict__, "positions": moved})
    frame = np.clip(image.astype(int) + rng.integers(-20, 21, image.shape), 0, 255).astype(np.uint8)
    probe = track(state, frame, TrackerConfig(template_px=side, search_px=reach, lost_score=255.0))[2]
    finite = probe[np.isfinite(probe)]
    lost_score = float(np.quantile(finite, score_quantile)) if finite.size else 10.0
    config = TrackerConfig(template_px=side, search_px=reach, subpixel=subpixel, lost_score=lost_score)
    results = {}
    for name in SEARCHES:
        with search(name):
            results[name] = track(state, frame, config)
    for name, got in results.items():
        for array, expected in zip(got[1:], results["numpy"][1:]):
            assert array.tobytes() == expected.tobytes(), name
        assert got[0].positions.tobytes() == got[1].tobytes()
    assert results["numpy"][3][1]  # the centre that is not finite or far away: lost, score NaN
    assert np.isnan(results["numpy"][2][1])


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), dx=st.integers(-14, 14), dy=st.integers(-14, 14))
def test_both_searches_track_a_sequence_of_noisy_frames_to_the_same_bits(seed, dx, dy):
    # a run's frames: each search window is centred on the last frame's points, so any
    # difference would compound; also templates lost and found again
    rng = np.random.default_rng(seed)
    base = textured_base(seed % 1000)
    config = TrackerConfig(lost_score=25.0)
    points0 = np.array([[30.0, 25.0], [400.0, 120.0], [480.0, 490.0], [110.0, 380.0]])
    states = {name: register(view(base, 0, 0), points0, config) for name in SEARCHES}
    for k in range(8):
        noise = rng.integers(-35, 36, (SIZE, SIZE))
        frame = np.clip(view(base, dx * k // 8, dy * k // 8) + noise, 0, 255).astype(np.uint8)
        results = {}
        for name in SEARCHES:
            with search(name):
                states[name], *results[name] = track(states[name], frame, config)
        for got in results.values():
            for array, expected in zip(got, results["numpy"]):
                assert array.tobytes() == expected.tobytes()


def test_the_compiled_search_refuses_windows_that_leave_the_image():
    if tracker_module._sad is None:
        pytest.skip("the compiled search is not built here")
    image = np.zeros((40, 50), np.uint8)
    templates = np.zeros((1, 7, 7), np.uint8)
    for window in [(2, 3, 10, 10), (3, 3, 47, 10), (3, 3, 10, 37), (5, 5, 4, 10)]:
        with pytest.raises(ValueError, match="window"):
            tracker_module._sad.best(image, 50, templates, 7, [window])
    with pytest.raises(ValueError, match="one window per template"):
        tracker_module._sad.best(image, 50, templates, 7, [])
    assert tracker_module._sad.best(image, 50, templates, 7, [None]) == [None]


def test_templates_in_any_memory_layout_track_as_contiguous_ones():
    base = textured_base(seed=6)
    config = TrackerConfig()
    state = register(view(base, 0, 0), np.array([[100.0, 100.0], [400.0, 120.0]]), config)
    # the same templates as a strided view (every other row of a taller array)
    tall = np.zeros((2, 2 * config.template_px, config.template_px), np.uint8)
    tall[:, ::2] = state.templates
    strided = TrackerState(templates=tall[:, ::2], positions=state.positions, offsets=state.offsets,
                           tiles=state.tiles)
    assert not strided.templates.flags.c_contiguous
    image = view(base, 3, -2)
    for name in SEARCHES:
        with search(name):
            for got, expected in zip(track(strided, image, config)[1:], track(state, image, config)[1:]):
                assert got.tobytes() == expected.tobytes()


@pytest.mark.parametrize("shape", [(5, 40), (40, 5), (3, 3)])
def test_an_image_smaller_than_a_template_loses_every_template_in_both_paths(shape):
    # no window fits: every template lost, its last position kept, score NaN (not an error)
    image = np.full((40, 40), 128, np.uint8)
    image[10:20, 10:20] = 20
    config = TrackerConfig(template_px=7, search_px=2)
    state = register(image, np.array([[15.0, 15.0], [30.0, 12.0]]), config)
    small = np.zeros(shape, np.uint8)
    for name in SEARCHES:
        with search(name):
            _, points, scores, lost = track(state, small, config)
        assert lost.all() and np.isnan(scores).all() and points.tobytes() == state.positions.tobytes(), name
