"""Ground truth for the log: the true Jacobians Ĵ should approach, by finite differences.

This lives in the experiment layer because it needs both the simulation (true projection) and
the feature definition; the servo pipeline never sees its output.
"""

from __future__ import annotations

import numpy as np

from avs_cli.core.features import AffineModel, FeatureConfig, fit_affine
from avs_cli.logio.records import TruthStep
from avs_cli.sim.world import World

#: finite-difference step [rad]: the projection is smooth and evaluated in float64, so a
#: forward difference this small has truncation error far below a pixel's millionth.
FD_STEP_RAD = 1e-6


def truth_step(
    world: World,
    step: int,
    affine: AffineModel,
    features: FeatureConfig,
    rad_per_unit: float,
) -> TruthStep:
    """True points (P, 2) [px] and Jacobians J_x (m, n), J_a (4, n) per servo joint unit at
    the current joint angles and target pose (forward differences of the true projection);
    the affine features are those of the servo's own desired points (``affine``)."""
    q = world.controlled_positions_rad()
    p0 = world.project_markers(q)
    a0 = fit_affine(p0, affine, features).x_a
    n = q.size
    J_x = np.empty((p0.size, n))
    J_a = np.empty((4, n))
    for j in range(n):
        dq = q.copy()
        dq[j] += FD_STEP_RAD
        p = world.project_markers(dq)
        J_x[:, j] = (p - p0).reshape(-1) / FD_STEP_RAD
        J_a[:, j] = (fit_affine(p, affine, features).x_a - a0) / FD_STEP_RAD
    return TruthStep(step=step, points_true=p0, J_a_true=J_a * rad_per_unit, J_x_true=J_x * rad_per_unit)
