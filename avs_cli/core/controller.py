"""Control laws: eq. (5) points only, eq. (13) affine only, eq. (14) affine first, points in
its null space. Then the command limit.

Shapes: n joints, m = 2P point coordinates. Ĵ_a (4, n), Ĵ_x (m, n), K_a (4, 4), K_x (m, m),
e_a = x_ad - x_a (4,), e_x = x_d - x (m,), k_r (n,). Commands u (n,) are joint increments per
tick in the scenario's joint unit.

    (5)  u = Ĵ⁺(x_d(k+1) - x_d(k)) + (I - Ĵ⁺Ĵ) k_r + Ĵ⁺ K (x_d(k+1) - x(k))
    (13) u = Ĵ_a⁺ K_a e_a + (I - Ĵ_a⁺Ĵ_a) k_r
    (14) u = Ĵ_a⁺ K_a e_a + N_a {Ĵ_x N_a}⁺ {K_x e_x - Ĵ_x Ĵ_a⁺ K_a e_a},  N_a = I - Ĵ_a⁺Ĵ_a

Baseline (not the paper's, never the default): ``oracle_ibvs``, calibrated IBVS on the same
points, u = J_x⁺ K_x e_x with the TRUE J_x. The core never computes J_x: the caller hands it
in (the experiment layer takes it from the simulation's ground truth), so this law lives
outside the uncalibrated servo's promise and is labelled so wherever it is reported.

Every ⁺ is :func:`~avs_cli.core.linalg.pinv_truncated` with ``rcond`` (for {Ĵ_x N_a}⁺
relative to ‖Ĵ_x‖, so a product that is all round-off is treated as zero); the null-space inverse
{Ĵ_x N_a}⁺ of eq. (14) may be damped (``null_damping`` μ > 0): its singular values belong to
the directions the affine task leaves free (camera tilts), which barely move the points, so
an undamped inverse of them is huge.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from avs_cli.core.linalg import frobenius, identity, pinv_damped, pinv_truncated

ControlLaw = Literal["eq5", "eq13", "eq14", "oracle_ibvs"]
LimitMode = Literal["scale", "clip"]


@dataclass(frozen=True, eq=False)
class ControllerConfig:
    """Gains and regularisation. ``K_a`` (4, 4), ``K_x`` (m, m), ``k_r`` (n,) or None (zero).
    ``rcond``: relative singular-value cut-off of every pseudo-inverse. ``null_damping``: μ of
    the damped {Ĵ_x N_a}⁺ in eq. (14) (0 = plain truncated pseudo-inverse).
    ``rate_limit``: largest |u_j| per tick [joint unit per tick] (0 = no limit); ``limit_mode``
    ``scale`` shrinks the whole vector (keeps its direction), ``clip`` clips each joint."""

    law: ControlLaw = "eq14"
    K_a: np.ndarray = field(default_factory=lambda: np.diag([0.03, 0.03, 0.8, 1.5]))
    K_x: np.ndarray | None = None
    k_r: np.ndarray | None = None
    rcond: float = 1e-6
    null_damping: float = 0.0
    rate_limit: float = 0.0
    limit_mode: LimitMode = "scale"
    #: a deterministic probing signal added to u while ``step < excitation_until_step``
    #: (:func:`excitation`); amplitude [joint unit per tick], 0 = off (the paper: none)
    excitation_amplitude: float = 0.0
    excitation_until_step: int = 0


def control_eq5(
    J_x_hat: np.ndarray,
    x: np.ndarray,
    x_d: np.ndarray,
    x_d_next: np.ndarray,
    K_x: np.ndarray,
    k_r: np.ndarray,
    rcond: float,
) -> np.ndarray:
    """Eq. (5): feed-forward + redundancy + feedback on the point coordinates (m,)."""
    J_pinv = pinv_truncated(J_x_hat, rcond)
    n = J_x_hat.shape[1]
    N = identity(n) - J_pinv @ J_x_hat
    return J_pinv @ (x_d_next - x_d) + N @ k_r + J_pinv @ (K_x @ (x_d_next - x))


def control_eq13(
    J_a_hat: np.ndarray, e_a: np.ndarray, K_a: np.ndarray, k_r: np.ndarray, rcond: float
) -> np.ndarray:
    """Eq. (13): affine features only, with the redundancy term N_a k_r."""
    J_a_pinv = pinv_truncated(J_a_hat, rcond)
    N_a = identity(J_a_hat.shape[1]) - J_a_pinv @ J_a_hat
    return J_a_pinv @ (K_a @ e_a) + N_a @ k_r


def control_eq14(
    J_a_hat: np.ndarray,
    J_x_hat: np.ndarray,
    e_a: np.ndarray,
    e_x: np.ndarray,
    K_a: np.ndarray,
    K_x: np.ndarray,
    rcond: float,
    null_damping: float,
) -> np.ndarray:
    """Eq. (14): the affine task first, the point task in its null space."""
    u_a, u_null = eq14_terms(J_a_hat, J_x_hat, e_a, e_x, K_a, K_x, rcond, null_damping)
    return u_a + u_null


def eq14_terms(
    J_a_hat: np.ndarray,
    J_x_hat: np.ndarray,
    e_a: np.ndarray,
    e_x: np.ndarray,
    K_a: np.ndarray,
    K_x: np.ndarray,
    rcond: float,
    null_damping: float,
) -> tuple[np.ndarray, np.ndarray]:
    """The two terms of eq. (14): u_a = Ĵ_a⁺ K_a e_a and the point term
    u_null = N_a {Ĵ_x N_a}⁺ {K_x e_x - Ĵ_x u_a}; u = u_a + u_null."""
    J_a_pinv = pinv_truncated(J_a_hat, rcond)
    N_a = identity(J_a_hat.shape[1]) - J_a_pinv @ J_a_hat
    u_a = J_a_pinv @ (K_a @ e_a)
    M = J_x_hat @ N_a
    J_x_norm = frobenius(J_x_hat)  # Frobenius: a cheap upper bound of ‖Ĵ_x‖₂
    M_inv = pinv_damped(M, null_damping, rcond, scale=J_x_norm)
    return u_a, N_a @ (M_inv @ (K_x @ e_x - J_x_hat @ u_a))


def control_oracle_ibvs(J_x_true: np.ndarray, e_x: np.ndarray, K_x: np.ndarray, rcond: float) -> np.ndarray:
    """The oracle baseline: calibrated IBVS on the points, u = J_x⁺ K_x e_x with the TRUE J_x
    (m, n) handed in by the caller (ground truth; see the module docstring). No estimate."""
    return pinv_truncated(np.asarray(J_x_true, float), rcond) @ (K_x @ e_x)


def null_share(u: np.ndarray, u_null: np.ndarray) -> float:
    """‖u_null‖ / ‖u‖: the point term's share of the command (0 for u = 0)."""
    norm = frobenius(u)
    return frobenius(u_null) / norm if norm > 0.0 else 0.0


