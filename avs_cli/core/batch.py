"""The per-gain-set half of the servo step for K parameter sets at once, as stacked arrays.

An offline re-run of K gain sets over one log (``reprocess_many``, ``avs compare --offline``)
tracks once; the tracked points, and so x(k), x_a(k) of eqs. (9)-(12) and the estimator's
skip decision, are the same for every set that shares the tracker and feature parameters.
What differs per set is Ĵ (eq. (4), fed the same recorded Δx and u) and the command (eq. (5),
(13) or (14) and the limit). This module does those for all K sets with one numpy call per
operation: ``np.linalg.svd`` and ``matmul`` on stacks instead of K Python-level calls. Sets that
differ only in their gains share their estimate, so for them the SVD of a stack of equal
matrices is taken once (``_svd_stack``), and eq. (4) and eq. (14)'s Ĵ_a⁺, N_a and {Ĵ_x N_a}⁺
once, broadcast (each set's slice the same operations on the same numbers as its own).

Shapes (K sets, n joints, r rows of the Jacobian being estimated: 4 for Ĵ_a, m = 2P for Ĵ_x):
Ĵ (K, r, n), W (K, r, n, n), ρ (K, r), gains K_a (K, 4, 4), K_x (K, m, m), k_r (K, n),
per-set scalars (rcond, μ, rate limit) (K,). Shared inputs Δx (r,), u (n,), e_a (4,), e_x (m,).

Each function is the stacked form of its single-set counterpart in
:mod:`~avs_cli.core.estimator`, :mod:`~avs_cli.core.linalg` and :mod:`~avs_cli.core.controller`,
with the same operations in the same order; the results agree with K single calls to within
round-off of the stacked BLAS/LAPACK calls (a test checks 1e-12 over a whole re-run).
Pure numpy; no simulation, log or truth.
"""

from __future__ import annotations

import numpy as np

_TINY = np.finfo(float).tiny


