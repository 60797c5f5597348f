"""The many-gain-sets re-run on sets that share their estimate: one LAPACK call for a stack of
equal matrices, one eq. (4) update and one set of projections for sets that differ only in gains,
each set's numbers the same bits as its own computation."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from avs_cli.core.batch import _svd_stack, control_eq14_batch, estimator_update_batch, pinv_damped_batch


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), count=st.integers(2, 9), rows=st.integers(1, 8), cols=st.integers(1, 8))
def test_a_stack_of_equal_matrices_gives_the_numbers_of_the_full_stacked_svd(seed, count, rows, cols):
    M = np.repeat(np.random.default_rng(seed).normal(size=(1, rows, cols)), count, axis=0)
    for got, expected in zip(_svd_stack(M), np.linalg.svd(M, full_matrices=False)):
        assert got.shape == expected.shape
        assert got.tobytes() == np.ascontiguousarray(expected).tobytes()
    mu, rcond = np.linspace(0.0, 0.3, count), np.full(count, 1e-6)
    inverse = pinv_damped_batch(M, mu, rcond)
    for k in range(count):  # each set its own damping on the shared decomposition
        assert inverse[k].tobytes() == pinv_damped_batch(M[k : k + 1], mu[k], rcond[k])[0].tobytes()


def test_a_stack_with_one_different_matrix_is_decomposed_matrix_by_matrix():
    M = np.repeat(np.random.default_rng(3).normal(size=(1, 4, 7)), 5, axis=0)
    M[3, 1, 2] += 1e-15
    for got, expected in zip(_svd_stack(M), np.linalg.svd(M, full_matrices=False)):
        np.testing.assert_array_equal(got, expected)
        assert got.flags.writeable  # the stacked call's own arrays, not broadcast views


def test_a_stack_of_equal_matrices_holding_a_nan_fails_as_the_full_stacked_svd_does():
    M = np.repeat(np.random.default_rng(4).normal(size=(1, 4, 7)), 3, axis=0)
    M[:, 0, 0] = np.nan  # NaN ≠ NaN: not taken as equal, so LAPACK says what it says for K
    with pytest.raises(np.linalg.LinAlgError) as full:
        np.linalg.svd(M, full_matrices=False)
    with pytest.raises(np.linalg.LinAlgError, match=str(full.value)):
        _svd_stack(M)


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), count=st.integers(2, 7), rls=st.booleans())
def test_gain_only_sets_share_one_update_and_one_projection_with_each_sets_own_numbers(seed, count, rls):
    rng = np.random.default_rng(seed)
    n, m = 7, 8
    J_a = np.repeat(rng.normal(size=(1, 4, n)), count, axis=0)
    J_x = np.repeat(rng.normal(size=(1, m, n)), count, axis=0)
    W_a = np.repeat(np.eye(n)[None, None] * rng.uniform(0.5, 2.0), count, axis=0).repeat(4, axis=1)
    rho = np.full((count, 4), 0.9 if rls else 1.0)
    dx, u = rng.normal(size=4), rng.normal(size=n)
    J_new, W_new = estimator_update_batch(J_a, W_a, dx, u, rho, rls)
    assert J_new.strides[0] == 0 and W_new.strides[0] == 0  # one update, broadcast
    J_one, W_one = estimator_update_batch(J_a[:1], W_a[:1], dx, u, rho[:1], rls)
    for k in range(count):
        assert J_new[k].tobytes() == J_one[0].tobytes() and W_new[k].tobytes() == W_one[0].tobytes()
    # each set its own gains on the shared projections
    K_a = rng.uniform(0.01, 1.0, (count, 4))[:, :, None] * np.eye(4)
    K_x = rng.uniform(0.0, 0.01, (count, 1, 1)) * np.eye(m)
    rcond, mu = np.full(count, 1e-6), np.full(count, 0.05)
    e_a, e_x = rng.normal(size=4), rng.normal(size=m)
    u_all, null_all = control_eq14_batch(J_new, J_x, e_a, e_x, K_a, K_x, rcond, mu, terms=True)
    for k in range(count):
        u_k, null_k = control_eq14_batch(J_new[k:k + 1], J_x[k:k + 1], e_a, e_x, K_a[k:k + 1], K_x[k:k + 1],
                                         rcond[k:k + 1], mu[k:k + 1], terms=True)
        assert u_all[k].tobytes() == u_k[0].tobytes() and null_all[k].tobytes() == null_k[0].tobytes()


def test_sets_with_different_estimates_are_updated_set_by_set():
    rng = np.random.default_rng(5)
    J = rng.normal(size=(3, 4, 7))
    W = np.repeat(np.eye(7)[None, None], 3, axis=0).repeat(4, axis=1)
    dx, u, rho = rng.normal(size=4), rng.normal(size=7), np.ones((3, 4))
    J_new, _ = estimator_update_batch(J, W, dx, u, rho, False)
    assert J_new.strides[0] != 0
    for k in range(3):
        one, _ = estimator_update_batch(J[k:k + 1], W[k:k + 1], dx, u, rho[k:k + 1], False)
        np.testing.assert_allclose(J_new[k], one[0], rtol=0, atol=1e-15)
