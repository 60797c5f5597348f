"""Control laws: eq. (5) points only, eq. (13) affine only, eq. (14) affine first, points in
its null space. Then the command limit.

Shapes: n joints, m = 2P point coordinates. Ĵ_a (4, n), Ĵ_x (m, n), K_a (4, 4), K_x (m, m),
e_a = x_ad - x_a (4,), e_x = x_d - x (m,), k_r (n,). Commands u (n,) are joint increments per
tick in the scenario's joint unit.

    (5)  u = Ĵ⁺(x_d(k+1) - x_d(k)) + (I - Ĵ⁺Ĵ) k_r + Ĵ⁺ K (x_d(k+1) - x(k))
    (13) u = Ĵ_a⁺ K_a e_a + (I - Ĵ_a⁺Ĵ_a) k_r
    (14) u = Ĵ_a⁺ K_a e_a + N_a {Ĵ_x N_a}⁺ {K_x e_x - Ĵ_x Ĵ_a⁺ K_a e_a},  N_a = I - Ĵ_a⁺Ĵ_a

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

from avs_cli.core.linalg import pinv_damped, pinv_truncated

ControlLaw = Literal["eq5", "eq13", "eq14"]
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
    N = np.eye(n) - J_pinv @ J_x_hat
    return J_pinv @ (x_d_next - x_d) + N @ k_r + J_pinv @ (K_x @ (x_d_next - x))


def control_eq13(
    J_a_hat: np.ndarray, e_a: np.ndarray, K_a: np.ndarray, k_r: np.ndarray, rcond: float
) -> np.ndarray:
    """Eq. (13): affine features only, with the redundancy term N_a k_r."""
    J_a_pinv = pinv_truncated(J_a_hat, rcond)
    N_a = np.eye(J_a_hat.shape[1]) - J_a_pinv @ J_a_hat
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
    J_a_pinv = pinv_truncated(J_a_hat, rcond)
    N_a = np.eye(J_a_hat.shape[1]) - J_a_pinv @ J_a_hat
    u_a = J_a_pinv @ (K_a @ e_a)
    M = J_x_hat @ N_a
    J_x_norm = float(np.linalg.norm(J_x_hat))  # Frobenius: a cheap upper bound of ‖Ĵ_x‖₂
    M_inv = pinv_damped(M, null_damping, rcond, scale=J_x_norm)
    return u_a + N_a @ (M_inv @ (K_x @ e_x - J_x_hat @ u_a))


def limit_command(u: np.ndarray, rate_limit: float, mode: LimitMode) -> tuple[np.ndarray, bool]:
    """Apply the per-tick command limit; returns (u_applied, clipped)."""
    if rate_limit <= 0.0:
        return u.copy(), False
    peak = float(np.max(np.abs(u))) if u.size else 0.0
    if peak <= rate_limit:
        return u.copy(), False
    if mode == "scale":
        return u * (rate_limit / peak), True
    return np.clip(u, -rate_limit, rate_limit), True
