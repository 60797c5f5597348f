"""The record of one control tick as every log sink writes it and every reader returns it.

All times are simulated: ``stamp_ns`` = the scenario's start epoch + k * period, never the
wall clock. Poses are 4x4 homogeneous matrices, ``w_T_c`` the camera pose in the world frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from avs_cli.core.records import ServoStep


@dataclass(frozen=True, eq=False)
class JointState:
    """All arm joints (the locked one included): positions [rad], velocities [rad/s]."""

    names: tuple[str, ...]
    position_rad: np.ndarray
    velocity_rad_s: np.ndarray


@dataclass(frozen=True, eq=False)
class TruthStep:
    """Ground truth at tick k, for evaluation only (the servo pipeline never sees it).

    ``J_a_true`` (4, n) and ``J_x_true`` (m, n): finite-difference Jacobians of the true
    projection with respect to the controlled joints, in the servo's units
    ([px or λ or φ-unit] per joint_unit). ``points_true`` (P, 2) [px]: projected marker centres.
    """

    step: int
    points_true: np.ndarray
    J_a_true: np.ndarray
    J_x_true: np.ndarray


@dataclass(frozen=True, eq=False)
class FrameTransform:
    """``parent_T_child`` (4, 4): the pose of frame ``child`` in frame ``parent`` [m]."""

    parent: str
    child: str
    parent_T_child: np.ndarray


@dataclass(frozen=True, eq=False)
class CameraModel:
    """The true pinhole camera of the simulation (for viewers; the servo never sees it).

    ``K`` (3, 3) [px], pixel (0, 0)'s centre at (0, 0); no distortion.
    """

    K: np.ndarray
    width_px: int
    height_px: int


@dataclass(frozen=True, eq=False)
class Scene:
    """What a log carries once, for viewers (Foxglove, rviz, rerun), from the experiment
    layer's knowledge of the plant: the camera model (``/camera/camera_info`` beside every
    image), fixed transforms (``/tf_static``), the URDF (``/robot_description``) and the
    tracker's template size [px] (template boxes in the image overlays; 0: none drawn)."""

    camera: CameraModel | None = None
    static_transforms: tuple[FrameTransform, ...] = ()
    robot_description: str = ""
    template_px: int = 0


@dataclass(frozen=True, eq=False)
class FaultState:
    """What the fault layer injected at tick k (``/faults/active``; the servo never sees it).

    ``active``: the faults active at k as ``kind[i]``, i their index in the scenario's list;
    ``level`` (len(active),): each one's strength at k in [0, 1] (a lighting ramp; else 1);
    ``image_age_ticks``: how many ticks old the image the servo saw is; ``frame_repeated``:
    the camera repeated its previous frame; ``occluded_markers``: markers drawn over;
    ``frame_skipped``: no image reached the servo (the logged image is the one it still holds).
    """

    step: int
    active: tuple[str, ...] = ()
    level: tuple[float, ...] = ()
    image_age_ticks: int = 0
    frame_repeated: bool = False
    occluded_markers: tuple[int, ...] = ()
    frame_skipped: bool = False


@dataclass(frozen=True, eq=False)
class Tick:
    """Everything logged at one control tick."""

    stamp_ns: int
    #: (H, W) uint8 grey image the servo step saw at k
    image: np.ndarray
    joints: JointState
    #: 4x4 camera pose in the world frame (true)
    w_T_c: np.ndarray
    #: 4x4 target pose in the world frame (true)
    w_T_t: np.ndarray
    servo: ServoStep
    truth: TruthStep
    #: controlled joint names, in the column order of Ĵ and u
    controlled_joints: tuple[str, ...]
    joint_unit: str
    angle_unit: str
    #: the faults injected at this tick (None: the scenario has none, no /faults/active)
    faults: FaultState | None = None
    #: the arm's link transforms at k (parent link → child link, base first), for /tf
    transforms: tuple[FrameTransform, ...] = field(default=())
