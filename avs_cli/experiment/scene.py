"""What a log carries for viewers, from the experiment layer's knowledge of the plant.

The servo pipeline is uncalibrated and never sees any of this; the log carries it so that
Foxglove, rviz and rerun show a run without avs: the true pinhole model beside every image
(``/camera/camera_info``), the fixed transforms (``/tf_static``: world→base_link,
flange→camera_link→camera_optical_frame), the URDF (``/robot_description``) and, per tick,
the arm's link transforms (``/tf``), computed from the measured joint angles the way a
``robot_state_publisher`` would.
"""

from __future__ import annotations

import numpy as np

from avs_cli.experiment.scenario import Scenario
from avs_cli.logio.convert import BASE_FRAME, WORLD_FRAME, camera_static_transforms
from avs_cli.logio.records import CameraModel, FrameTransform, Scene
from avs_cli.sim.world import FLANGE_LINK, World


def log_scene(world: World, scenario: Scenario) -> Scene:
    """The :class:`Scene` of a run in ``world`` (an open World)."""
    cam = scenario.camera
    return Scene(
        camera=CameraModel(K=world.intrinsics(), width_px=cam.width_px, height_px=cam.height_px),
        static_transforms=static_transforms(world),
        robot_description=world.urdf_text,
        template_px=int(scenario.tracker.template_px),
    )


def static_transforms(world: World) -> tuple[FrameTransform, ...]:
    """The fixed transforms of ``/tf_static`` as the camera sits on its mount now (a camera
    bump moves it: the run logs them again at the bump)."""
    # the arm base sits at the world origin (see avs_cli.sim.world)
    world_T_base = FrameTransform(WORLD_FRAME, BASE_FRAME, np.eye(4))
    return (world_T_base, *camera_static_transforms(FLANGE_LINK, world.f_T_c()))


def link_transforms(world: World) -> tuple[FrameTransform, ...]:
    """The arm's parent→child link transforms at the measured joint angles (for /tf)."""
    return tuple(FrameTransform(parent, child, T) for parent, child, T in world.link_transforms())