def estimator_update_batch(
    J_hat: np.ndarray,
    W: np.ndarray,
    dx: np.ndarray,
    u: np.ndarray,
    rho: np.ndarray,
    rls: bool,
    active: np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (4) for K estimates at once, every row with its own ρ_i and W_i:

        ĵ_i ← ĵ_i + {Δx - Ĵ u}_i / (ρ_i + uᵀ W_i u) · W_i u,

    and, for ``rls``, W_i ← (W_i - W_i u uᵀ W_i / (ρ_i + uᵀ W_i u)) / ρ_i.

    ``J_hat`` (K, r, n), ``W`` (K, r, n, n), ``dx`` (r,) or (K, r), ``u`` (n,) the applied
    command, ``rho`` (K, r); ``active`` (K,) bool: sets whose update is skipped where False
    (``min_command_norm``) keep Ĵ and W. Returns the new (Ĵ, W); the inputs are not changed.
    """
    u = np.asarray(u, float)
    count = len(J_hat)
    if (np.ndim(dx) == 1 and _all_same(J_hat) and _all_same(W) and _all_same(rho)
            and (active is None or bool(active.all()) or not active.any())):
        # sets that share their estimator (gain-only sets, see _svd_stack) keep one Ĵ and W,
        # broadcast: one set's update is each one's, the same operations on the same numbers
        J_one, W_one = estimator_update_batch(J_hat[:1], W[:1], dx, u, rho[:1], rls,
                                              None if active is None else active[:1])
        return repeated(J_one, count), repeated(W_one, count)
    error = dx - J_hat @ u  # (K, r)
    Wu = W @ u  # (K, r, n)
    denom = rho + Wu @ u  # (K, r)
    J_new = J_hat + (error / denom)[..., None] * Wu
    W_new = W
    if rls:
        outer = Wu[..., :, None] * Wu[..., None, :]
        W_new = (W - outer / denom[..., None, None]) / rho[..., None, None]
    if active is not None and not np.all(active):
        J_new = np.where(active[:, None, None], J_new, J_hat)
        if rls:
            W_new = np.where(active[:, None, None, None], W_new, W)
    return J_new, W_new


def _svd_stack(M: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``np.linalg.svd(M, full_matrices=False)`` of the stack M (K, a, b), taken once and
    broadcast (read-only views) when all K matrices are the same, bit for bit.

    They are whenever the sets differ only in their gains: eq. (4) is fed the same recorded
    Δx and u in every set, so Ĵ_a, Ĵ_x, N_a and Ĵ_x N_a are the same, and only K_a e_a, K_x e_x
    differ. The stacked SVD runs the same LAPACK call on each matrix, so one call gives the
    same numbers as K; for K = 100 it was ~90 % of a re-run of many gain sets (15 Dec 2026)."""
    if len(M) > 1 and bool((M == M[:1]).all()):  # NaN ≠ NaN: a stack with a NaN takes K calls
        U, s, Vt = np.linalg.svd(M[:1], full_matrices=False)
        count = len(M)
        return repeated(U, count), repeated(s, count), repeated(Vt, count)
    U, s, Vt = np.linalg.svd(M, full_matrices=False)
    return U, s, Vt


def pinv_damped_batch(
    M: np.ndarray, mu: np.ndarray | float, rcond: np.ndarray | float, scale: np.ndarray | float = 0.0,
    singular_out: list[np.ndarray] | None = None,
) -> np.ndarray:
    """K pseudo-inverses (K, b, a) of M (K, a, b) through one stacked SVD.

    Per set: singular values below ``rcond * max(s_max, scale)`` count as zero; the others
    are inverted as 1/s (``mu`` = 0: :func:`~avs_cli.core.linalg.pinv_truncated`) or damped,
    s/(s² + μ²) (μ > 0: :func:`~avs_cli.core.linalg.pinv_damped`, (MᵀM + μ²I)⁻¹Mᵀ). A matrix
    that is all zero (s_max ≤ the smallest normal float) inverts to zeros. ``singular_out``:
    a list the singular values (K, q), largest first, are appended to (for a condition number).
    """
    U, s, Vt = _svd_stack(M)  # (K, a, q), (K, q), (K, q, b)
    if singular_out is not None:
        singular_out.append(s)
    mu, rcond, scale = (_per_set(v, len(s)) for v in (mu, rcond, scale))
    s0 = s[:, 0] if s.shape[1] else np.zeros(len(s))
    keep = s > (rcond * np.maximum(s0, scale))[:, None]
    with np.errstate(divide="ignore", invalid="ignore"):
        plain = 1.0 / s
        damped = s / (s**2 + (mu**2)[:, None])
    s_inv = np.where(keep, np.where((mu > 0.0)[:, None], damped, plain), 0.0)
    s_inv[s0 <= _TINY] = 0.0
    return (np.swapaxes(Vt, 1, 2) * s_inv[:, None, :]) @ np.swapaxes(U, 1, 2)


def control_eq14_batch(
    J_a: np.ndarray,
    J_x: np.ndarray,
    e_a: np.ndarray,
    e_x: np.ndarray,
    K_a: np.ndarray,
    K_x: np.ndarray,
    rcond: np.ndarray,
    mu: np.ndarray,
    terms: bool = False,
    singular_out: list[np.ndarray] | None = None,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Eq. (14) for K sets: u = Ĵ_a⁺ K_a e_a + N_a {Ĵ_x N_a}⁺ {K_x e_x - Ĵ_x Ĵ_a⁺ K_a e_a},
    N_a = I - Ĵ_a⁺ Ĵ_a; {Ĵ_x N_a}⁺ truncated relative to ‖Ĵ_x‖_F and damped by μ.

    ``J_a`` (K, 4, n), ``J_x`` (K, m, n), ``e_a`` = x_ad - x_a (4,), ``e_x`` = x_d - x (m,),
    ``K_a`` (K, 4, 4), ``K_x`` (K, m, m), ``rcond``, ``mu`` (K,). Returns u (K, n), with
    ``terms`` (u, u_null): u_null (K, n) the point term N_a {Ĵ_x N_a}⁺ {...}. ``singular_out``
    gets Ĵ_a's singular values (:func:`pinv_damped_batch`).
    """
    n = J_a.shape[2]
    count = len(J_a)
    rcond, mu = _per_set(rcond, count), _per_set(mu, count)
    if _all_same(J_a) and _all_same(J_x) and _all_same(rcond) and _all_same(mu):
        # sets that differ only in their gains (see _svd_stack): Ĵ_a⁺, N_a and {Ĵ_x N_a}⁺ once,
        # broadcast; each set's slice is the same computation on the same matrices as before
        J_a, J_x, rcond, mu = J_a[:1], J_x[:1], rcond[:1], mu[:1]
    shared: list[np.ndarray] = []
    J_a_pinv = pinv_damped_batch(J_a, 0.0, rcond, singular_out=shared)  # (K or 1, n, 4)
    if singular_out is not None:
        singular_out.append(repeated(shared[0], count))
    N_a = np.eye(n) - J_a_pinv @ J_a  # (K or 1, n, n)
    u_a = (J_a_pinv @ (K_a @ e_a)[..., None])[..., 0]  # (K, n)
    M = J_x @ N_a  # (K or 1, m, n)
    J_x_norm = np.sqrt(np.einsum("kij,kij->k", J_x, J_x))  # Frobenius, as in control_eq14
    M_inv = pinv_damped_batch(M, mu, rcond, scale=J_x_norm)  # (K or 1, n, m)
    inner = (K_x @ e_x) - (J_x @ u_a[..., None])[..., 0]  # (K, m)
    u_null = (N_a @ (M_inv @ inner[..., None]))[..., 0]
    return (u_a + u_null, u_null) if terms else u_a + u_null


def repeated(first: np.ndarray, count: int) -> np.ndarray:
    """``first`` (1, ...), one set's array, as a read-only (count, ...) stack of it: every
    set's slice is the same numbers, held once in memory."""
    return np.broadcast_to(first, (count, *first.shape[1:]))


def _per_set(value: np.ndarray | float, count: int) -> np.ndarray:
    """A per-set parameter (a number or (count,) values) as (count,) floats: the array itself
    when it is one already, else broadcast."""
    arr = np.asarray(value, float)
    return arr if arr.shape == (count,) else np.broadcast_to(arr, (count,))


def _all_finite(stack: np.ndarray) -> np.ndarray:
    """(K,) whether each matrix of ``stack`` (K, r, n) is finite; once for a broadcast stack."""
    if len(stack) and stack.strides[0] == 0:
        return np.full(len(stack), bool(np.isfinite(stack[0]).all()))
    return np.isfinite(stack).all(axis=(1, 2))


def _all_same(stack: np.ndarray) -> bool:
    """All K > 1 entries of ``stack`` (K, ...) the same: at once for a broadcast stack (one
    entry in memory), else compared (==, so a NaN anywhere says no)."""
    return len(stack) > 1 and (stack.strides[0] == 0 or bool((stack == stack[:1]).all()))


def redundancy_term_batch(J: np.ndarray, k_r: np.ndarray, rcond: np.ndarray) -> np.ndarray:
    """The redundancy term (I - Ĵ⁺Ĵ) k_r of eqs. (5) and (13) for K sets, as
    k_r - Ĵ⁺(Ĵ k_r) (zero where k_r is zero). ``J`` (K, r, n), ``k_r`` (K, n), ``rcond``
    (K,). Returns (K, n)."""
    any_k_r = np.any(k_r != 0.0, axis=1)
    if not np.any(any_k_r):
        return np.zeros_like(k_r)
    J_pinv = pinv_damped_batch(J, 0.0, rcond)
    term = k_r - (J_pinv @ (J @ k_r[..., None]))[..., 0]
    return np.where(any_k_r[:, None], term, 0.0)


def control_eq13_batch(
    J_a: np.ndarray, e_a: np.ndarray, K_a: np.ndarray, k_r: np.ndarray, rcond: np.ndarray,
    singular_out: list[np.ndarray] | None = None,
) -> np.ndarray:
    """Eq. (13) for K sets: u = Ĵ_a⁺ K_a e_a + (I - Ĵ_a⁺ Ĵ_a) k_r. ``J_a`` (K, 4, n),
    ``e_a`` (4,), ``K_a`` (K, 4, 4), ``k_r`` (K, n), ``rcond`` (K,). Returns u (K, n)."""
    n = J_a.shape[2]
    J_a_pinv = pinv_damped_batch(J_a, 0.0, rcond, singular_out=singular_out)
    N_a = np.eye(n) - J_a_pinv @ J_a
    return (J_a_pinv @ (K_a @ e_a)[..., None])[..., 0] + (N_a @ k_r[..., None])[..., 0]


def control_eq5_batch(
    J_x: np.ndarray, x: np.ndarray, x_d: np.ndarray, K_x: np.ndarray, k_r: np.ndarray, rcond: np.ndarray
) -> np.ndarray:
    """Eq. (5) for K sets with a fixed x_d (x_d(k+1) = x_d(k), the view kept unchanged):
    u = Ĵ⁺·0 + (I - Ĵ⁺Ĵ) k_r + Ĵ⁺ K (x_d - x). ``J_x`` (K, m, n), ``x``, ``x_d`` (m,),
    ``K_x`` (K, m, m), ``k_r`` (K, n), ``rcond`` (K,). Returns u (K, n)."""
    n = J_x.shape[2]
    J_pinv = pinv_damped_batch(J_x, 0.0, rcond)  # (K, n, m)
    N = np.eye(n) - J_pinv @ J_x
    feed_forward = (J_pinv @ (x_d - x_d))  # (K, n): zero, kept for the form of eq. (5)
    return feed_forward + (N @ k_r[..., None])[..., 0] + (J_pinv @ (K_x @ (x_d - x))[..., None])[..., 0]


def limit_command_batch(
    u: np.ndarray, rate_limit: np.ndarray, clip: np.ndarray, with_mask: bool = False
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """The per-tick command limit for K commands u (K, n): where max_j |u_j| exceeds the set's
    ``rate_limit`` (K,) (0 = no limit), ``clip`` (K,) False scales the whole vector by
    rate_limit / max_j |u_j| (keeps its direction), True clips each joint to ±rate_limit.
    Returns u_applied (K, n), with ``with_mask`` also which sets were limited (K,)."""
    peak = np.max(np.abs(u), axis=1) if u.shape[1] else np.zeros(len(u))
    limited = (rate_limit > 0.0) & ~(peak <= rate_limit)
    if not np.any(limited):
        return (u.copy(), limited) if with_mask else u.copy()
    with np.errstate(divide="ignore", invalid="ignore"):
        scaled = u * (rate_limit / peak)[:, None]
    clipped = np.clip(u, -rate_limit[:, None], rate_limit[:, None])
    applied = np.where(limited[:, None], np.where(clip[:, None], clipped, scaled), u)
    return (applied, limited) if with_mask else applied


def monitor_stops_batch(
    u: np.ndarray, J_a: np.ndarray, J_x: np.ndarray, clipped_ticks: np.ndarray, clipped_streak_ticks: int,
    max_condition: float, J_a_singular: np.ndarray | None = None, max_command: float = 0.0,
) -> np.ndarray:
    """The divergence monitor's checks on K commands and estimates (K,) of reason words, ""
    where none holds, the first that holds otherwise: ``non_finite`` (u, Ĵ_a or Ĵ_x holds NaN
    or ±inf), ``clipped_streak`` (the limit cut u at ``clipped_streak_ticks`` ticks in a row,
    0 = off), ``command_limit`` (some |u_j| > ``max_command``, 0 = off), ``ill_conditioned``
    (cond Ĵ_a > ``max_condition``, 0 = off). ``u`` (K, n),
    ``J_a`` (K, 4, n), ``J_x`` (K, m, n), ``clipped_ticks`` (K,) the streak including this tick;
    ``J_a_singular`` (K, 4): Ĵ_a's singular values if known (the control law's SVD), so the
    condition number s_max / s_min needs no second SVD."""
    finite = np.isfinite(u).all(axis=1) & _all_finite(J_a) & _all_finite(J_x)
    reasons = np.full(len(u), "", dtype=object)
    if clipped_streak_ticks > 0:
        reasons[clipped_ticks >= clipped_streak_ticks] = "clipped_streak"
    if max_command > 0.0:
        with np.errstate(invalid="ignore"):
            too_large = np.abs(u).max(axis=1, initial=0.0) > max_command
        reasons[too_large & (reasons == "")] = "command_limit"
    if max_condition > 0.0:
        ill = np.zeros(len(u), bool)
        ok = finite & (reasons == "")
        if np.any(ok):
            if J_a_singular is not None:
                s = J_a_singular[ok]
                with np.errstate(divide="ignore", invalid="ignore"):
                    cond = s[:, 0] / s[:, -1]
                cond = np.where(np.isnan(cond) & ~np.isnan(s).any(axis=1), np.inf, cond)  # as np.linalg.cond
            else:
                cond = np.linalg.cond(J_a[ok])
            ill[ok] = cond > max_condition
        reasons[ill] = "ill_conditioned"
    reasons[~finite] = "non_finite"
    return reasons
