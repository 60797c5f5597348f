"""Eq. (4): the secant condition, convergence on a static linear plant, RLS."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from avs_cli.core.estimator import EstimatorConfig, initial_estimator, update

finite = st.floats(-10, 10, allow_nan=False)


@settings(max_examples=100, deadline=None)
@given(
    J0=arrays(float, (3, 4), elements=finite),
    u=arrays(float, (4,), elements=st.floats(-5, 5)),
    dx=arrays(float, (3,), elements=finite),
    rho=st.floats(1e-3, 10),
)
def test_a_fixed_update_satisfies_the_damped_secant_condition(J0, u, dx, rho):
    cfg = EstimatorConfig(kind="fixed", rho=rho)
    new = update(initial_estimator(J0, cfg), dx, u, cfg)
    uu = u @ u
    expected = J0 @ u + (dx - J0 @ u) * uu / (rho + uu)
    np.testing.assert_allclose(new.J_hat @ u, expected, rtol=1e-9, atol=1e-9)


def test_a_fixed_update_changes_each_row_only_along_the_command():
    J0 = np.zeros((2, 3))
    cfg = EstimatorConfig()
    u = np.array([1.0, 0.0, 0.0])
    new = update(initial_estimator(J0, cfg), np.array([2.0, -4.0]), u, cfg)
    np.testing.assert_allclose(new.J_hat, [[1.0, 0, 0], [-2.0, 0, 0]])


def test_each_row_has_its_own_rho():
    cfg = EstimatorConfig(rho=(1.0, 3.0))
    u = np.array([1.0])
    new = update(initial_estimator(np.zeros((2, 1)), cfg), np.array([2.0, 2.0]), u, cfg)
    np.testing.assert_allclose(new.J_hat[:, 0], [1.0, 0.5])


@pytest.mark.parametrize("kind", ["fixed", "rls"])
def test_the_estimate_converges_to_the_true_jacobian_of_a_static_linear_plant(kind):
    rng = np.random.default_rng(0)
    J_true = rng.normal(size=(8, 6))
    cfg = EstimatorConfig(kind=kind, rho=1.0 if kind == "fixed" else 0.9, W0=1.0)
    state = initial_estimator(np.zeros((8, 6)), cfg)
    for _ in range(600):
        u = rng.normal(size=6)  # persistently exciting
        state = update(state, J_true @ u, u, cfg)
    np.testing.assert_allclose(state.J_hat, J_true, atol=1e-6)


def test_rls_with_forgetting_converges_faster_than_the_fixed_update():
    rng = np.random.default_rng(1)
    J_true = rng.normal(size=(4, 6))
    fixed, rls = EstimatorConfig("fixed"), EstimatorConfig("rls", rho=0.95, W0=1e4)
    s_fixed, s_rls = initial_estimator(np.zeros((4, 6)), fixed), initial_estimator(
        np.zeros((4, 6)), rls
    )
    for _ in range(12):
        u = 0.1 * rng.normal(size=6)
        s_fixed = update(s_fixed, J_true @ u, u, fixed)
        s_rls = update(s_rls, J_true @ u, u, rls)
    assert np.linalg.norm(s_rls.J_hat - J_true) < 0.1 * np.linalg.norm(s_fixed.J_hat - J_true)


def test_the_update_is_skipped_for_commands_below_the_threshold():
    cfg = EstimatorConfig(min_command_norm=0.1)
    state = initial_estimator(np.ones((2, 2)), cfg)
    assert update(state, np.array([5.0, 5.0]), np.array([0.01, 0.0]), cfg) is state
