"""The simulated plant: a PA-10-like arm, an eye-in-hand camera and a moving planar target.

Nothing here is visible to the servo pipeline except the images ``World.render`` returns and
the joint increments it accepts; the rest is ground truth for the log.
"""

from avs_cli.sim.config import PA10_JOINTS, ArmConfig, CameraConfig, Motion, SimConfig, TargetConfig
from avs_cli.sim.motion import excursion, target_offset
from avs_cli.sim.world import World

__all__ = [
    "PA10_JOINTS",
    "ArmConfig",
    "CameraConfig",
    "Motion",
    "SimConfig",
    "TargetConfig",
    "World",
    "excursion",
    "target_offset",
]
