"""From the validated scenario to the servo's typed configurations (units converted here).

The simulated plant's side (the world and its faults) is :mod:`~avs_cli.experiment.plant`: this
module imports nothing of the simulation, so the offline re-run, which needs only the servo's
parameters, never loads it."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from avs_cli.core.controller import ControllerConfig
from avs_cli.core.estimator import EstimatorConfig
from avs_cli.core.features import FeatureConfig
from avs_cli.core.monitor import MonitorConfig
from avs_cli.core.recovery import RecoveryConfig
from avs_cli.core.step import ServoParams
from avs_cli.core.tracker import TrackerConfig
from avs_cli.experiment.scenario import (
    ControllerModel,
    EstimatorModel,
    FeaturesModel,
    Scenario,
    TrackerModel,
    UnitsModel,
    seven_joint_columns,
)


def _rho(value: float | list[float]) -> float | tuple[float, ...]:
    return float(value) if isinstance(value, (int, float)) else tuple(float(v) for v in value)


def servo_params(s: Scenario) -> ServoParams:
    params = servo_params_from(
        s.controller, s.estimator, s.tracker, s.features, s.units, s.K_a_matrix(), s.K_x_matrix()
    )
    params = replace(params, recovery=recovery_config(s), monitor=monitor_config(s))
    if s.arm.locked_joint == "none" and params.J_x0.shape[1] == s.n_joints - 1:
        params = replace(params, J_a0=seven_joint_columns(params.J_a0), J_x0=seven_joint_columns(params.J_x0))
    ex = s.controller.excitation
    if ex is not None:
        amplitude = ex.amplitude_deg * (np.pi / 180.0) / joint_unit_in_rad(s.units.joint)
        params = replace(params, controller=replace(
            params.controller, excitation_amplitude=float(amplitude),
            excitation_until_step=int(round(ex.until_s / s.period_s))))
    return params


def recovery_config(s: Scenario) -> RecoveryConfig:
    r = s.recovery
    return RecoveryConfig(
        consistency_px=r.consistency_px,
        reacquire_search_px=r.reacquire_search_px,
        masked_features=r.masked_features,
    )


def monitor_config(s: Scenario) -> MonitorConfig:
    m = s.recovery.monitor
    return MonitorConfig(
        enabled=m.enabled,
        no_points_ticks=m.no_points_ticks,
        error_growth=m.error_growth,
        error_window_ticks=m.error_window_ticks,
        error_floor_px=m.error_floor_px,
        clipped_streak_ticks=m.clipped_streak_ticks,
        max_command=m.max_command_deg * (np.pi / 180.0) / joint_unit_in_rad(s.units.joint),
        max_condition=m.max_condition,
    )


def servo_params_from(
    c: ControllerModel,
    e: EstimatorModel,
    t: TrackerModel,
    f: FeaturesModel,
    units: UnitsModel,
    K_a: np.ndarray,
    K_x: np.ndarray,
    initial_points: np.ndarray | None = None,
    points_desired: np.ndarray | None = None,
) -> ServoParams:
    """ServoParams from the validated YAML sections (a scenario's or a foreign setup's);
    ``K_a`` (4, 4) and ``K_x`` (m, m) already expanded to matrices."""
    J_x0 = np.asarray(c.J_x0, float)
    from_J_x0 = isinstance(c.J_a0, str)  # "from_J_x0": formed at the desired view (step.initial_state)
    return ServoParams(
        J_a0=np.zeros((4, J_x0.shape[1])) if from_J_x0 else np.asarray(c.J_a0, float),
        J_x0=J_x0,
        J_a0_rule="from_J_x0" if from_J_x0 else "given",
        controller=ControllerConfig(
            law=c.law,
            K_a=K_a,
            K_x=K_x,
            # joint_limit_avoidance: computed per tick by the driver from the encoders
            k_r=np.asarray(c.k_r, float) if isinstance(c.k_r, list) else None,
            rcond=c.rcond,
            null_damping=c.null_damping,
            rate_limit=c.rate_limit,
            limit_mode=c.limit_mode,
        ),
        estimator_a=EstimatorConfig(kind=e.kind, rho=_rho(e.rho_a), W0=e.W0, min_command_norm=e.min_command_norm),
        estimator_x=EstimatorConfig(kind=e.kind, rho=_rho(e.rho_x), W0=e.W0, min_command_norm=e.min_command_norm),
        features=FeatureConfig(origin=f.origin, angle_unit=units.angle,
                               lambda_scale=100.0 if units.lambda_ == "percent" else 1.0),
        tracker=TrackerConfig(
            template_px=t.template_px,
            search_px=t.search_px,
            lost_score=t.lost_score,
            subpixel=t.subpixel,
            n_markers=t.n_markers,
            dark_threshold=t.dark_threshold,
            min_marker_area_px=t.min_marker_area_px,
        ),
        joint_unit=units.joint,
        initial_points=initial_points,
        points_desired=points_desired,
    )


def joint_unit_in_rad(unit: str) -> float:
    """Radians per one servo joint unit."""
    return np.pi / 180.0 if unit == "deg" else 1.0
