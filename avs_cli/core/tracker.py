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
  on the edge of the search window, the three values are not convex, or the minimum SAD is 0
  (an exact match cannot be improved on, and the parabola would dip below zero).
  ``score`` = SAD / T² is the mean absolute difference per pixel [grey levels].

How the exact SAD is computed fast. Two implementations give the same numbers (the SAD is an
integer sum, so its order does not matter; the tests cross-check both, bit for bit, against a
brute-force SAD and against each other over recorded runs):

- ``_sad.c``, a C extension built at install where a C compiler is (``setup.py``; optional, so
  an install without one still works): per template and candidate, each template row is two
  SSE2 ``psadbw`` (16 bytes, then the rest of a row of up to 32, masked), a candidate's rows
  summed only while they stay within the best SAD so far (partial distortion elimination,
  starting from the SAD at the window's middle: exact, since the bound is always some
  candidate's SAD, so every candidate at the minimum is summed in full and the first in
  row-major order kept), and the minimum's four neighbours computed again in full (the surface
  is not kept). Where it is built, the whole of :func:`track` runs in C (``_sad.track``: the
  windows, the search, the parabola refinement and the points, the same double operations in
  the same order as the Python loop below, no fused multiply-add), so the two paths give the
  same bits. One :func:`track` of four 21 px templates at ±12 px (625 candidates each) on the
  paper run's recorded frames takes 22 µs (52 µs with the search alone in C and the rest in
  Python, the code before; ``benchmarks/tracker_speed.py --log``, alternated, 15 Dec 2026 20:51).
- numpy, where the extension is not built: the P search regions are stacked into one (P, 2s+T,
  2s+T) array (s = ``search_px``; a window clipped at the image border fills the top-left
  corner of its slot, and the placements that would see the unused bytes are cut off its SAD
  surface), so that every step below is one array operation for all templates. One copy
  gathers, for every horizontal shift dx, the column strip ``region[:, dx:dx+T]`` into
  contiguous memory; in a strip every vertical shift is then one contiguous run of T² bytes,
  so a second copy (memcpy-speed, long runs) lays out all P·n placements, n = (2s + 1)², as a
  (P·n, T²) array. ``cv2.absdiff`` against the templates repeated n times
  (``TrackerState.tiles``, built once by :func:`register` so that no frame allocates or fills
  it) and a ``cv2.reduce`` row sum then give every SAD in SIMD C. The two copies move whole
  runs (numpy void items, one memcpy each), and every array handed to OpenCV is C-contiguous:
  OpenCV can mis-read views whose rows overlap (with a leading axis of size 1 it takes them as
  continuous), so the placements are copied, never passed as such a view.

Conventions: points are (column, row) [px] with the pixel-centre convention — the centre of
pixel (0, 0) is at (0, 0). Images are 2-D ``uint8`` grey images, row-major (rows, columns).
A template registered at a non-integer point p is cut centred at round(p); the fractional part
``p - round(p)`` is kept in the state and added to every match, so that tracking the unmoved
first image returns the registered points exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import cv2
import numpy as np

from avs_cli.core.frozen import evolve
from avs_cli.errors import ServoError

try:  # the compiled search (_sad.c), built at install where a C compiler is; same numbers
    from avs_cli.core import _sad
except ImportError:  # not built here: the numpy search (the tests run it by setting _sad to None)
    _sad = None  # type: ignore[assignment]

#: [px] a search centre at least this far from the origin (or not finite) gets no window: no
#: window of any image could reach it (the compiled search uses the same bound)
_FAR_PX = 1e15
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
            raise ServoError(
                f"tracker.template_px must be a positive odd integer, got {self.template_px}"
            )
        if self.search_px < 0:
            raise ServoError(f"tracker.search_px must be >= 0, got {self.search_px}")
        if self.lost_score < 0:
            raise ServoError(f"tracker.lost_score must be >= 0, got {self.lost_score}")
        if self.n_markers < 1:
            raise ServoError(f"tracker.n_markers must be >= 1, got {self.n_markers}")
        if not 0 < self.dark_threshold <= 255:
            raise ServoError(f"tracker.dark_threshold must be in 1..255, got {self.dark_threshold}")
        if self.min_marker_area_px < 1:
            raise ServoError(
                f"tracker.min_marker_area_px must be >= 1, got {self.min_marker_area_px}"
            )


@dataclass(frozen=True, eq=False)
class TrackerState:
    """Templates and last positions of P tracked points.

    ``templates``: (P, T, T) uint8, cut from the first image, never updated.
    ``positions``: (P, 2) float [px] (column, row), the last reported points (pixel-centre
    convention). A lost template keeps its previous position.
    ``offsets``: (P, 2) float [px], registered point minus the centre pixel of its template
    (each component in [-0.5, 0.5]); added to every match.
    ``tiles``: (P, n, T²) uint8, read-only, each flattened template repeated once per search
    candidate, n = (2·search_px + 1)²; derived from ``templates`` by :func:`register`.
    """

    templates: np.ndarray
    positions: np.ndarray
    offsets: np.ndarray
    tiles: np.ndarray = field(repr=False)
    #: (P, n_wide, T²) uint8 or None: the tiles of the widened re-acquisition search
    #: (:mod:`avs_cli.core.recovery`), built once when it is switched on
    wide_tiles: np.ndarray | None = field(default=None, repr=False)
    #: (P, 2) float [px]: the points the templates were registered at (re-acquisition predicts
    #: a lost template from how the held ones moved since)
    reference: np.ndarray | None = None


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


