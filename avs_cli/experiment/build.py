"""From the validated scenario to the typed configurations of each layer (units converted here)."""

from __future__ import annotations

import numpy as np

from avs_cli.core.controller import ControllerConfig
from avs_cli.core.estimator import EstimatorConfig
from avs_cli.core.features import FeatureConfig
from avs_cli.core.step import ServoParams
from avs_cli.core.tracker import TrackerConfig
from avs_cli.experiment.scenario import (
    ControllerModel,
    EstimatorModel,
    FeaturesModel,
    Scenario,
    TrackerModel,
    UnitsModel,
)
from avs_cli.sim.config import ArmConfig, CameraConfig, Motion, SimConfig, TargetConfig


def sim_config(s: Scenario) -> SimConfig:
    return SimConfig(
        period_s=s.period_s,
        arm=ArmConfig(
            start_deg=dict(s.arm.start_deg),
            locked_joint=s.arm.locked_joint,
            physics_dt_s=s.period_s / s.arm.physics_substeps,
            gravity=s.arm.gravity,
            position_gain=s.arm.position_gain,
            velocity_scale=s.arm.velocity_scale,
        ),
        camera=CameraConfig(
            width_px=s.camera.width_px,
            height_px=s.camera.height_px,
            fov_deg=s.camera.fov_deg,
            offset_m=s.camera.offset_m,
            renderer=s.camera.renderer,
        ),
        target=TargetConfig(
            distance_m=s.target.distance_m,
            size_m=s.target.size_m,
            marker_spacing_m=s.target.marker_spacing_m,
            marker_radius_m=s.target.marker_radius_m,
            motions=tuple(
                Motion(
                    kind=m.kind,
                    axis=m.axis_vector(),
                    amount=m.amount,
                    start_s=m.start_s,
                    end_s=m.end_s,
                    profile=m.profile,
                )
                for m in s.target.motions
            ),
        ),
    )


def _rho(value: float | list[float]) -> float | tuple[float, ...]:
    return float(value) if isinstance(value, (int, float)) else tuple(float(v) for v in value)


def servo_params(s: Scenario) -> ServoParams:
    return servo_params_from(
        s.controller, s.estimator, s.tracker, s.features, s.units, s.K_a_matrix(), s.K_x_matrix()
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
    return ServoParams(
        J_a0=np.asarray(c.J_a0, float),
        J_x0=np.asarray(c.J_x0, float),
        controller=ControllerConfig(
            law=c.law,
            K_a=K_a,
            K_x=K_x,
            k_r=None if c.k_r is None else np.asarray(c.k_r, float),
            rcond=c.rcond,
            null_damping=c.null_damping,
            rate_limit=c.rate_limit,
            limit_mode=c.limit_mode,
        ),
        estimator_a=EstimatorConfig(kind=e.kind, rho=_rho(e.rho_a), W0=e.W0, min_command_norm=e.min_command_norm),
        estimator_x=EstimatorConfig(kind=e.kind, rho=_rho(e.rho_x), W0=e.W0, min_command_norm=e.min_command_norm),
        features=FeatureConfig(origin=f.origin, angle_unit=units.angle),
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
