"""Rotations and rigid transforms: the project's one implementation (sim and logio use it).

Pure functions on arrays. ``R`` is a (3, 3) rotation matrix; ``q`` a (4,) unit quaternion
[x, y, z, w] (the order of geometry_msgs/Quaternion and of pybullet) with w >= 0 (q and -q
are the same rotation; we return the one with w >= 0); ``T`` a (4, 4) homogeneous transform,
``a_T_b`` the pose of frame b in frame a.
"""

from __future__ import annotations

import math

import numpy as np


def rpy_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """The rotation (3, 3) of URDF's ``rpy`` [rad]: R = Rz(yaw) Ry(pitch) Rx(roll)."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def axis_rotation(axis: np.ndarray, angle_rad: float) -> np.ndarray:
    """Rotation (3, 3) of ``angle_rad`` about the unit vector ``axis`` (Rodrigues)."""
    x, y, z = axis
    c, s = math.cos(angle_rad), math.sin(angle_rad)
    v = 1.0 - c
    return np.array(
        [
            [c + x * x * v, x * y * v - z * s, x * z * v + y * s],
            [y * x * v + z * s, c + y * y * v, y * z * v - x * s],
            [z * x * v - y * s, z * y * v + x * s, c + z * z * v],
        ]
    )


def transform(R: np.ndarray, p: np.ndarray) -> np.ndarray:
    """The homogeneous transform (4, 4) with rotation ``R`` (3, 3) and translation ``p`` (3,)."""
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def inverse_transform(a_T_b: np.ndarray) -> np.ndarray:
    """``b_T_a`` of a rigid transform ``a_T_b`` (4, 4): [R^T, -R^T p]."""
    R, p = a_T_b[:3, :3], a_T_b[:3, 3]
    return transform(R.T, -R.T @ p)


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
    return np.array(quaternion_from_rows(R.tolist()))


def quaternion_from_rows(rows: list[list[float]]) -> tuple[float, float, float, float]:
    """:func:`quaternion_from_rotation` on the rows of ``R`` as Python floats (the first three
    entries of the first three rows: ``T.tolist()`` of a (4, 4) transform will do), unchecked.

    The hot path of /tf (ten transforms per tick): Python floats are ~5x faster than numpy
    scalars for these few operations, and no array is built.
    """
    row0, row1, row2 = rows[0], rows[1], rows[2]
    r00, r01, r02 = row0[0], row0[1], row0[2]
    r10, r11, r12 = row1[0], row1[1], row1[2]
    r20, r21, r22 = row2[0], row2[1], row2[2]
    trace = r00 + r11 + r22
    # Each row: the four components scaled by 4 * (the one whose square root we take).
    if trace >= max(r00, r11, r22):
        s = 2.0 * math.sqrt(max(1.0 + trace, 0.0))  # s = 4w
        q = (r21 - r12, r02 - r20, r10 - r01, 0.25 * s * s)
    elif r00 >= r11 and r00 >= r22:
        s = 2.0 * math.sqrt(max(1.0 + r00 - r11 - r22, 0.0))  # s = 4x
        q = (0.25 * s * s, r01 + r10, r02 + r20, r21 - r12)
    elif r11 >= r22:
        s = 2.0 * math.sqrt(max(1.0 - r00 + r11 - r22, 0.0))  # s = 4y
        q = (r01 + r10, 0.25 * s * s, r12 + r21, r02 - r20)
    else:
        s = 2.0 * math.sqrt(max(1.0 - r00 - r11 + r22, 0.0))  # s = 4z
        q = (r02 + r20, r12 + r21, 0.25 * s * s, r10 - r01)
    x, y, z, w = q[0] / s, q[1] / s, q[2] / s, q[3] / s
    norm = math.sqrt(x * x + y * y + z * z + w * w)
    sign = -1.0 if w < 0.0 else 1.0
    return (sign * x / norm, sign * y / norm, sign * z / norm, sign * w / norm)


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