#: per-joint frequencies of the probing signal [cycles per tick]: distinct, incommensurate
EXCITATION_FREQS = (0.0371, 0.0531, 0.0677, 0.0823, 0.0967, 0.1117, 0.1259)


def excitation(step: int, n: int, amplitude: float) -> np.ndarray:
    """The probing signal (n,) at tick ``step``: amplitude · sin(2π f_j k) with a distinct
    frequency per joint (:data:`EXCITATION_FREQS`), so the commands span every joint
    direction within a few dozen ticks and eq. (4) sees a persistently exciting input.
    Deterministic: the same k gives the same signal."""
    f = np.asarray(EXCITATION_FREQS[:n], float)
    return amplitude * np.sin(2.0 * np.pi * f * step)


def joint_limit_gradient(q: np.ndarray, lower: np.ndarray, upper: np.ndarray, gain: float) -> np.ndarray:
    """k_r for the redundancy term: the step down the joint-limit cost
    H(q) = ½ Σ_j q̃_j², q̃_j = (q_j - mid_j) / (half_span_j), taken in the normalised
    coordinates q̃: k_r_j = -gain q̃_j, so ``gain`` is the step at a limit [joint unit per
    tick] and 0 at the middle of the range. ``q``, ``lower``, ``upper`` (n,) in the joint unit.
    It acts only in the null space of the task(s).

    The joint angles are the robot's own encoders (proprioception), not ground truth about the
    view; the caller hands them in."""
    q, lower, upper = (np.asarray(v, float) for v in (q, lower, upper))
    return -gain * (q - 0.5 * (lower + upper)) / (0.5 * (upper - lower))


def limit_command(u: np.ndarray, rate_limit: float, mode: LimitMode) -> tuple[np.ndarray, bool]:
    """Apply the per-tick command limit; returns (u_applied, clipped)."""
    if rate_limit <= 0.0:
        return u.copy(), False
    peak = float(np.abs(u).max()) if u.size else 0.0
    if peak <= rate_limit:
        return u.copy(), False
    if mode == "scale":
        return u * (rate_limit / peak), True
    return np.clip(u, -rate_limit, rate_limit), True
