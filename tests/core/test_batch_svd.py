"""The stacked SVD of the many-gain-sets re-run: one LAPACK call for a stack of equal matrices."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from avs_cli.core.batch import _svd_stack, pinv_damped_batch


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
