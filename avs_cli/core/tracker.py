"""Template tracker: minimum-SAD template matching, as the paper's correlation unit (§4.1).

The paper's tracking unit (Fujitsu correlation processor) is given templates "before starting
an experiment" and, every frame, reports the coordinates where the SAD (sum of absolute
differences) against each template is smallest. This module reproduces that:

- :func:`detect_markers` finds the dark markers in the first image (the paper picks the
  templates by hand; here they are the ``n_markers`` largest dark blobs).
- :func:`register` cuts one square template of side T = ``template_px`` centred at each
  rounded point. Templates are never updated afterwards.
- :func:`track` searches, for each template, every integer centre within ±``search_px`` of the
  last position (rounded), clipped so that the template stays inside the image, and computes
  the **exact** SAD at **every** one of these candidates::

      SAD(u, v) = Σ_{r, c < T} | I[v - h + r, u - h + c] - template[r, c] |,   h = T // 2

  in integer arithmetic (no SSD or other proxy, no coarse-to-fine shortcut). The candidate of
  minimum SAD wins (ties: the first in row-major order, smallest row then column). Around it
  a 1-D parabola is fitted along each axis through the SAD at the minimum and its two
  neighbours; the vertex offset is clamped to ±0.5 px and skipped (0) where the minimum lies
  on the edge of the search window or the three values are not convex.
  ``score`` = SAD / T² is the mean absolute difference per pixel [grey levels].

How the exact SAD is computed fast (about 40-70 µs per 21×21 template and ±12 px window; see
``tests/core/test_tracker.py`` for the brute-force cross-check): the search region (H, W) is
flattened; a template placed at candidate offset (dy, dx) reads the T·W consecutive bytes
starting at ``W·dy + dx`` of which only the first T of every W are template pixels. One copy
gathers these runs for all candidates into a (n_candidates, T·W) array (long contiguous runs,
so the copy is memcpy-speed), then ``cv2.absdiff`` against the template padded to width W,
``cv2.bitwise_and`` with a mask that zeroes the W - T padding columns, and ``cv2.reduce`` sum
give all SADs at once. It does about W/T ≈ 2× the arithmetic of the bare SAD, but in SIMD C
instead of per-pixel Python or short numpy loops.

Conventions: points are (column, row) [px] with the pixel-centre convention — the centre of
pixel (0, 0) is at (0, 0). Images are 2-D ``uint8`` grey images, row-major (rows, columns).
A template registered at a non-integer point p is cut centred at round(p); the fractional part
``p - round(p)`` is kept in the state and added to every match, so that tracking the unmoved
first image returns the registered points exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import cv2
import numpy as np
from numpy.lib.stride_tricks import as_strided

from avs_cli.errors import ServoError

#: 8-connectivity for the marker blobs: anti-aliased discs touch diagonally at their rims.
_CONNECTIVITY = 8


@dataclass(frozen=True)
class TrackerConfig:
    """Tracker parameters (units in brackets).

    ``template_px``: odd side T of the square template [px] (default 21).
    ``search_px``: half-width of the search window around the last position [px] (default 12):
    every integer centre within ±search_px on both axes is tried.
    ``lost_score``: mean absolute difference per pixel [grey levels] above which a template is
    declared lost (default 40).
    ``subpixel``: refine the minimum with a parabola fit of the SAD along each axis (default on).
    ``n_markers``: number of dark markers detected in the first image (default 4).
    ``dark_threshold``: grey level [0-255] below which a pixel belongs to a marker (default 100).
    ``min_marker_area_px``: smallest blob area [px²] counted as a marker (default 8); smaller
    dark specks are noise.
    """

    template_px: int = 21
    search_px: int = 12
    lost_score: float = 40.0
    subpixel: bool = True
    n_markers: int = 4
    dark_threshold: int = 100
    min_marker_area_px: int = 8

    def __post_init__(self) -> None:
        if self.template_px < 1 or self.template_px % 2 == 0:
            raise ServoError(f"tracker.template_px must be a positive odd integer, got {self.template_px}")
        if self.search_px < 0:
            raise ServoError(f"tracker.search_px must be >= 0, got {self.search_px}")
        if self.lost_score < 0:
            raise ServoError(f"tracker.lost_score must be >= 0, got {self.lost_score}")
        if self.n_markers < 1:
            raise ServoError(f"tracker.n_markers must be >= 1, got {self.n_markers}")
        if not 0 < self.dark_threshold <= 255:
            raise ServoError(f"tracker.dark_threshold must be in 1..255, got {self.dark_threshold}")
        if self.min_marker_area_px < 1:
            raise ServoError(f"tracker.min_marker_area_px must be >= 1, got {self.min_marker_area_px}")


@dataclass(frozen=True, eq=False)
class TrackerState:
    """Templates and last positions of P tracked points.

    ``templates``: (P, T, T) uint8, cut from the first image, never updated.
    ``positions``: (P, 2) float [px] (column, row), the last reported points (pixel-centre
    convention). A lost template keeps its previous position.
    ``offsets``: (P, 2) float [px], registered point minus the centre pixel of its template
    (each component in [-0.5, 0.5]); added to every match.
    """

    templates: np.ndarray
    positions: np.ndarray
    offsets: np.ndarray


def _check_image(image: np.ndarray) -> np.ndarray:
    """The image as a 2-D uint8 array, or ServoError."""
    image = np.asarray(image)
    if image.ndim != 2 or image.dtype != np.uint8:
        raise ServoError(
            f"the tracker needs a 2-D uint8 grey image, got shape {image.shape} dtype {image.dtype}"
        )
    return image


def detect_markers(image: np.ndarray, config: TrackerConfig) -> np.ndarray:
    """Centroids (n_markers, 2) [px] (column, row) of the ``n_markers`` largest dark blobs.

    A pixel is dark when its grey level is below ``config.dark_threshold``; blobs are
    8-connected components of at least ``config.min_marker_area_px`` pixels, and the centroid is
    the unweighted mean of the blob's pixel centres (``cv2.connectedComponentsWithStats``).
    The markers are ordered by the angle ``atan2(row - row_c, col - col_c)`` about their common
    centroid, ascending from the left direction (-π): clockwise on screen, so a roughly
    axis-aligned quadrilateral comes out top-left, top-right, bottom-right, bottom-left.
    Raises ServoError when fewer than ``n_markers`` blobs are found.
    """
    image = _check_image(image)
    dark = (image < config.dark_threshold).astype(np.uint8)
    _, _, stats, centroids = cv2.connectedComponentsWithStats(dark, connectivity=_CONNECTIVITY)
    areas = stats[1:, cv2.CC_STAT_AREA]  # label 0 is the background
    blobs = np.flatnonzero(areas >= config.min_marker_area_px)
    if blobs.size < config.n_markers:
        raise ServoError(
            f"found {blobs.size} dark markers in the first image, need {config.n_markers}: "
            f"check tracker.dark_threshold ({config.dark_threshold}) and "
            f"tracker.min_marker_area_px ({config.min_marker_area_px}) against the scene"
        )
    # stable sort on -area keeps label order among equal areas, so the choice is deterministic
    largest = blobs[np.argsort(-areas[blobs], kind="stable")[: config.n_markers]]
    points = centroids[1:][largest].astype(float)
    centre = points.mean(axis=0)
    angle = np.arctan2(points[:, 1] - centre[1], points[:, 0] - centre[0])
    return points[np.argsort(angle, kind="stable")]


def register(image: np.ndarray, points: np.ndarray, config: TrackerConfig) -> TrackerState:
    """Cut the templates (P, T, T) centred at the rounded ``points`` (P, 2) [px] (column, row).

    Raises ServoError when a template would leave the image.
    """
    image = _check_image(image)
    points = np.asarray(points, dtype=float)
    if points.ndim != 2 or points.shape[1] != 2 or points.shape[0] == 0:
        raise ServoError(f"register needs points of shape (P, 2), got {points.shape}")
    if not np.all(np.isfinite(points)):
        raise ServoError("register needs finite points")
    half = config.template_px // 2
    rows, cols = image.shape
    centres = np.rint(points).astype(int)
    templates = []
    for i, (col, row) in enumerate(centres):
        if not (half <= col < cols - half and half <= row < rows - half):
            raise ServoError(
                f"template {i} at ({points[i, 0]:.1f}, {points[i, 1]:.1f}) px leaves the "
                f"{cols}x{rows} image: a {config.template_px} px template needs {half} px "
                "of margin"
            )
        templates.append(image[row - half : row + half + 1, col - half : col + half + 1].copy())
    return TrackerState(
        templates=np.stack(templates),
        positions=points.copy(),
        offsets=points - centres,
    )


def sad_surface(region: np.ndarray, template: np.ndarray, tile: np.ndarray) -> np.ndarray:
    """Exact SAD (H - T + 1, W - T + 1) int32 of ``template`` (T, T) at every placement in
    ``region`` (H, W), both uint8: element [dy, dx] = Σ |region[dy + r, dx + c] - template[r, c]|.

    ``tile`` (≥ n, T²) uint8 holds the flattened template in each of its first
    n = (H - T + 1)(W - T + 1) rows (see :func:`register`). Method: see the module docstring.
    """
    rows, cols = region.shape
    side = template.shape[0]
    n_rows, n_cols = rows - side + 1, cols - side + 1
    step_row, step_col = region.strides
    # strips[dx, y, c] = region[y, dx + c]: one column strip per horizontal shift
    strips = np.array(
        as_strided(region, (n_cols, rows, side), (step_col, step_row, step_col), writeable=False)
    )
    # runs[dx, dy, r·T + c] = strips[dx, dy + r, c]: each strip is contiguous, so a placement is
    # one run of T² bytes; np.array makes the fresh contiguous copy the in-place absdiff needs.
    runs = np.array(
        as_strided(strips, (n_cols, n_rows, side * side), (rows * side, side, 1), writeable=False)
    ).reshape(n_cols * n_rows, side * side)
    cv2.absdiff(runs, tile[: n_cols * n_rows], dst=runs)
    sums = cv2.reduce(runs, 1, cv2.REDUCE_SUM, dtype=cv2.CV_32S)
    return sums.reshape(n_cols, n_rows).T


def _parabola_vertex(before: float, at: float, after: float) -> float:
    """Vertex offset [samples] of the parabola through (-1, before), (0, at), (1, after),
    clamped to ±0.5; 0 when the three values are not strictly convex."""
    curvature = before - 2.0 * at + after
    if curvature <= 0.0:
        return 0.0
    return float(np.clip(0.5 * (before - after) / curvature, -0.5, 0.5))


def _match(
    image: np.ndarray, template: np.ndarray, centre: np.ndarray, config: TrackerConfig
) -> tuple[np.ndarray, float] | None:
    """Best match (2,) [px] (column, row) of the template centre and its SAD, searching integer
    centres within ±search_px of ``centre`` (2,) int; None when no candidate fits the image."""
    half = config.template_px // 2
    rows, cols = image.shape
    col_lo = max(int(centre[0]) - config.search_px, half)
    col_hi = min(int(centre[0]) + config.search_px, cols - 1 - half)
    row_lo = max(int(centre[1]) - config.search_px, half)
    row_hi = min(int(centre[1]) + config.search_px, rows - 1 - half)
    if col_lo > col_hi or row_lo > row_hi:
        return None
    region = image[row_lo - half : row_hi + half + 1, col_lo - half : col_hi + half + 1]
    sad = sad_surface(region, template)
    best_row, best_col = np.unravel_index(int(np.argmin(sad)), sad.shape)
    sub_col = sub_row = 0.0
    if config.subpixel:
        if 0 < best_col < sad.shape[1] - 1:
            sub_col = _parabola_vertex(*(float(s) for s in sad[best_row, best_col - 1 : best_col + 2]))
        if 0 < best_row < sad.shape[0] - 1:
            sub_row = _parabola_vertex(*(float(s) for s in sad[best_row - 1 : best_row + 2, best_col]))
    point = np.array([col_lo + best_col + sub_col, row_lo + best_row + sub_row])
    return point, float(sad[best_row, best_col])


def track(
    state: TrackerState, image: np.ndarray, config: TrackerConfig
) -> tuple[TrackerState, np.ndarray, np.ndarray, np.ndarray]:
    """Locate every template in ``image``: the minimum-SAD position of §4.1.

    Returns ``(new_state, points, scores, lost)``: points (P, 2) [px] (column, row); scores (P,)
    mean absolute difference per template pixel at the best match [grey levels] (NaN when no
    search window fits the image); lost (P,) bool, True when the score exceeds
    ``config.lost_score`` or no window could be formed. A lost template reports, and keeps in
    the new state, its last position. ``state`` is not modified; templates are shared, never
    updated.
    """
    image = _check_image(image)
    if state.templates.shape[1:] != (config.template_px, config.template_px):
        raise ServoError(
            f"templates are {state.templates.shape[1]} px but tracker.template_px is "
            f"{config.template_px}: register with the same config"
        )
    area = config.template_px * config.template_px
    count = state.templates.shape[0]
    points = state.positions.copy()
    scores = np.full(count, math.nan)
    lost = np.ones(count, dtype=bool)
    centres = np.rint(state.positions - state.offsets).astype(int)
    for i in range(count):
        found = _match(image, state.templates[i], centres[i], config)
        if found is None:
            continue
        match, sad = found
        scores[i] = sad / area
        if scores[i] <= config.lost_score:
            lost[i] = False
            points[i] = match + state.offsets[i]
    new_state = TrackerState(templates=state.templates, positions=points.copy(), offsets=state.offsets)
    return new_state, points, scores, lost
