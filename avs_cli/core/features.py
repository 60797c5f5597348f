"""Image features: point coordinates and the affine feature vector, eqs. (6)-(12).

The affine motion description (eq. (6)) relates each tracked point to its desired position,
``x_i = A x_id + d``, with A (2x2) a magnification λ and an in-plane rotation φ (eq. (7)).
Stacking all P points gives ``X = X̃_d B`` (eq. (8)) with X (P, 2), X̃_d (P, 3) whose first
column is ones, and B = [dᵀ; Aᵀ] (3, 2); B is the least-squares solution (eq. (9)), computed
with the SVD of X̃_d (factored once per run, since x_d is fixed), never an explicit inverse. λ = √det A (eq. (10)),
sin φ = (a12 - a21) / 2λ (eq. (11)), cos φ = (a11 + a22) / 2λ (eq. (12)).

Where the points are measured from matters (the paper does not say): both X and X_d are
measured from ``origin`` (2,) [px]. With the desired points' centroid as origin, d is the
image translation of the centroid and A a pure scale/rotation about it, so the gains mean
"translation", "scale" and "rotation".
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

AngleUnit = Literal["deg", "rad"]
OriginConvention = Literal["desired_centroid", "image_centre", "pixel_origin"]

#: x_ad: the desired affine vector [d_x, d_y, λ, φ] (the view unchanged).
AFFINE_DESIRED = np.array([0.0, 0.0, 1.0, 0.0])


@dataclass(frozen=True)
class FeatureConfig:
    """How features are formed. ``origin`` names where X and X_d are measured from;
    ``angle_unit`` is the unit of φ in x_a; ``min_singular_ratio`` is the smallest ratio of the
    smallest to the largest singular value of X̃_d accepted as non-collinear desired points."""

    origin: OriginConvention = "desired_centroid"
    angle_unit: AngleUnit = "deg"
    min_singular_ratio: float = 1e-6
    #: the unit of λ inside the estimator and the control law: 1 (the paper) or 100 (λ in
    #: percent: Ĵ_a's λ row, e_λ and the step's Δλ are 100 times larger). x_a in the step
    #: record and the logged Ĵ_a stay in the unit 1.
    lambda_scale: float = 1.0


@dataclass(frozen=True, eq=False)
class AffineFit:
    """Result of eqs. (9)-(12). ``x_a`` (4,) = [d_x px, d_y px, λ, φ angle_unit];
    ``A`` (2, 2); ``d`` (2,) [px]; ``valid`` False for a degenerate view (det A <= 0 or
    collinear desired points), in which case λ is 0 (not NaN) and the caller decides."""

    x_a: np.ndarray
    A: np.ndarray
    d: np.ndarray
    valid: bool
    #: RMS of the least-squares residual [px]: how far the view is from an affine one
    residual_rms_px: float


def feature_origin(
    points_desired: np.ndarray, image_shape: tuple[int, int], convention: OriginConvention
) -> np.ndarray:
    """The origin (2,) [px] that X and X_d are measured from, for a named convention."""
    if convention == "desired_centroid":
        return np.asarray(points_desired, float).mean(axis=0)
    if convention == "image_centre":
        height, width = image_shape
        return np.array([(width - 1) / 2.0, (height - 1) / 2.0])
    return np.zeros(2)


@dataclass(frozen=True, eq=False)
class AffineModel:
    """The desired side of eq. (8), fixed for a run: X̃_d (P, 3) = [1, x_d - origin], its
    least-squares solver X̃_d⁺ (3, P) from the SVD (what ``lstsq`` computes, factored once
    instead of every tick; never the inverse of X̃_dᵀX̃_d), ``origin`` (2,) [px], and whether
    the desired points are collinear (then every fit is degenerate)."""

    X_d_tilde: np.ndarray
    X_d_tilde_pinv: np.ndarray
    origin: np.ndarray
    collinear: bool


def affine_model(points_desired: np.ndarray, origin: np.ndarray, config: FeatureConfig) -> AffineModel:
    """Factor X̃_d once for eq. (9); ``points_desired`` (P, 2) [px], ``origin`` (2,) [px]."""
    origin = np.asarray(origin, float)
    X_d = np.asarray(points_desired, float) - origin
    X_d_tilde = np.column_stack([np.ones(len(X_d)), X_d])
    U, singular, Vt = np.linalg.svd(X_d_tilde, full_matrices=False)
    collinear = bool(singular.size < 3 or singular[0] == 0.0 or singular[-1] < config.min_singular_ratio * singular[0])
    if collinear:
        X_d_tilde_pinv = np.linalg.pinv(X_d_tilde)
    else:
        X_d_tilde_pinv = (Vt.T / singular) @ U.T
    return AffineModel(X_d_tilde=X_d_tilde, X_d_tilde_pinv=X_d_tilde_pinv, origin=origin, collinear=collinear)


def fit_affine(points: np.ndarray, model: AffineModel, config: FeatureConfig) -> AffineFit:
    """Fit eq. (8) by least squares (eq. (9)) and extract x_a with eqs. (10)-(12).

    ``points`` (P, 2) [px], P >= 3, against the desired points factored in ``model``.
    """
    X = np.asarray(points, float) - model.origin
    B = model.X_d_tilde_pinv @ X  # (3, 2) = [dᵀ; Aᵀ]
    d = B[0]
    A = B[1:3].T
    residual = X - model.X_d_tilde @ B
    residual_rms = math.sqrt(np.add.reduce(residual**2, axis=None) / residual.size)  # np.mean's sum
    det_A = float(A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0])
    valid = (not model.collinear) and det_A > 0.0
    lam = math.sqrt(det_A) if det_A > 0.0 else 0.0
    # atan2 of (2λ sin φ, 2λ cos φ): λ > 0 cancels, so eqs. (11)-(12) need no division.
    phi_rad = math.atan2(A[0, 1] - A[1, 0], A[0, 0] + A[1, 1])
    phi = math.degrees(phi_rad) if config.angle_unit == "deg" else phi_rad
    x_a = np.array([d[0], d[1], lam, phi])
    return AffineFit(x_a=x_a, A=A, d=d, valid=valid, residual_rms_px=residual_rms)


def affine_features(
    points: np.ndarray, points_desired: np.ndarray, origin: np.ndarray, config: FeatureConfig
) -> AffineFit:
    """Eqs. (9)-(12) in one call: :func:`affine_model` then :func:`fit_affine`.

    ``points`` and ``points_desired`` are (P, 2) [px], P >= 3; ``origin`` (2,) [px].

    >>> xd = np.array([[0., 0.], [10., 0.], [10., 10.], [0., 10.]])
    >>> fit = affine_features(xd + [3., -2.], xd, xd.mean(0), FeatureConfig())
    >>> np.round(fit.x_a, 12).tolist()
    [3.0, -2.0, 1.0, 0.0]
    """
    return fit_affine(points, affine_model(points_desired, origin, config), config)


def similarity_matrix(lam: float, phi_rad: float) -> np.ndarray:
    """A of eq. (7): λ [[cos φ, sin φ], [-sin φ, cos φ]] (2, 2)."""
    c, s = np.cos(phi_rad), np.sin(phi_rad)
    return lam * np.array([[c, s], [-s, c]])


def affine_distortion(A: np.ndarray) -> tuple[float, float]:
    """The parts of A that x_a leaves out: (shear, aspect), both dimensionless.

    Every 2x2 matrix splits uniquely into a similarity and an anti-similarity part,

        A = [[p, q], [-q, p]] + [[r, s], [s, -r]],
        p = (a11 + a22)/2, q = (a12 - a21)/2, r = (a11 - a22)/2, s = (a12 + a21)/2,

    and eqs. (10)-(12) read the first: φ = atan2(q, p) exactly, and λ² = det A = p² + q² - r² - s².
    The second is what a tilt of the target (§3.1, case (c)) adds and eq. (7) cannot describe:
    ``aspect`` = r/λ (a stretch along the image x axis against y; > 0 when x grows more) and
    ``shear`` = s/λ (a stretch along the image diagonals). Both are 0 for A = λR(φ), and
    √(r² + s²) / √(p² + q²) = (σ₁ - σ₂) / (σ₁ + σ₂) with σ the singular values of A, so
    the pair's size does not depend on the in-plane rotation. (0, 0) for det A <= 0.

    >>> affine_distortion(np.array([[1.1, 0.0], [0.0, 1.0 / 1.1]]))[1] > 0
    True
    """
    A = np.asarray(A, float)
    det_A = float(A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0])
    if det_A <= 0.0:
        return 0.0, 0.0
    lam = math.sqrt(det_A)
    return float((A[0, 1] + A[1, 0]) / (2.0 * lam)), float((A[0, 0] - A[1, 1]) / (2.0 * lam))


def affine_point_map(model: AffineModel, config: FeatureConfig) -> np.ndarray:
    """M (4, m): the linear map from point-coordinate changes to affine-feature changes at the
    desired view, δx_a = M δx, so that Ĵ_a(0) = M Ĵ_x(0) starts eq. (13)/(14) from the same
    guess as eq. (5) (the ``from_J_x0`` initialisation).

    Derivation. x is stacked [x_1, y_1, x_2, y_2, ...] (m = 2P); X (P, 2) its rows measured
    from the origin. Eq. (9) is linear: B = X̃_d⁺ X, so with Π = X̃_d⁺ (3, P),
    d = B[0] gives δd_x = Σ_i Π_0i δx_i, δd_y = Σ_i Π_0i δy_i, and A = B[1:3]ᵀ gives
    δa11 = Σ Π_1i δx_i, δa12 = Σ Π_2i δx_i, δa21 = Σ Π_1i δy_i, δa22 = Σ Π_2i δy_i.
    At the desired view A = I (x = x_d): eq. (10) λ = √det A has δλ = (δa11 + δa22)/2 (the
    derivative of det at I is the trace), and eqs. (11)-(12), φ = atan2(a12 - a21, a11 + a22),
    have δφ = (δa12 - δa21)/2 rad (s = 0, c = 2 there). So the rows of M are
    d_x: (Π_0i, 0), d_y: (0, Π_0i), λ: (Π_1i/2, Π_2i/2), φ: (Π_2i/2, -Π_1i/2)·(180/π in deg),
    for the (x_i, y_i) columns of point i. It is exact for d and to first order (the
    linearisation at A = I) for λ and φ."""
    Pi = model.X_d_tilde_pinv  # (3, P)
    P = Pi.shape[1]
    M = np.zeros((4, 2 * P))
    M[0, 0::2] = Pi[0]
    M[1, 1::2] = Pi[0]
    M[2, 0::2] = 0.5 * Pi[1]
    M[2, 1::2] = 0.5 * Pi[2]
    M[3, 0::2] = 0.5 * Pi[2]
    M[3, 1::2] = -0.5 * Pi[1]
    if config.angle_unit == "deg":
        M[3] = np.degrees(M[3])
    M[2] *= config.lambda_scale
    return M
