"""The tracker's and the features' answers to a view that goes wrong (issue 11).

The paper's tracker (§4.1) reports the minimum-SAD position of every template and nothing
else; a template behind a hand keeps reporting *some* minimum. This module adds, each part
switchable off in :class:`RecoveryConfig`, what a real experiment needs:

- **loss by score** (the paper's: SAD per pixel above ``lost_score``, :func:`~.tracker.track`)
  and **loss by consistency**: the others' image motion since the last tick, fitted as a
  similarity (the form of eq. (7): x' = λR(φ)x + d), predicts where each held point should
  be; the one that lands farthest from its prediction, more than ``consistency_px`` away, is
  declared lost (repeated while four or more are held, so that the fit stays over-determined);
- **re-acquisition**: a lost template is searched again within ±``reacquire_search_px`` of
  where the held points' motion since registration puts it (or of its last position when
  fewer than two are held), and re-registered (tracked normally from the found position on)
  when its score is below ``lost_score`` and it lies within ``consistency_px`` of the
  prediction;
- **masked features**: eqs. (9)-(12) from the points still held (three are enough for the six
  unknowns of B in eq. (8)), and the lost points' positions replaced by the fitted affine
  prediction A x_id + d for the point task of eq. (14)/(5).

Per-template status codes (``TRACK_*``) go into the ServoStep record. numpy and Python floats, no
truth: only the images and the tracker's own past.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from functools import lru_cache

import numpy as np

from avs_cli.core import tracker as trk
from avs_cli.core.features import AffineFit, AffineModel, FeatureConfig, fit_affine
from avs_cli.core.frozen import evolve

try:  # the quick check in C (_consistency.c), built at install where a C compiler is; same decisions
    from avs_cli.core import _consistency
except ImportError:  # not built here: the Python function below (the tests run it by setting None)
    _consistency = None  # type: ignore[assignment]

#: the template is tracked normally
TRACK_HELD = 0
#: lost: its best SAD per pixel is above ``lost_score`` (or no search window fits the image)
TRACK_LOST_SCORE = 1
#: lost: it jumped away from where the others' motion puts it (``consistency_px``)
TRACK_LOST_JUMP = 2
#: found again at this tick by the widened search, and tracked from there on
TRACK_REACQUIRED = 3
TRACK_STATUS_NAMES = {TRACK_HELD: "held", TRACK_LOST_SCORE: "lost_score",
                      TRACK_LOST_JUMP: "lost_jump", TRACK_REACQUIRED: "reacquired"}
#: points an affine fit (eq. (8)) needs: six unknowns, two equations per point
MIN_AFFINE_POINTS = 3
#: points a similarity fit needs (four unknowns)
_MIN_SIMILARITY_POINTS = 2


@dataclass(frozen=True)
class RecoveryConfig:
    """What the pipeline does about a view that goes wrong; every part off restores the paper.

    ``consistency_px`` [px]: a held point farther than this from where the others' motion
    since the last tick puts it is lost (0 = off: loss by score only).
    ``reacquire_search_px`` [px]: half-width of the widened search for a lost template
    (0 = off: a lost template stays where it was lost, as in the paper).
    ``masked_features``: the affine fit uses the points still held (off: all points, the lost
    ones at their last position, as in the paper).
    """

    consistency_px: float = 0.0
    reacquire_search_px: int = 0
    masked_features: bool = False

    @property
    def tracks(self) -> bool:
        """True when the tracker does more than the paper's (status codes are kept anyway)."""
        return self.consistency_px > 0.0 or self.reacquire_search_px > 0


def similarity_fit(src: np.ndarray, dst: np.ndarray) -> np.ndarray | None:
    """Least-squares similarity (a, b, t_x, t_y) with dst ≈ [[a, -b], [b, a]] src + t.

    ``src``, ``dst`` (N, 2) [px], N >= 2; None when the source points coincide.
    """
    n = len(src)
    M = np.zeros((2 * n, 4))
    M[0::2, 0], M[0::2, 1], M[0::2, 2] = src[:, 0], -src[:, 1], 1.0
    M[1::2, 0], M[1::2, 1], M[1::2, 3] = src[:, 1], src[:, 0], 1.0
    solution, _, rank, _ = np.linalg.lstsq(M, dst.reshape(-1), rcond=None)
    return solution if rank == 4 else None