def _tile_rows(config: TrackerConfig) -> int:
    """Copies of each template in ``TrackerState.tiles``: one per search candidate."""
    return (2 * config.search_px + 1) ** 2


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
    stacked = np.stack(templates)
    tiles = np.repeat(stacked.reshape(len(stacked), 1, -1), _tile_rows(config), axis=1)
    for array in (stacked, tiles):
        array.setflags(write=False)
    return TrackerState(
        templates=stacked,
        positions=points.copy(),
        offsets=points - centres,
        tiles=tiles,
        reference=points.copy(),
    )


def _copy_runs(
    base: np.ndarray, shape: tuple[int, ...], strides: tuple[int, ...], length: int
) -> np.ndarray:
    """Fresh C-contiguous (*shape, length) uint8 copy of the runs of ``length`` bytes that start
    at the byte offsets ``strides`` · index in the C-contiguous uint8 array ``base``.

    The runs are copied as numpy void items of ``length`` bytes, one memcpy each: about twice as
    fast as numpy's strided byte loops for the runs of 21 and 441 bytes of the defaults.
    """
    items = np.ndarray(shape, np.dtype((np.void, length)), buffer=base, strides=strides)
    return np.array(items, order="C").view(np.uint8).reshape(*shape, length)


def sad_surfaces(regions: np.ndarray, tiles: np.ndarray) -> np.ndarray:
    """Exact SAD (P, H - T + 1, W - T + 1) int32 of P templates, each at every placement in its
    own region: element [p, dy, dx] = Σ_{r, c < T} |regions[p, dy + r, dx + c] - template_p[r, c]|.

    ``regions`` (P, H, W) uint8; ``tiles`` (P, ≥ n, T²) uint8 holds the flattened template p in
    each of the first n = (H - T + 1)(W - T + 1) rows of ``tiles[p]`` (see :func:`register`).
    Method: see the module docstring.
    """
    count, rows, cols = regions.shape
    area = tiles.shape[2]
    side = math.isqrt(area)
    n_rows, n_cols = rows - side + 1, cols - side + 1
    n = n_rows * n_cols
    regions = np.ascontiguousarray(regions)
    step_p, step_row, step_col = regions.strides
    # strips[p, dx, y, c] = regions[p, y, dx + c]: one column strip per horizontal shift
    strips = _copy_runs(regions, (count, n_cols, rows), (step_p, step_col, step_row), side)
    # runs[p, dx, dy, r·T + c] = strips[p, dx, dy + r, c]: each strip is contiguous, so a
    # placement is one run of T² bytes; the fresh copy is what the in-place absdiff needs
    strip_steps = (n_cols * rows * side, rows * side, side)
    runs = _copy_runs(strips, (count, n_cols, n_rows), strip_steps, area).reshape(count * n, area)
    # a view when tiles holds exactly n rows per template (registered with this search_px),
    # else a contiguous copy
    cv2.absdiff(runs, tiles[:, :n].reshape(count * n, area), dst=runs)
    sums = cv2.reduce(runs, 1, cv2.REDUCE_SUM, dtype=cv2.CV_32S)
    return sums.reshape(count, n_cols, n_rows).transpose(0, 2, 1)


def _parabola_vertex(before: float, at: float, after: float) -> float:
    """Vertex offset [samples] of the parabola through (-1, before), (0, at), (1, after),
    clamped to ±0.5; 0 when the three values are not strictly convex."""
    curvature = before - 2.0 * at + after
    if curvature <= 0.0:
        return 0.0
    return min(max(0.5 * (before - after) / curvature, -0.5), 0.5)


def _refine(
    col: int, row: int, sad: int, left: int, right: int, up: int, down: int, config: TrackerConfig
) -> tuple[int, int, float, float, float]:
    """``(column, row, sub_column, sub_row, SAD)`` of a minimum of a SAD surface at the integer
    position (``col``, ``row``) [samples] with SAD ``sad`` and its four neighbours on the
    surface (``left``, ``right``, ``up``, ``down``; -1 where the minimum lies on that edge): the
    parabola refinements of the module docstring, kept apart from the integer position so that
    the caller adds them to the window corner in a fixed order."""
    sub_col = sub_row = 0.0
    # SAD >= 0, so a zero minimum is already the continuous minimum: any parabola through it
    # would dip below zero. Skipping it keeps exact matches exact.
    if config.subpixel and sad > 0:
        if left >= 0 and right >= 0:
            sub_col = _parabola_vertex(left, sad, right)
        if up >= 0 and down >= 0:
            sub_row = _parabola_vertex(up, sad, down)
    return col, row, sub_col, sub_row, float(sad)


