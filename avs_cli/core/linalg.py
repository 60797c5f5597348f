"""Inverses used by the control laws, each with its regularisation stated.

``pinv_truncated`` zeroes singular values below ``rcond`` times the largest: Ĵ_x N_a of
eq. (14) has rank n - 4 = 2 for n = 6 and an untruncated pseudo-inverse would invert
round-off. ``pinv_damped`` is the damped least-squares inverse (MᵀM + μ²I)⁻¹Mᵀ, computed
through the SVD as V diag(s / (s² + μ²)) Uᵀ.
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import Any

import numpy as np

_TINY = np.finfo(float).tiny

_SVD_THIN: Any = None
_SVD_VALUES: Any = None
try:  # numpy's own LAPACK gufuncs, the ones np.linalg.svd calls for a real 2-D matrix (numpy 2)
    from numpy.linalg import _umath_linalg

    _SVD_THIN, _SVD_VALUES = _umath_linalg.svd_s, _umath_linalg.svd
except (ImportError, AttributeError):  # another layout (numpy 1): np.linalg.svd itself
    pass


def _direct(M: np.ndarray) -> bool:
    """Whether M may take numpy's gufunc directly: finite (NaN or ±inf sum to a non-finite
    value; so does a sum past the largest float, which then takes the long way), float64,
    2-D, not empty."""
    return _SVD_THIN is not None and M.dtype == np.float64 and M.ndim == 2 and M.size > 0 and math.isfinite(M.sum())


def _numpy_thin(M: np.ndarray) -> Any:
    return tuple(np.linalg.svd(M, full_matrices=False))


def _numpy_values(M: np.ndarray) -> Any:
    return np.linalg.svd(M, compute_uv=False)


def _svd(M: np.ndarray, gufunc: Any, signature: str, numpys: Any) -> Any:
    """``numpys(M)`` (np.linalg.svd as asked), the same bits, by numpy's LAPACK ``gufunc``
    where :func:`_direct` allows; otherwise, or where LAPACK did not converge (NaN in the
    singular values), np.linalg.svd itself, so its errors are numpy's."""
    if not _direct(M):
        return numpys(M)
    out = gufunc(M, signature=signature)
    s = out[1] if isinstance(out, tuple) else out
    return out if s[0] == s[0] else numpys(M)


def svd_thin(M: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(U, s, Vᵀ) = ``np.linalg.svd(M, full_matrices=False)``, the same bits: numpy's LAPACK
    gufunc called as np.linalg.svd calls it, without its dispatch (~5 of its ~11 µs on the
    4x6 Ĵ_a of eq. (14)). A matrix that is not finite float64 2-D goes through np.linalg.svd,
    so its errors (LinAlgError: SVD did not converge) are the same too."""
    return _svd(M, _SVD_THIN, "d->ddd", _numpy_thin)


def singular_values(M: np.ndarray) -> np.ndarray:
    """``np.linalg.svd(M, compute_uv=False)``, the same bits, as :func:`svd_thin`."""
    return _svd(M, _SVD_VALUES, "d->d", _numpy_values)


@lru_cache(maxsize=16)
def identity(n: int) -> np.ndarray:
    """I (n, n), one read-only array per n (the null-space projectors I - J⁺J of every tick)."""
    eye = np.eye(n)
    eye.setflags(write=False)
    return eye


def frobenius(M: np.ndarray) -> float:
    """‖M‖_F: what ``np.linalg.norm(M)`` returns (√ of the same dot product), without its
    dispatch."""
    flat = M.ravel(order="K")  # the order norm sums in
    return math.sqrt(flat.dot(flat))


def condition(M: np.ndarray) -> float:
    """s_max / s_min of a finite M from its singular values alone: what ``np.linalg.cond(M)``
    returns (inf where s_min = 0), without its dispatch."""
    s = singular_values(M)
    if not s[-1] > 0.0:
        return math.inf
    with np.errstate(over="ignore"):  # as np.linalg.cond: a ratio past the largest float is inf
        return float(s[0] / s[-1])


def pinv_truncated(M: np.ndarray, rcond: float, scale: float = 0.0) -> np.ndarray:
    """Moore-Penrose pseudo-inverse (n, m) of M (m, n), singular values below
    ``rcond * max(s_max, scale)`` treated as zero.

    ``scale`` is the size of the problem M came from: M = Ĵ_x N_a is all round-off when the
    affine task leaves the points nothing to do, and its own s_max is then round-off too, so
    the cut-off is taken relative to ‖Ĵ_x‖ instead."""
    U, s, Vt = svd_thin(M)
    if s.size == 0 or s[0] <= _TINY:  # all zero (or subnormal): nothing to invert
        return np.zeros(M.shape[::-1])
    keep = s > rcond * max(s[0], scale)
    s_inv = np.divide(1.0, s, out=np.zeros_like(s), where=keep)  # 1/s where kept, else 0
    return (Vt.T * s_inv) @ U.T


def pinv_damped(M: np.ndarray, mu: float, rcond: float, scale: float = 0.0) -> np.ndarray:
    """Damped least-squares inverse (n, m) of M (m, n): (MᵀM + μ²I)⁻¹Mᵀ.

    Singular values below ``rcond * max(s_max, scale)`` are treated as zero first, as in
    :func:`pinv_truncated`, so μ = 0 gives exactly the truncated pseudo-inverse.
    """
    if mu == 0.0:
        return pinv_truncated(M, rcond, scale)
    U, s, Vt = svd_thin(M)
    if s.size == 0 or s[0] <= _TINY:  # all zero (or subnormal): nothing to invert
        return np.zeros(M.shape[::-1])
    keep = s > rcond * max(s[0], scale)
    s_inv = np.where(keep, s / (s**2 + mu**2), 0.0)
    return (Vt.T * s_inv) @ U.T
