"""Synthetic ticks for the log I/O tests: plausible shapes and units, no simulation.

A module of its own (not conftest.py) so tests and subprocesses can import it by a name no
other test directory uses.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from avs_cli.core.records import ServoStep
from avs_cli.logio.records import CameraModel, FrameTransform, JointState, Scene, Tick, TruthStep

ARM_JOINTS = ("S1", "S2", "S3", "E1", "E2", "W1", "W2")
CONTROLLED = ("S1", "S2", "E1", "E2", "W1", "W2")
START_NS = 1_700_000_000_000_000_000
PERIOD_NS = 33_000_000
SCENARIO_YAML = "name: synthetic\nperiod_s: 0.033\nseed: 7\n"
METADATA = {"scenario_yaml": SCENARIO_YAML, "avs_version": "0.1.0", "seed": "7"}

MakeTick = Callable[..., Tick]


def _pose(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    x, y, z, w = q / np.linalg.norm(q)
    T = np.eye(4)
    T[:3, :3] = [
        [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
        [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
        [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
    ]
    T[:3, 3] = rng.normal(size=3)
    return T


def synthetic_image(rng: np.random.Generator, shape: tuple[int, int]) -> np.ndarray:
    """A render-like grey image: a smooth gradient, four dark discs, a little noise."""
    rows, cols = np.mgrid[0 : shape[0], 0 : shape[1]]
    image = 120.0 + 60.0 * cols / shape[1] + 20.0 * rows / shape[0]
    for centre in rng.uniform(0.2, 0.8, size=(4, 2)) * shape:
        image[(rows - centre[0]) ** 2 + (cols - centre[1]) ** 2 < (shape[0] / 20) ** 2] = 20.0
    image += rng.normal(0.0, 2.0, size=shape)
    return np.clip(image, 0, 255).astype(np.uint8)


def build_tick(
    k: int,
    rng: np.random.Generator,
    *,
    shape: tuple[int, int] = (48, 64),
    n_points: int = 4,
    noise_image: bool = False,
) -> Tick:
    n = len(CONTROLLED)
    m = 2 * n_points
    image = (
        rng.integers(0, 256, size=shape, dtype=np.uint8)
        if noise_image
        else synthetic_image(rng, shape)
    )
    servo = ServoStep(
        step=k,
        points=rng.uniform(0, 512, size=(n_points, 2)),
        points_desired=rng.uniform(0, 512, size=(n_points, 2)),
        affine=rng.normal(size=4),
        affine_desired=np.array([0.0, 0.0, 1.0, 0.0]),
        affine_valid=bool(k % 3),
        J_a_hat=rng.normal(size=(4, n)),
        J_x_hat=rng.normal(size=(m, n)),
        command=rng.normal(size=n) * 1e-3,
        command_applied=rng.normal(size=n) * 1e-3,
        tracker_scores=rng.uniform(0, 30, size=n_points),
        tracker_lost=rng.uniform(size=n_points) < 0.3,
        estimator_skipped=bool(k % 2),
    )
    truth = TruthStep(
        step=k,
        points_true=rng.uniform(0, 512, size=(n_points, 2)),
        J_a_true=rng.normal(size=(4, n)),
        J_x_true=rng.normal(size=(m, n)),
    )
    return Tick(
        stamp_ns=START_NS + k * PERIOD_NS,
        image=image,
        joints=JointState(
            names=ARM_JOINTS,
            position_rad=rng.uniform(-3, 3, size=len(ARM_JOINTS)),
            velocity_rad_s=rng.normal(size=len(ARM_JOINTS)),
        ),
        w_T_c=_pose(rng),
        w_T_t=_pose(rng),
        servo=servo,
        truth=truth,
        controlled_joints=CONTROLLED,
        joint_unit="deg",
        angle_unit="deg",
    )


#: Every log variant: name -> (format, rosbag2 storage, file name).
VARIANTS = {
    "mcap": ("mcap", "mcap", "run.mcap"),
    "rosbag2-mcap": ("rosbag2", "mcap", "run_rosbag2"),
    "rosbag2-sqlite3": ("rosbag2", "sqlite3", "run_rosbag2_sqlite3"),
    "rosbag1": ("rosbag1", "mcap", "run.bag"),
}


def synthetic_scene(shape: tuple[int, int], template_px: int = 11) -> Scene:
    """A Scene for images of ``shape`` (rows, cols): a pinhole K, the camera frames on a
    flange 0.1 m above base_link, a one-link URDF."""
    rows, cols = shape
    K = np.array([[2.0 * cols, 0.0, (cols - 1) / 2], [0.0, 2.0 * cols, (rows - 1) / 2], [0.0, 0.0, 1.0]])
    flange = np.eye(4)
    flange[2, 3] = 0.1
    from avs_cli.logio.convert import camera_static_transforms

    return Scene(
        camera=CameraModel(K=K, width_px=cols, height_px=rows),
        static_transforms=(
            FrameTransform("world", "base_link", np.eye(4)),
            FrameTransform("base_link", "flange", flange),
            *camera_static_transforms("flange", np.eye(4)),
        ),
        robot_description='<robot name="synthetic"><link name="base_link"/></robot>',
        template_px=template_px,
    )


def write_every_variant(folder, ticks, scene: Scene | None = None) -> dict:
    """One log of ``ticks`` per variant in ``folder``, with ``scene`` (default: a
    :func:`synthetic_scene` for the ticks' image size); variant -> path."""
    from avs_cli.logio.sinks import open_sink

    if scene is None and ticks:
        scene = synthetic_scene(ticks[0].image.shape)
    paths = {}
    for variant, (fmt, storage, name) in VARIANTS.items():
        paths[variant] = folder / name
        with open_sink(fmt, paths[variant], METADATA, storage, scene) as sink:
            for tick in ticks:
                sink.write(tick)
    return paths