def _minima(
    image: np.ndarray, state: TrackerState, windows: list[tuple[int, int, int, int] | None], span: int
) -> list[tuple[int, int, int, int, int, int, int] | None]:
    """The numpy search: per template, what ``_sad.best`` returns (the minimum's offsets from
    the window's low corner, its SAD and its four neighbours', or None without a window), from
    the stacked SAD surfaces of :func:`sad_surfaces`."""
    half = state.templates.shape[1] // 2
    regions = np.empty((len(windows), span, span), np.uint8)
    for i, window in enumerate(windows):
        if window is not None:
            col_lo, row_lo, col_hi, row_hi = window
            block = image[row_lo - half : row_hi + half + 1, col_lo - half : col_hi + half + 1]
            regions[i, : block.shape[0], : block.shape[1]] = block
    # one contiguous copy, so that the argmin and the neighbours read small C arrays
    sads = np.ascontiguousarray(sad_surfaces(regions, state.tiles))
    minima: list[tuple[int, int, int, int, int, int, int] | None] = []
    for i, window in enumerate(windows):
        if window is None:
            minima.append(None)
            continue
        col_lo, row_lo, col_hi, row_hi = window
        sad = sads[i, : row_hi - row_lo + 1, : col_hi - col_lo + 1]
        n_rows, n_cols = sad.shape
        row, col = divmod(int(np.argmin(sad)), n_cols)  # first minimum in row-major order
        left, right = sad[row, col - 1 : col + 2 : 2].tolist() if 0 < col < n_cols - 1 else (-1, -1)
        up, down = sad[row - 1 : row + 2 : 2, col].tolist() if 0 < row < n_rows - 1 else (-1, -1)
        minima.append((col, row, int(sad[row, col]), left, right, up, down))
    return minima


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
    side = config.template_px
    if state.templates.shape[1:] != (side, side) or state.tiles.shape[1] < _tile_rows(config):
        raise ServoError(
            "the tracker state was registered with another tracker.template_px or a smaller "
            "tracker.search_px: register with the same config"
        )
    half, reach = side // 2, config.search_px
    count = state.templates.shape[0]
    if _sad is not None:  # the whole loop below in C, the same operations (``_sad.c``)
        points = np.empty((count, 2))
        scores = np.empty(count)
        lost = np.empty(count, bool)
        _sad.track(np.ascontiguousarray(image), image.shape[1], np.ascontiguousarray(state.templates), side,
                   np.ascontiguousarray(state.positions, float), np.ascontiguousarray(state.offsets, float),
                   reach, config.subpixel, config.lost_score, points, scores, lost)
        return evolve(state, positions=points.copy()), points, scores, lost
    span = 2 * reach + side  # side of the region of an unclipped window
    # Python floats from here on: the same IEEE double operations as numpy's, in the same
    # order (so the same bits), without a numpy call per template
    positions = state.positions.tolist()
    offsets = state.offsets.tolist()
    col_max, row_max = image.shape[1] - 1 - half, image.shape[0] - 1 - half
    # inclusive search windows (column, row) of template centres, clipped to the image;
    # round() rounds half to even, as np.rint; a centre that is not finite, or so far off that
    # no window could meet the image, gets none
    windows: list[tuple[int, int, int, int] | None] = []
    for (x, y), (ox, oy) in zip(positions, offsets):
        cx, cy = x - ox, y - oy
        if not (abs(cx) < _FAR_PX and abs(cy) < _FAR_PX):
            windows.append(None)
            continue
        col, row = round(cx), round(cy)
        col_lo, row_lo = max(col - reach, half), max(row - reach, half)
        col_hi, row_hi = min(col + reach, col_max), min(row + reach, row_max)
        windows.append((col_lo, row_lo, col_hi, row_hi) if col_lo <= col_hi and row_lo <= row_hi else None)
    minima = _minima(image, state, windows, span)
    scores = [math.nan] * count
    lost = [True] * count
    area = side * side
    for i, (window, minimum) in enumerate(zip(windows, minima)):
        if window is None or minimum is None:
            continue
        col, row, sub_col, sub_row, sad = _refine(*minimum, config)
        score = scores[i] = sad / area
        if score <= config.lost_score:
            lost[i] = False
            # (corner + integer) + sub-pixel, then the offset: this order keeps the points
            # bit-identical to those of earlier runs (floats are not associative)
            positions[i] = [(window[0] + col + sub_col) + offsets[i][0], (window[1] + row + sub_row) + offsets[i][1]]
    points = np.array(positions, dtype=float).reshape(count, 2)
    new_state = evolve(state, positions=points.copy())
    return new_state, points, np.array(scores, dtype=float), np.array(lost, dtype=bool)
