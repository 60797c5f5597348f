"""Typed configuration of the simulated world (the experiment layer builds these from YAML).

Units are in the names: ``_m`` metres, ``_deg`` degrees, ``_s`` seconds, ``_px`` pixels.
The servo pipeline never sees any of this: it is the plant, not the controller's knowledge.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

#: PA-10 joint names, base to tip (Mitsubishi PA10-7C naming: shoulder S1-S3, elbow E1-E2,
#: wrist W1-W2).
PA10_JOINTS: tuple[str, ...] = ("S1", "S2", "S3", "E1", "E2", "W1", "W2")

MotionKind = Literal["translate", "rotate"]
MotionProfile = Literal["cosine", "triangle"]
#: ``pybullet``: pybullet's tiny software renderer; ``warp``: the projective warp of the
#: target's texture (``avs_cli.sim.warp_camera``), anti-aliased and ~20x faster.
Renderer = Literal["pybullet", "warp"]


@dataclass(frozen=True)
class ArmConfig:
    """The arm: start pose, which joint is locked, and physics stepping.

    ``start_deg`` maps joint name -> start angle [deg] (missing joints start at 0).
    ``locked_joint`` is held at its start angle by its motor; the other six are controlled.
    """

    start_deg: dict[str, float] = field(
        default_factory=lambda: {"S2": 20.0, "E1": 40.0, "W1": 30.0}
    )
    locked_joint: str = "S3"
    #: physics step [s]; ``SimConfig.period_s`` must be an integer multiple of it. The default
    #: is 33 ms / 8 (~242 Hz, close to pybullet's usual 240 Hz, which does not divide 33 ms).
    physics_dt_s: float = 0.033 / 8.0
    gravity: bool = True
    #: motor position gain handed to pybullet's POSITION_CONTROL (dimensionless, pybullet's).
    position_gain: float = 0.3
    #: fraction of the spec velocity limit the motors may use (1 = the PA-10 specification).
    velocity_scale: float = 1.0


@dataclass(frozen=True)
class CameraConfig:
    """Pinhole camera rigidly on the tip flange, looking along the last link (tool z)."""

    width_px: int = 512
    height_px: int = 512
    fov_deg: float = 40.0  # vertical field of view
    near_m: float = 0.05
    far_m: float = 10.0
    #: offset of the optical centre from the flange along tool z [m]
    offset_m: float = 0.08
    #: which model synthesises the image (the arm, motors and poses are pybullet's either way);
    #: the scenario layer's default is ``warp`` (README, Speed), this plain config's pybullet
    renderer: Renderer = "pybullet"


@dataclass(frozen=True)
class Motion:
    """One scripted target motion, there and back, between ``start_s`` and ``end_s``.

    ``axis`` is a direction in the *initial camera frame* (x right in the image, y down,
    z along the optical axis away from the camera). ``amount`` is metres for ``translate``
    and degrees for ``rotate`` (a rotation about ``axis`` through the target centre).
    ``profile`` shapes the excursion s(t) in [0, 1] over the interval: ``cosine`` is
    (1 - cos 2πτ)/2, ``triangle`` goes linearly out and back; τ = (t - start)/(end - start).
    """

    kind: MotionKind
    axis: tuple[float, float, float]
    amount: float
    start_s: float
    end_s: float
    profile: MotionProfile = "cosine"


@dataclass(frozen=True)
class TargetConfig:
    """A planar target facing the camera, with four dark disc markers at square corners."""

    distance_m: float = 2.0
    size_m: float = 0.5  # side of the square plate
    marker_spacing_m: float = 0.3  # side of the square the marker centres sit on
    marker_radius_m: float = 0.03
    motions: tuple[Motion, ...] = ()
    #: how far the marker discs sit in front of the plate's face, toward the camera [m]
    #: (so they render on top of it without depth fighting)
    marker_standoff_m: float = 0.002
    #: number of sides of the polygon that renders each disc (its centroid is the centre)
    marker_segments: int = 32
    plate_thickness_m: float = 0.01
    #: grey levels in [0, 1] of the plate and the markers (the background renders white)
    plate_grey: float = 0.85
    marker_grey: float = 0.0


@dataclass(frozen=True)
class SimConfig:
    period_s: float = 0.033
    arm: ArmConfig = field(default_factory=ArmConfig)
    camera: CameraConfig = field(default_factory=CameraConfig)
    target: TargetConfig = field(default_factory=TargetConfig)
