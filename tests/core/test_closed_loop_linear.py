"""The estimator + controller close the loop on the linear plant x(k+1) = x(k) + J u(k)."""

import numpy as np
import pytest

from avs_cli.core.controller import control_eq5, control_eq14, limit_command
from avs_cli.core.estimator import EstimatorConfig, initial_estimator, update
from avs_cli.core.features import AFFINE_DESIRED, FeatureConfig, affine_features

PAPER_J_A0 = np.array([[5, 0, 0, 5, 0, 1], [0, -5, -1, 1, -5, 1], [1, 1, 1, 1, 0, 2], [-5, 1, 1, 1, 1, 1]], float)
PAPER_J_X0 = np.array(
    [[1, 0, 0, 1, 0, 1], [0, -1, -1, 1, -1, 1], [2, 0, 0, 1, 0, 2], [0, -2, -1, 1, -1, 2],
     [3, 0, 0, 1, 0, 1], [0, -3, -1, 3, -1, 1], [4, 0, 0, 4, 0, 1], [0, -4, -1, 1, -4, 1]], float)
K_A = np.diag([0.03, 0.03, 0.8, 1.5])
K_X = 0.001 * np.eye(8)
X_D = np.array([[200.0, 200.0], [300.0, 200.0], [300.0, 300.0], [200.0, 300.0]])


def interaction_matrix(points_px, f_px=700.0, depth_m=2.0, centre=(256.0, 256.0)):
    """Pixel velocity per camera twist [m, rad] of points at one depth (the IBVS matrix)."""
    rows = []
    for u, v in points_px:
        x, y = (u - centre[0]) / f_px, (v - centre[1]) / f_px
        rows.append(f_px * np.array([-1 / depth_m, 0, x / depth_m, x * y, -(1 + x * x), y]))
        rows.append(f_px * np.array([0, -1 / depth_m, y / depth_m, 1 + y * y, -x * y, -x]))
    return np.array(rows)


def true_point_jacobian(seed):
    """(8, 6) pixels per degree: a camera twist map of a plausible 6-joint arm."""
    rng = np.random.default_rng(seed)
    R = np.eye(6) + 0.3 * rng.normal(size=(6, 6))  # joints → twist, well conditioned
    deg = np.pi / 180
    scale = np.diag([1.0, 1.0, 1.0, 1.0, 1.0, 1.0]) * deg
    return interaction_matrix(X_D) @ R @ scale


def run_loop(law, J_true, x0, ticks, J_x0, J_a0, rate_limit=0.3, mu=5.0):
    cfg = EstimatorConfig()
    est_a, est_x = initial_estimator(J_a0, cfg), initial_estimator(J_x0, cfg)
    origin = X_D.mean(0)
    fc = FeatureConfig()
    x = x0.reshape(-1).copy()
    x_prev = x_a_prev = u_prev = None
    for _ in range(ticks):
        x_a = affine_features(x.reshape(-1, 2), X_D, origin, fc).x_a
        if x_prev is not None:
            est_a = update(est_a, x_a - x_a_prev, u_prev, cfg)
            est_x = update(est_x, x - x_prev, u_prev, cfg)
        if law == "eq14":
            u = control_eq14(est_a.J_hat, est_x.J_hat, AFFINE_DESIRED - x_a, X_D.reshape(-1) - x, K_A, K_X, 1e-6, mu)
        else:
            u = control_eq5(est_x.J_hat, x, X_D.reshape(-1), X_D.reshape(-1), 0.03 * np.eye(8), np.zeros(6), 1e-6)
        u, _ = limit_command(u, rate_limit, "scale")
        x_prev, x_a_prev, u_prev = x.copy(), x_a, u
        x = x + J_true @ u
    return x.reshape(-1, 2)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_eq14_with_the_paper_gains_brings_a_displaced_view_back_on_a_linear_plant(seed):
    J_true = true_point_jacobian(seed)
    x0 = X_D + np.array([6.0, -4.0])  # a translated view
    x_end = run_loop("eq14", J_true, x0, 1500, PAPER_J_X0, PAPER_J_A0)
    assert np.max(np.linalg.norm(x_end - X_D, axis=1)) < 0.5


def test_eq5_brings_a_displaced_view_back_on_a_linear_plant_from_a_nearby_estimate():
    J_true = true_point_jacobian(0)
    x0 = X_D + np.array([5.0, 3.0])
    x_end = run_loop("eq5", J_true, x0, 800, J_true + 0.05 * np.ones_like(J_true), PAPER_J_A0)
    assert np.max(np.linalg.norm(x_end - X_D, axis=1)) < 0.5
