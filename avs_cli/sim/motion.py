"""Scripted target motion: pure functions of time, no pybullet.

The target pose at time t is ``t0_T_t = target_offset(motions, t)``: the pose of the target
in its own initial frame, whose axes are the initial camera axes (x right in the image,
y down, z along the optical axis away from the camera) and whose origin is the target
centre. Translations add; rotations turn about the target centre.
"""

from __future__ import annotations

import math
from collections.abc import Iterable

import numpy as np
import numpy.typing as npt

from avs_cli.errors import SimError
from avs_cli.sim.config import Motion

#: A homogeneous transform, shape (4, 4).
Transform = npt.NDArray[np.float64]


def excursion(motion: Motion, t_s: float) -> float:
    """The excursion s(t) in [0, 1] of ``motion`` at time ``t_s`` [s].

    τ = (t - start_s) / (end_s - start_s); s = 0 outside [0, 1] in τ.
    ``cosine``: s = (1 - cos 2πτ) / 2 (smooth, zero velocity at both ends);
    ``triangle``: s = 1 - |2τ - 1| (linear out and back, peak at τ = 1/2).

    >>> m = Motion("translate", (1.0, 0.0, 0.0), 0.25, 4.0, 17.0)
    >>> excursion(m, 4.0), excursion(m, 10.5), excursion(m, 17.0)
    (0.0, 1.0, 0.0)
    """
    duration_s = motion.end_s - motion.start_s
    if duration_s <= 0.0:
        return 0.0
    tau = (t_s - motion.start_s) / duration_s
    if tau <= 0.0 or tau >= 1.0:
        return 0.0
    if motion.profile == "cosine":
        return 0.5 * (1.0 - math.cos(2.0 * math.pi * tau))
    if motion.profile == "triangle":
        return 1.0 - abs(2.0 * tau - 1.0)
    raise SimError(f"unknown motion profile {motion.profile!r}")


def validate_motion(motion: Motion) -> None:
    """Raise ``SimError`` (one line) if ``motion`` cannot be played."""
    if motion.kind not in ("translate", "rotate"):
        raise SimError(f"unknown motion kind {motion.kind!r}; use 'translate' or 'rotate'")
    if motion.profile not in ("cosine", "triangle"):
        raise SimError(f"unknown motion profile {motion.profile!r}; use 'cosine' or 'triangle'")
    if not motion.end_s > motion.start_s:
        raise SimError(f"motion end_s {motion.end_s} must be after start_s {motion.start_s}")
    _unit(motion.axis)


def _unit(axis: tuple[float, float, float]) -> npt.NDArray[np.float64]:
    a = np.asarray(axis, dtype=np.float64)
    norm = float(np.linalg.norm(a))
    if norm == 0.0:
        raise SimError("motion axis must not be the zero vector")
    return a / norm


def rotation_about(axis: tuple[float, float, float], angle_rad: float) -> npt.NDArray[np.float64]:
    """Rotation matrix (3, 3) of ``angle_rad`` about ``axis`` (Rodrigues' formula)."""
    k = _unit(axis)
    k_hat = np.array([[0.0, -k[2], k[1]], [k[2], 0.0, -k[0]], [-k[1], k[0], 0.0]])
    return np.eye(3) + math.sin(angle_rad) * k_hat + (1.0 - math.cos(angle_rad)) * (k_hat @ k_hat)


def target_offset(motions: Iterable[Motion], t_s: float) -> Transform:
    """The target pose ``t0_T_t`` (4, 4) at ``t_s`` [s] in its initial frame.

    Position = sum over motions of s(t)·amount·axis [m]; orientation = the product of the
    rotations, about the target centre, applied in the order the motions are listed (each
    axis is in the initial camera frame). Overlapping motions simply compose.
    """
    T = np.eye(4)
    for motion in motions:
        s = excursion(motion, t_s)
        if s == 0.0:
            continue
        if motion.kind == "translate":
            T[:3, 3] += s * motion.amount * _unit(motion.axis)
        elif motion.kind == "rotate":
            T[:3, :3] = rotation_about(motion.axis, math.radians(s * motion.amount)) @ T[:3, :3]
        else:
            raise SimError(f"unknown motion kind {motion.kind!r}")
    return T
