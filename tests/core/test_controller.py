"""Control laws (5), (13), (14), the pseudo-inverses and the command limit."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from avs_cli.core.controller import control_eq5, control_eq13, control_eq14, limit_command
from avs_cli.core.linalg import pinv_damped, pinv_truncated

K_A = np.diag([0.03, 0.03, 0.8, 1.5])
RCOND = 1e-9


def random_case(seed):
    rng = np.random.default_rng(seed)
    return rng.normal(size=(4, 6)), rng.normal(size=(8, 6)), rng.normal(size=4), rng.normal(size=8)


@pytest.mark.parametrize("seed", range(5))
def test_eq14_equals_eq13_when_k_x_is_zero_and_the_points_move_only_affinely(seed):
    # With K_x = 0 the null-space term of eq. (14) still cancels the point motion that the
    # affine command causes, so the laws agree only when that motion has no component in
    # range(Ĵ_x N_a): e.g. when every point row is a combination of the affine rows.
    J_a, _, e_a, e_x = random_case(seed)
    C = np.random.default_rng(seed + 100).normal(size=(8, 4))
    J_x = C @ J_a
    u14 = control_eq14(J_a, J_x, e_a, e_x, K_A, np.zeros((8, 8)), RCOND, 0.0)
    u13 = control_eq13(J_a, e_a, K_A, np.zeros(6), RCOND)
    np.testing.assert_allclose(u14, u13, atol=1e-10)


@pytest.mark.parametrize("seed", range(5))
def test_eq14_is_eq13_with_the_point_task_as_its_redundancy_vector(seed):
    J_a, J_x, e_a, e_x = random_case(seed)
    K_x = 0.001 * np.eye(8)
    J_a_pinv = np.linalg.pinv(J_a)
    N_a = np.eye(6) - J_a_pinv @ J_a
    k_r = np.linalg.pinv(J_x @ N_a, rcond=1e-9) @ (K_x @ e_x - J_x @ J_a_pinv @ K_A @ e_a)
    u14 = control_eq14(J_a, J_x, e_a, e_x, K_A, K_x, RCOND, 0.0)
    np.testing.assert_allclose(u14, control_eq13(J_a, e_a, K_A, k_r, RCOND), atol=1e-10)


@pytest.mark.parametrize("seed", range(5))
def test_eq14_realises_the_affine_task_exactly_whatever_the_point_task(seed):
    J_a, J_x, e_a, e_x = random_case(seed)
    u = control_eq14(J_a, J_x, e_a, e_x, K_A, 0.5 * np.eye(8), RCOND, 0.0)
    np.testing.assert_allclose(J_a @ u, K_A @ e_a, atol=1e-10)


@pytest.mark.parametrize("mu", [0.0, 5.0])
def test_eq14_with_damping_keeps_the_affine_task_first(mu):
    J_a, J_x, e_a, e_x = random_case(7)
    u = control_eq14(J_a, J_x, e_a, e_x, K_A, 0.5 * np.eye(8), RCOND, mu)
    np.testing.assert_allclose(J_a @ u, K_A @ e_a, atol=1e-10)


def test_eq14_null_space_term_reduces_the_point_error_in_the_free_directions():
    J_a, J_x, e_a, e_x = random_case(3)
    K_x = np.eye(8)
    u_a = control_eq13(J_a, e_a, K_A, np.zeros(6), RCOND)
    u = control_eq14(J_a, J_x, e_a, e_x, K_A, K_x, RCOND, 0.0)
    # the secondary task is a least-squares step: it cannot leave the point residual worse
    assert np.linalg.norm(K_x @ e_x - J_x @ u) <= np.linalg.norm(K_x @ e_x - J_x @ u_a) + 1e-12


def test_eq5_with_a_full_rank_jacobian_solves_the_point_task_in_least_squares():
    rng = np.random.default_rng(4)
    J_x = rng.normal(size=(8, 6))
    x, x_d = rng.normal(size=8), rng.normal(size=8)
    u = control_eq5(J_x, x, x_d, x_d, np.eye(8), np.zeros(6), RCOND)
    np.testing.assert_allclose(u, np.linalg.lstsq(J_x, x_d - x, rcond=None)[0], atol=1e-10)


def test_eq5_redundancy_term_moves_only_in_the_null_space():
    rng = np.random.default_rng(5)
    J_x = rng.normal(size=(4, 6))  # wide: a 2-dimensional null space
    x = x_d = np.zeros(4)
    k_r = rng.normal(size=6)
    u = control_eq5(J_x, x, x_d, x_d, np.eye(4), k_r, RCOND)
    np.testing.assert_allclose(J_x @ u, 0.0, atol=1e-10)
    assert np.linalg.norm(u) > 0.1


def test_the_truncated_pinv_ignores_round_off_singular_values():
    M = np.outer([1.0, 2.0, 3.0], [1.0, -1.0]) + 1e-14 * np.eye(3, 2)
    P = pinv_truncated(M, 1e-9)
    assert np.linalg.norm(P) < 1.0  # an untruncated pinv would be ~1e14
    np.testing.assert_allclose(M @ P @ M, M, atol=1e-12)


@settings(max_examples=50, deadline=None)
@given(arrays(float, (5, 3), elements=st.floats(-10, 10)))
def test_the_damped_inverse_with_zero_damping_is_the_truncated_pinv(M):
    np.testing.assert_allclose(pinv_damped(M, 0.0, 1e-9), pinv_truncated(M, 1e-9), atol=1e-9)


def test_the_damped_inverse_is_the_closed_form_damped_least_squares():
    rng = np.random.default_rng(6)
    M, mu = rng.normal(size=(8, 6)), 5.0
    expected = np.linalg.solve(M.T @ M + mu**2 * np.eye(6), M.T)
    np.testing.assert_allclose(pinv_damped(M, mu, 1e-12), expected, atol=1e-12)


def test_the_scale_limit_keeps_the_command_direction():
    u, clipped = limit_command(np.array([0.6, -0.3, 0.0]), 0.3, "scale")
    assert clipped
    np.testing.assert_allclose(u, [0.3, -0.15, 0.0])


def test_the_clip_limit_clips_each_joint():
    u, clipped = limit_command(np.array([0.6, -0.3, 0.1]), 0.2, "clip")
    assert clipped
    np.testing.assert_allclose(u, [0.2, -0.2, 0.1])


def test_no_limit_means_the_command_passes_unchanged():
    u, clipped = limit_command(np.array([10.0, -3.0]), 0.0, "scale")
    assert not clipped
    np.testing.assert_allclose(u, [10.0, -3.0])
