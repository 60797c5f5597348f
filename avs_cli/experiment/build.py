"""From the validated scenario to the typed configurations of each layer (units converted here)."""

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
    PA10_JOINT_NAMES,
    ControllerModel,
    EstimatorModel,
    FeaturesModel,
    Scenario,
    TrackerModel,
    UnitsModel,
    seven_joint_columns,
)
from avs_cli.sim import faults as sim_faults
from avs_cli.sim.config import ArmConfig, CameraConfig, Motion, SimConfig, TargetConfig
from avs_cli.sim.faults import FaultInjector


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


def fault_injector(s: Scenario) -> FaultInjector | None:
    """The scenario's fault layer (None without faults: the loop then draws and does exactly
    what it did before faults existed). Times in seconds, actuator offsets in rad per tick."""
    if not s.faults:
        return None
    rad = joint_unit_in_rad(s.units.joint)
    controlled = [n for n in PA10_JOINT_NAMES if n != s.arm.locked_joint]
    plate_grey = int(round(TargetConfig().plate_grey * 255))
    out: list[sim_faults.Fault] = []
    for f in s.faults:
        start, end = f.window(s.duration_s)
        w = sim_faults.Window(start, end)
        if f.kind == "occlusion":
            region = None if f.region_px is None else tuple(int(v) for v in f.region_px)
            out.append(sim_faults.Occlusion(w, tuple(f.markers or ()), region,
                                            plate_grey if f.grey is None else f.grey, f.cover_scale))
        elif f.kind == "noise":
            out.append(sim_faults.Noise(w, f.model, f.std, f.rate))
        elif f.kind == "lighting":
            out.append(sim_faults.Lighting(w, f.gain, f.offset, f.ramp_s))
        elif f.kind == "blur":
            out.append(sim_faults.Blur(w, f.length_px, f.angle_deg))
        elif f.kind == "drop_frames":
            out.append(sim_faults.DropFrames(w, f.rate, f.mode))
        elif f.kind == "latency":
            out.append(sim_faults.Latency(w, f.frames))
        elif f.kind == "camera_bump":
            out.append(sim_faults.CameraBump(w, sim_faults.bump_transform(f.translation_m, f.rotation_deg)))
        else:
            out.append(sim_faults.Actuator(w, controlled.index(f.joint), f.stuck, f.gain, f.offset * rad))
    return sim_faults.FaultInjector(tuple(out), s.seed, s.period_s)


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
