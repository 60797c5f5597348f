"""From the validated scenario to the simulated plant: the world's configuration and its fault
layer (times in seconds, units converted here). The servo's side is :mod:`~avs_cli.experiment.build`."""

from __future__ import annotations

from avs_cli.experiment.build import joint_unit_in_rad
from avs_cli.experiment.scenario import PA10_JOINT_NAMES, Scenario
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
