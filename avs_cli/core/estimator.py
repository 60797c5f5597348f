"""Online estimation of the image Jacobian, eq. (4).

The discrete plant model is x(k+1) = x(k) + J(k) u(k) (eq. (3)). Each row ĵ_iᵀ of Ĵ is
updated with its own ρ_i and W_i:

    ĵ_i(k+1) = ĵ_i(k) + {x(k+1) - x(k) - Ĵ(k) u(k)}_i / (ρ_i + uᵀ W_i u) · W_i u     (4)

Two kinds, both said by the paper:

- ``fixed``: W_i constant (the paper's experiment: W_i = I, ρ_i = 1), a Broyden-type update;
- ``rls``: W_i is a covariance, updated as recursive least squares with forgetting factor
  ρ_i in (0, 1]:  W_i ← (W_i - W_i u uᵀ W_i / (ρ_i + uᵀ W_i u)) / ρ_i.

Shapes: Ĵ (m, n), W (m, n, n), ρ (m,), u (n,), Δx (m,). Units: rows of Ĵ carry the units of
their feature per joint unit; the estimator itself is unit-agnostic.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

EstimatorKind = Literal["fixed", "rls"]


@dataclass(frozen=True)
class EstimatorConfig:
    """``kind`` as above; ``rho`` ρ_i, one value for all rows or one per row; ``W0`` the
    initial W_i as a multiple of I (one value for all rows or one per row);
    ``min_command_norm`` skips the update when ‖u‖ is at most this (0 = the paper: never
    skip)."""

    kind: EstimatorKind = "fixed"
    rho: float | tuple[float, ...] = 1.0
    W0: float | tuple[float, ...] = 1.0
    min_command_norm: float = 0.0


@dataclass(frozen=True, eq=False)
class EstimatorState:
    """Ĵ (m, n) and the per-row weighting matrices W (m, n, n)."""

    J_hat: np.ndarray
    W: np.ndarray


def _per_row(value: float | tuple[float, ...], m: int) -> np.ndarray:
    arr = np.broadcast_to(np.asarray(value, float), (m,))
    return np.array(arr)


def initial_estimator(J0: np.ndarray, config: EstimatorConfig) -> EstimatorState:
    """State with Ĵ(0) = J0 (m, n) and W_i(0) = W0_i · I."""
    J0 = np.array(J0, float)
    m, n = J0.shape
    W = _per_row(config.W0, m)[:, None, None] * np.eye(n)[None]
    return EstimatorState(J_hat=J0, W=W)


def update(
    state: EstimatorState, dx: np.ndarray, u: np.ndarray, config: EstimatorConfig
) -> EstimatorState:
    """One step of eq. (4) for all rows: Δx = x(k+1) - x(k) (m,), u = u(k) applied (n,).

    After a ``fixed`` update with W = I the secant condition holds up to ρ:
    ĵ_i(k+1)·u = ĵ_i(k)·u + e_i uᵀu / (ρ_i + uᵀu), with e_i the prediction error.
    """
    u = np.asarray(u, float)
    if config.min_command_norm > 0.0 and math.sqrt(u @ u) <= config.min_command_norm:
        return state
    # ρ: one value for all rows broadcasts as a scalar; a tuple is one value per row
    rho = config.rho if isinstance(config.rho, float) else np.asarray(config.rho, float)
    error = np.asarray(dx, float) - state.J_hat @ u  # (m,)
    Wu = state.W @ u  # (m, n)
    denom = rho + Wu @ u  # (m,)
    J_hat = state.J_hat + (error / denom)[:, None] * Wu
    if config.kind == "fixed":
        return EstimatorState(J_hat=J_hat, W=state.W)
    outer = Wu[:, :, None] * Wu[:, None, :]
    W = (state.W - outer / denom[:, None, None]) / np.reshape(rho, (-1, 1, 1))
    return EstimatorState(J_hat=J_hat, W=W)
