"""Ground truth for the log: the true Jacobians Ĵ should approach, in closed form.

This lives in the experiment layer because it needs both the simulation (true projection) and
the feature definition; the servo pipeline never sees its output.

The true J_x and J_a are derivatives of the true projection of the marker centres with respect
to the controlled joints, the target held at its current pose:

- the camera's twist per joint, (J_v, J_ω) in the world frame, is pybullet's
  ``calculateJacobian`` at the optical centre (``World.camera_jacobian``);
- a marker centre P (camera frame, (X, Y, Z)) fixed in the world moves as
  dP/dθ = -Rᵀ J_v + [P]_× Rᵀ J_ω (R the camera's orientation), and its pixel
  x = (f_x X + s Y)/Z + c_x, y = f_y Y/Z + c_y moves as the pinhole's derivative of that
  (each point's interaction matrix times the camera twist): this is J_x;
- the affine features are a function of the points through eq. (9)'s least-squares fit,
  B = X̃_d⁺ X, so dB/dθ = X̃_d⁺ dX/dθ; then λ = √det A (eq. (10)) gives
  dλ = d(det A) / 2λ and φ = atan2(a12 − a21, a11 + a22) (eqs. (11)-(12)) gives
  dφ = (c ds − s dc) / (s² + c²) with s = a12 − a21, c = a11 + a22: this is J_a.

:func:`truth_step_fd`, the forward differences of the true projection that the log carried
before, is kept as the reference the tests check the closed form against.
"""

from __future__ import annotations

import math

import numpy as np

from avs_cli.core.features import AffineModel, FeatureConfig, fit_affine
from avs_cli.logio.records import TruthStep
from avs_cli.sim.world import World

#: finite-difference step [rad]: the projection is smooth and evaluated in float64, so a
#: forward difference this small has truncation error far below a pixel's millionth.
FD_STEP_RAD = 1e-6


def projection_jacobian(K: np.ndarray, c_points: np.ndarray, dP: np.ndarray) -> np.ndarray:
    """d(pixel)/dθ (P, 2, n) of the pinhole K (3, 3) at the camera-frame points ``c_points``
    (P, 3) [m] moving as ``dP`` (P, 3, n) [m per joint unit]."""
    X, Y, Z = c_points[:, 0:1], c_points[:, 1:2], c_points[:, 2:3]
    dX, dY, dZ = dP[:, 0, :], dP[:, 1, :], dP[:, 2, :]
    fx, s, fy = K[0, 0], K[0, 1], K[1, 1]
    du = ((fx * dX + s * dY) - (fx * X + s * Y) * dZ / Z) / Z
    dv = (fy * dY - fy * Y * dZ / Z) / Z
    return np.stack([du, dv], axis=1)


def affine_jacobian(
    points: np.ndarray, dX: np.ndarray, affine: AffineModel, features: FeatureConfig
) -> np.ndarray:
    """d x_a / dθ (4, n) of eqs. (9)-(12) at ``points`` (P, 2) [px] moving as ``dX`` (P, 2, n)."""
    B = affine.X_d_tilde_pinv @ (np.asarray(points, float) - affine.origin)  # (3, 2)
    dB = np.tensordot(affine.X_d_tilde_pinv, dX, axes=1)  # (3, 2, n)
    a11, a12, a21, a22 = B[1, 0], B[2, 0], B[1, 1], B[2, 1]  # A = B[1:3]ᵀ
    da11, da12, da21, da22 = dB[1, 0], dB[2, 0], dB[1, 1], dB[2, 1]
    det_A = a11 * a22 - a12 * a21
    d_det = da11 * a22 + a11 * da22 - da12 * a21 - a12 * da21
    d_lam = d_det / (2.0 * math.sqrt(det_A)) if det_A > 0.0 else np.zeros_like(d_det)
    s, c = a12 - a21, a11 + a22
    d_phi = (c * (da12 - da21) - s * (da11 + da22)) / (s * s + c * c)
    if features.angle_unit == "deg":
        d_phi = np.degrees(d_phi)
    return np.vstack([dB[0, 0], dB[0, 1], d_lam, d_phi])


def truth_step(
    world: World,
    step: int,
    affine: AffineModel,
    features: FeatureConfig,
    rad_per_unit: float,
) -> TruthStep:
    """True points (P, 2) [px] and Jacobians J_x (m, n), J_a (4, n) per servo joint unit at
    the current joint angles and target pose, in closed form (module docstring); the affine
    features are those of the servo's own desired points (``affine``)."""
    w_T_c = world.w_T_c()
    R, p = w_T_c[:3, :3], w_T_c[:3, 3]
    K = world.intrinsics()
    c_points = (world.marker_points_world() - p) @ R  # Rᵀ (x - p), row-wise
    uvw = c_points @ K.T
    p0 = uvw[:, :2] / uvw[:, 2:3]  # World.project_markers, the same operations
    J_v, J_w = world.camera_jacobian()  # (3, n) per rad, world frame
    v_c, w_c = R.T @ J_v, R.T @ J_w
    # dP/dθ = -v_c - ω_c × P = -v_c + P × ω_c, per point and joint: (P, 3, n)
    X, Y, Z = c_points[:, 0:1], c_points[:, 1:2], c_points[:, 2:3]
    dP = np.stack(
        [Y * w_c[2] - Z * w_c[1] - v_c[0], Z * w_c[0] - X * w_c[2] - v_c[1], X * w_c[1] - Y * w_c[0] - v_c[2]],
        axis=1,
    )
    dX = projection_jacobian(K, c_points, dP)  # (P, 2, n) px per rad
    J_x = dX.reshape(-1, dX.shape[2])
    J_a = affine_jacobian(p0, dX, affine, features)
    return TruthStep(step=step, points_true=p0, J_a_true=J_a * rad_per_unit, J_x_true=J_x * rad_per_unit)


def truth_step_fd(
    world: World,
    step: int,
    affine: AffineModel,
    features: FeatureConfig,
    rad_per_unit: float,
    step_rad: float = FD_STEP_RAD,
    central: bool = False,
) -> TruthStep:
    """The reference for :func:`truth_step`: the same Jacobians by forward (or, with
    ``central``, central) differences of the true projection, ``step_rad`` [rad] per joint."""
    q = world.controlled_positions_rad()
    p0 = world.project_markers(q)
    a0 = fit_affine(p0, affine, features).x_a
    n = q.size
    J_x = np.empty((p0.size, n))
    J_a = np.empty((4, n))
    for j in range(n):
        dq = q.copy()
        dq[j] += step_rad
        p = world.project_markers(dq)
        a = fit_affine(p, affine, features).x_a
        if central:
            dq[j] -= 2.0 * step_rad
            p_back = world.project_markers(dq)
            J_x[:, j] = (p - p_back).reshape(-1) / (2.0 * step_rad)
            J_a[:, j] = (a - fit_affine(p_back, affine, features).x_a) / (2.0 * step_rad)
        else:
            J_x[:, j] = (p - p0).reshape(-1) / step_rad
            J_a[:, j] = (a - a0) / step_rad
    return TruthStep(step=step, points_true=p0, J_a_true=J_a * rad_per_unit, J_x_true=J_x * rad_per_unit)
