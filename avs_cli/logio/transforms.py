"""Rotation matrix <-> unit quaternion, in the (x, y, z, w) order of geometry_msgs/Quaternion.

Pure functions on arrays. ``R`` is a (3, 3) rotation matrix; ``q`` a (4,) unit quaternion
[x, y, z, w] with w >= 0 (q and -q are the same rotation; we return the one with w >= 0).
"""

from __future__ import annotations

import numpy as np


def quaternion_from_rotation(R: np.ndarray) -> np.ndarray:
    """The unit quaternion [x, y, z, w] (w >= 0) of the rotation matrix ``R`` (3, 3).

    Shepperd's method: take the square root of whichever of 4w², 4x², 4y², 4z² is largest,
    so the divisor is never small and the result is accurate for every rotation (a plain
    ``w = sqrt(1 + trace) / 2`` loses all precision near 180°).

    >>> quaternion_from_rotation(np.diag([1.0, -1.0, -1.0]))  # 180° about x
    array([1., 0., 0., 0.])
    """
    R = np.asarray(R, dtype=np.float64)
    if R.shape != (3, 3):
        raise ValueError(f"expected a (3, 3) rotation matrix, got shape {R.shape}")
    r00, r01, r02 = R[0]
    r10, r11, r12 = R[1]
    r20, r21, r22 = R[2]
    trace = r00 + r11 + r22
    # Each row: the four components scaled by 4 * (the one whose square root we take).
    if trace >= max(r00, r11, r22):
        s = 2.0 * np.sqrt(max(1.0 + trace, 0.0))  # s = 4w
        q = np.array([r21 - r12, r02 - r20, r10 - r01, 0.25 * s * s]) / s
    elif r00 >= r11 and r00 >= r22:
        s = 2.0 * np.sqrt(max(1.0 + r00 - r11 - r22, 0.0))  # s = 4x
        q = np.array([0.25 * s * s, r01 + r10, r02 + r20, r21 - r12]) / s
    elif r11 >= r22:
        s = 2.0 * np.sqrt(max(1.0 - r00 + r11 - r22, 0.0))  # s = 4y
        q = np.array([r01 + r10, 0.25 * s * s, r12 + r21, r02 - r20]) / s
    else:
        s = 2.0 * np.sqrt(max(1.0 - r00 - r11 + r22, 0.0))  # s = 4z
        q = np.array([r02 + r20, r12 + r21, 0.25 * s * s, r10 - r01]) / s
    q /= np.linalg.norm(q)
    return -q if q[3] < 0.0 else q


def rotation_from_quaternion(q: np.ndarray) -> np.ndarray:
    """The rotation matrix (3, 3) of the quaternion ``q`` = [x, y, z, w] (normalised first)."""
    q = np.asarray(q, dtype=np.float64)
    if q.shape != (4,):
        raise ValueError(f"expected a (4,) quaternion [x, y, z, w], got shape {q.shape}")
    norm = np.linalg.norm(q)
    if norm == 0.0:
        raise ValueError("the zero quaternion is not a rotation")
    x, y, z, w = q / norm
    return np.array(
        [
            [1.0 - 2.0 * (y * y + z * z), 2.0 * (x * y - z * w), 2.0 * (x * z + y * w)],
            [2.0 * (x * y + z * w), 1.0 - 2.0 * (x * x + z * z), 2.0 * (y * z - x * w)],
            [2.0 * (x * z - y * w), 2.0 * (y * z + x * w), 1.0 - 2.0 * (x * x + y * y)],
        ]
    )