def similarity_apply(params: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Map ``points`` (N, 2) [px] by the similarity (a, b, t_x, t_y) of :func:`similarity_fit`."""
    a, b, tx, ty = params
    return np.column_stack([a * points[:, 0] - b * points[:, 1] + tx, b * points[:, 0] + a * points[:, 1] + ty])


def _predict(src: np.ndarray, dst: np.ndarray, held: np.ndarray, which: np.ndarray) -> np.ndarray | None:
    """Positions of the points ``which`` (bool (P,)) moved as the ``held`` ones moved src → dst."""
    if held.sum() < _MIN_SIMILARITY_POINTS:
        return None
    params = similarity_fit(src[held], dst[held])
    return None if params is None else similarity_apply(params, src[which])


@lru_cache(maxsize=8)
def _off_diagonal(count: int) -> np.ndarray:
    """(count, count) 1.0 off the diagonal, 0.0 on it (read-only)."""
    ones = 1.0 - np.eye(count)
    ones.setflags(write=False)
    return ones


def _leave_one_out_residuals(previous: np.ndarray, points: np.ndarray, held: np.ndarray) -> np.ndarray:
    """(P,) distance [px] of each held point from where the similarity fitted to the *other* held
    points (previous → points) puts it; inf for points not held. All P fits at once, in closed
    form (centred sums: a = Σ X·Y / Σ|X|², b = Σ X×Y / Σ|X|², t = ȳ - [[a, -b], [b, a]] x̄)."""
    count = len(points)
    M = _off_diagonal(count) * held  # fit i: the others that are held (1.0 or 0.0)
    n = M.sum(axis=1)
    n_column = n[:, None]
    x, y = previous, points
    mx, my = (M @ x) / n_column, (M @ y) / n_column
    (x0, x1), (y0, y1), (mx0, mx1), (my0, my1) = x.T, y.T, mx.T, my.T  # column views
    sxx = M @ np.einsum("ij,ij->i", x, x) - n * np.einsum("ij,ij->i", mx, mx)
    sdot = M @ np.einsum("ij,ij->i", x, y) - n * np.einsum("ij,ij->i", mx, my)
    scross = M @ (x0 * y1 - x1 * y0) - n * (mx0 * my1 - mx1 * my0)
    with np.errstate(divide="ignore", invalid="ignore"):
        a, b = sdot / sxx, scross / sxx
    dx0, dx1 = x0 - mx0, x1 - mx1
    predicted = np.empty_like(mx)
    predicted[:, 0] = a * dx0 - b * dx1
    predicted[:, 1] = b * dx0 + a * dx1
    predicted += my
    residual = np.hypot(*(points - predicted).T)
    return np.where(held & np.isfinite(residual), residual, np.inf)


#: [px] a residual this close to ``consistency_px`` is left to the exact check. Both checks sum
#: uncentred, so each loses up to ε·size/spread of relative precision in Σ|X|²; the quick one
#: refuses a fit whose other points spread over less than 1e-4 of their squared size, so there
#: the two residuals differ by at most ~1e-9 px (~1e-12 px in the paper's views): 1e-6 px is
#: three orders of magnitude above the worst of it.
_GUARD_PX = 1e-6
#: the quick check's smallest accepted spread of the other points, relative to their squared size
_MIN_SPREAD = 1e-4


def _surely_consistent(previous: np.ndarray, points: np.ndarray, held: np.ndarray, limit_px: float) -> bool:
    """True when :func:`consistency_losses` surely finds no jump: every held point lies more
    than ``_GUARD_PX`` within ``limit_px`` of where the similarity fitted to the other held points
    puts it, the fits computed in Python floats in closed form (sums over all held points less
    each one's own) and each well posed. False leaves the decision to the exact check (a
    residual near or over the limit, a near-degenerate fit, a NaN). Only the decision leaves
    the check, so it is the same either way. In C where built (``_consistency.c``: the same
    sums in the same order)."""
    if _consistency is not None:
        return _consistency.surely(np.ascontiguousarray(previous, float), np.ascontiguousarray(points, float),
                                   np.ascontiguousarray(held, bool), limit_px, _GUARD_PX, _MIN_SPREAD)
    kept = [i for i, h in enumerate(held.tolist()) if h]
    if len(kept) <= MIN_AFFINE_POINTS:
        return True  # the exact check drops nothing either
    xs, ys = previous.tolist(), points.tolist()
    # sums over every held point; each fit's sums over the others are these less its own point
    # (the spread guard below keeps the uncentred sums' cancellation far under the guard band)
    sx0 = sx1 = sy0 = sy1 = sxx_all = sxy_all = scr_all = size_all = 0.0
    for i in kept:
        (x0, x1), (y0, y1) = xs[i], ys[i]
        sx0 += x0
        sx1 += x1
        sy0 += y0
        sy1 += y1
        sxx_all += x0 * x0 + x1 * x1
        sxy_all += x0 * y0 + x1 * y1
        scr_all += x0 * y1 - x1 * y0
        size_all += x0 * x0 + x1 * x1 + y0 * y0 + y1 * y1
    n = len(kept) - 1
    bound = limit_px - _GUARD_PX
    for i in kept:
        (x0, x1), (y0, y1) = xs[i], ys[i]
        mx0, mx1, my0, my1 = (sx0 - x0) / n, (sx1 - x1) / n, (sy0 - y0) / n, (sy1 - y1) / n
        sxx = (sxx_all - (x0 * x0 + x1 * x1)) - n * (mx0 * mx0 + mx1 * mx1)
        sdot = (sxy_all - (x0 * y0 + x1 * y1)) - n * (mx0 * my0 + mx1 * my1)
        scross = (scr_all - (x0 * y1 - x1 * y0)) - n * (mx0 * my1 - mx1 * my0)
        size = size_all - (x0 * x0 + x1 * x1 + y0 * y0 + y1 * y1)
        if not sxx > _MIN_SPREAD * size:
            return False
        a, b = sdot / sxx, scross / sxx
        d0, d1 = x0 - mx0, x1 - mx1
        residual = math.hypot(y0 - (a * d0 - b * d1 + my0), y1 - (b * d0 + a * d1 + my1))
        if not residual < bound:
            return False
    return True


def consistency_losses(previous: np.ndarray, points: np.ndarray, held: np.ndarray, limit_px: float) -> np.ndarray:
    """(P,) bool: held points that jumped (see the module docstring); ``previous``/``points`` (P, 2).

    Most ticks nothing jumps, and :func:`_surely_consistent` says so in a fraction of the exact
    check's time; otherwise the exact check decides (:func:`_jumps`)."""
    jumped = _jumps(previous, points, held, limit_px)
    return np.zeros(len(points), bool) if jumped is None else jumped


def _jumps(previous: np.ndarray, points: np.ndarray, held: np.ndarray, limit_px: float) -> np.ndarray | None:
    """:func:`consistency_losses`, or None when the quick check is sure nothing jumped (the
    servo step's every tick, without an array to allocate and search)."""
    if _surely_consistent(previous, points, held, limit_px):
        return None
    return _consistency_losses_exact(previous, points, held, limit_px)


def _consistency_losses_exact(previous: np.ndarray, points: np.ndarray, held: np.ndarray,
                              limit_px: float) -> np.ndarray:
    """:func:`consistency_losses` by :func:`_leave_one_out_residuals`, worst point first."""
    jumped = np.zeros(len(points), bool)
    held = held.copy()
    while np.count_nonzero(held) > MIN_AFFINE_POINTS:
        residual = _leave_one_out_residuals(previous, points, held)
        residual[~held] = -np.inf
        worst = int(np.argmax(residual))
        if not residual[worst] > limit_px:
            break
        jumped[worst] = True
        held[worst] = False
    return jumped


def with_wide_tiles(state: trk.TrackerState, config: RecoveryConfig) -> trk.TrackerState:
    """The tracker state with the widened search's tiles (built once, at registration)."""
    if config.reacquire_search_px <= 0:
        return state
    rows = (2 * config.reacquire_search_px + 1) ** 2
    count = state.templates.shape[0]
    wide = np.repeat(state.templates.reshape(count, 1, -1), rows, axis=1)
    wide.setflags(write=False)
    return replace(state, wide_tiles=wide)


def track_checked(
    state: trk.TrackerState,
    image: np.ndarray,
    tconfig: trk.TrackerConfig,
    config: RecoveryConfig,
) -> tuple[trk.TrackerState, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """:func:`~.tracker.track` followed by the consistency check and re-acquisition.

    Returns ``(new_state, points, scores, lost, status)``; status (P,) uint8 of ``TRACK_*`` codes. With both checks
    off it returns exactly what ``track`` does.
    """
    previous = state.positions
    new_state, points, scores, lost = trk.track(state, image, tconfig)
    status = lost.astype(np.uint8)  # TRACK_LOST_SCORE (1) where lost, else TRACK_HELD (0)
    if not config.tracks:
        return new_state, points, scores, lost, status
    # track's arrays are its own (the new state holds a copy of the points): changed in place;
    # most ticks nothing jumps and nothing is lost, and the state track made stays as it is
    changed = False
    if config.consistency_px > 0.0:
        jumped = _jumps(previous, points, ~lost, config.consistency_px)
        if jumped is not None and jumped.any():
            points[jumped] = previous[jumped]  # a lost template keeps its last position
            lost |= jumped
            status[jumped] = TRACK_LOST_JUMP
            changed = True
    if config.reacquire_search_px > 0 and state.wide_tiles is not None and lost.any():
        _reacquire(state, image, tconfig, config, points, scores, lost, status)
        changed = True
    return (evolve(new_state, positions=points.copy()) if changed else new_state), points, scores, lost, status


def _reacquire(state, image, tconfig, config, points, scores, lost, status) -> None:
    """Search the lost templates in the widened window; updates the arrays in place."""
    held = ~lost
    reference = state.reference if state.reference is not None else state.positions
    predicted = _predict(reference, points, held, lost)
    centres = points[lost] if predicted is None else predicted
    idx = np.flatnonzero(lost)
    wide_config = replace(tconfig, search_px=config.reacquire_search_px)
    sub = trk.TrackerState(
        templates=state.templates[idx],
        positions=centres,
        offsets=state.offsets[idx],
        tiles=state.wide_tiles[idx],
    )
    _, found, found_scores, found_lost = trk.track(sub, image, wide_config)
    for j, i in enumerate(idx):
        if found_lost[j]:
            continue
        if predicted is not None and config.consistency_px > 0.0:
            if float(np.hypot(*(found[j] - predicted[j]))) > config.consistency_px:
                continue
        points[i], scores[i], lost[i] = found[j], found_scores[j], False
        status[i] = TRACK_REACQUIRED


def fit_held(
    points: np.ndarray, held: np.ndarray, model: AffineModel, config: FeatureConfig
) -> tuple[AffineFit, np.ndarray, int]:
    """Eqs. (9)-(12) from the held points only (a masked least squares).

    Returns ``(fit, points_for_control, points_used)``: with every point held it is exactly
    :func:`~.features.fit_affine`; with three or more (and not collinear) the fit uses those,
    and the lost points are replaced by their affine prediction A x_id + d; with fewer the fit
    is invalid.
    """
    count = int(held.sum())
    if count == len(points):
        return fit_affine(points, model, config), points, count
    if count < MIN_AFFINE_POINTS:
        fit = fit_affine(points, model, config)
        return replace(fit, valid=False), points, count
    X_d_tilde = model.X_d_tilde[held]
    singular = np.linalg.svd(X_d_tilde, compute_uv=False)
    sub_model = AffineModel(
        X_d_tilde=X_d_tilde,
        X_d_tilde_pinv=np.linalg.pinv(X_d_tilde),
        origin=model.origin,
        collinear=bool(singular[-1] < config.min_singular_ratio * singular[0]),
    )
    fit = fit_affine(points[held], sub_model, config)
    if not fit.valid:
        return fit, points, count
    B = np.vstack([fit.d, fit.A.T])
    predicted = model.X_d_tilde @ B + model.origin
    filled = points.copy()
    filled[~held] = predicted[~held]
    return fit, filled, count
