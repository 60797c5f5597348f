"""The small helpers the control laws and the monitor call every tick return numpy's own
numbers, bit for bit: the servo's logs must not change by a speed-up."""

import math
import warnings

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from avs_cli.core import linalg
from avs_cli.core.linalg import condition, frobenius, identity, singular_values, svd_thin

FINITE = st.floats(-1e6, 1e6, allow_nan=False, allow_infinity=False)
SHAPES = st.tuples(st.integers(1, 8), st.integers(1, 8))


@settings(max_examples=200, deadline=None)
@given(arrays(float, SHAPES, elements=FINITE), st.booleans())
def test_frobenius_is_numpys_norm_bit_for_bit(M, transposed):
    M = M.T if transposed else M  # a non-contiguous view sums in numpy's order too
    assert frobenius(M) == np.linalg.norm(M)
    assert frobenius(M[0]) == np.linalg.norm(M[0])


@settings(max_examples=200, deadline=None)
@given(arrays(float, SHAPES, elements=FINITE))
def test_condition_is_numpys_cond_bit_for_bit(M):
    expected = np.linalg.cond(M)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # quietly, as numpy's: the monitor runs every tick
        got = condition(M)
    assert got == expected or (math.isinf(got) and math.isinf(expected))


def test_a_condition_past_the_largest_float_is_infinite_and_quiet():
    M = np.diag([1e6, 1e-305])  # s_min subnormal: s_max / s_min past the largest float
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert condition(M) == np.linalg.cond(M) == math.inf


def test_condition_of_a_singular_matrix_is_infinite_as_numpys():
    for M in (np.zeros((4, 7)), np.array([[1.0, 2.0], [2.0, 4.0]])):
        assert condition(M) == np.linalg.cond(M) or math.isinf(np.linalg.cond(M))
    assert math.isinf(condition(np.zeros((4, 7))))


def test_identity_is_a_shared_read_only_eye():
    eye = identity(7)
    assert eye is identity(7)
    assert np.array_equal(eye, np.eye(7)) and not eye.flags.writeable


@settings(max_examples=300, deadline=None)
@given(arrays(float, SHAPES, elements=FINITE | st.sampled_from([0.0, -0.0, 1e-300, 1e300])), st.booleans())
def test_the_svd_helpers_are_numpys_svd_bit_for_bit(M, transposed):
    M = M.T if transposed else M  # a non-contiguous view too
    U, s, Vt = np.linalg.svd(M, full_matrices=False)
    got = svd_thin(M)
    for array, expected in zip(got, (U, s, Vt)):
        assert array.tobytes() == expected.tobytes() and array.shape == expected.shape
    assert singular_values(M).tobytes() == np.linalg.svd(M, compute_uv=False).tobytes()


def test_the_svd_helpers_take_the_direct_path_here_and_answer_non_finite_input_as_numpy_does():
    if np.lib.NumpyVersion(np.__version__) >= "2.0.0":  # numpy 1 names its gufuncs otherwise: the long way
        assert linalg._SVD_THIN is not None, "numpy's svd gufuncs moved: the helpers take np.linalg.svd's long way"
        assert linalg._direct(np.ones((4, 6)))
    assert not linalg._direct(np.ones((4, 6), np.float32)) and not linalg._direct(np.ones((0, 6)))
    for bad in (np.nan, np.inf):
        M = np.ones((4, 6))
        M[1, 2] = bad
        assert not linalg._direct(M)
        for helper, numpys in ((svd_thin, lambda M: np.linalg.svd(M, full_matrices=False)),
                               (singular_values, lambda M: np.linalg.svd(M, compute_uv=False))):
            try:
                expected = numpys(M)
            except np.linalg.LinAlgError:  # NaN: numpy raises, and so must the helper
                with pytest.raises(np.linalg.LinAlgError):
                    helper(M)
            else:  # inf: numpy answers NaNs
                assert np.asarray(helper(M)[1] if helper is svd_thin else helper(M)).tobytes() == \
                    np.asarray(expected[1] if helper is svd_thin else expected).tobytes()
