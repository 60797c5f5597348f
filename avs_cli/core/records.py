"""The servo step record: what one tick of the pipeline saw, estimated and commanded.

Shapes: P tracked points, m = 2P point coordinates, n controlled joints.
Units: image coordinates in pixels (column, row; origin at the top-left pixel centre),
joint increments per tick in ``joint_unit`` ('deg' or 'rad'), φ in ``angle_unit``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, eq=False)
class ServoStep:
    """One control tick k of the servo pipeline (eqs. (4), (9)-(12), (13)/(14) or (5))."""

    step: int
    #: (P, 2) tracked image points x(k) [px]
    points: np.ndarray
    #: (P, 2) desired image points x_d [px]
    points_desired: np.ndarray
    #: (4,) affine features x_a(k) = [d_x px, d_y px, λ, φ angle_unit] (eqs. (9)-(12))
    affine: np.ndarray
    #: (4,) desired affine features x_ad = [0, 0, 1, 0]
    affine_desired: np.ndarray
    #: False when the affine fit was degenerate (det A <= 0 or collinear points)
    affine_valid: bool
    #: (4, n) Ĵ_a(k) after the eq. (4) update at k
    J_a_hat: np.ndarray
    #: (m, n) Ĵ_x(k) after the eq. (4) update at k
    J_x_hat: np.ndarray
    #: (n,) u(k) from the control law [joint_unit per tick]
    command: np.ndarray
    #: (n,) u(k) after limits: what the robot is sent and the estimator uses at k+1
    command_applied: np.ndarray
    #: (P,) tracker score per template: mean absolute difference at the best match [grey levels]
    tracker_scores: np.ndarray
    #: (P,) True where the tracker lost the template at k
    tracker_lost: np.ndarray
    #: True when the estimator skipped the update at k (see EstimatorConfig)
    estimator_skipped: bool = False
    #: (P,) uint8 per template: 0 held, 1 lost by score, 2 lost by a jump, 3 re-acquired at k
    #: (``avs_cli.core.recovery.TRACK_*``); empty when not recorded
    tracker_status: np.ndarray = field(default_factory=lambda: np.zeros(0, np.uint8))
    #: points the affine fit used at k (P unless masked features dropped lost ones)
    points_used: int = 0
    #: why the estimator skipped at k: "", "lost", "reacquired", "degenerate" or "stopped"
    skip_reason: str = ""
    #: "" while running; once the monitor stopped the arm, its reason (every later tick too)
    safe_stop_reason: str = ""
    #: the parts of the fitted A that x_a leaves out (``features.affine_distortion``):
    #: shear s/λ and aspect r/λ of A = [[p, q], [-q, p]] + [[r, s], [s, -r]] [1]
    shear: float = 0.0
    aspect: float = 0.0
    #: ‖u_null‖ / ‖u‖: the share of the command that is the point (eq. (14)) or redundancy
    #: (eqs. (5), (13)) term [1]
    null_share: float = 0.0
