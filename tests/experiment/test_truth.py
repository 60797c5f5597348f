"""The true Jacobians in closed form (experiment.truth) against finite differences."""

from __future__ import annotations

import numpy as np
import pytest

from avs_cli.core.features import FeatureConfig, affine_model
from avs_cli.experiment.truth import truth_step, truth_step_fd
from avs_cli.sim.config import CameraConfig, Motion, SimConfig, TargetConfig
from avs_cli.sim.world import World


def _world_off_its_start(world: World) -> None:
    world.command(np.radians([5.0, -3.0, 4.0, 2.0, 6.0, 10.0]))
    for _ in range(20):
        world.advance()


def _row_relative(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Largest |a - b| of each row relative to the row's largest |b|."""
    return np.max(np.abs(a - b), axis=1) / np.max(np.abs(b), axis=1)


@pytest.mark.parametrize("angle_unit", ["deg", "rad"])
@pytest.mark.parametrize("rad_per_unit", [np.pi / 180.0, 1.0])
def test_the_closed_form_agrees_with_finite_differences(angle_unit: str, rad_per_unit: float) -> None:
    motion = Motion("rotate", (0.2, 0.3, 1.0), 15.0, 0.0, 2.0)
    cfg = SimConfig(camera=CameraConfig(width_px=128, height_px=128), target=TargetConfig(motions=(motion,)))
    features = FeatureConfig(angle_unit=angle_unit)  # type: ignore[arg-type]
    with World(cfg) as world:
        _world_off_its_start(world)
        desired = world.project_markers() + [[2.0, -1.0], [0.5, 1.5], [-1.0, 0.0], [0.0, 2.5]]
        affine = affine_model(desired, desired.mean(axis=0), features)
        exact = truth_step(world, 7, affine, features, rad_per_unit)
        central = truth_step_fd(world, 7, affine, features, rad_per_unit, step_rad=1e-5, central=True)
        forward = truth_step_fd(world, 7, affine, features, rad_per_unit)
    assert exact.step == 7
    np.testing.assert_array_equal(exact.points_true, forward.points_true)
    for name in ("J_x_true", "J_a_true"):
        a = getattr(exact, name)
        # central differences (truncation ~h²): agreement to round-off
        assert np.all(_row_relative(a, getattr(central, name)) < 1e-8), name
        # the forward differences the log carried before (h = 1e-6 rad): ~h of truncation
        assert np.all(_row_relative(a, getattr(forward, name)) < 3e-6), name


def test_the_affine_rows_are_the_derivative_of_the_fit_of_the_point_rows() -> None:
    # a pure roll of the camera about its axis turns the view: φ row of W2 is ±1 per unit
    cfg = SimConfig(camera=CameraConfig(width_px=128, height_px=128))
    features = FeatureConfig()
    with World(cfg) as world:
        desired = world.project_markers()
        affine = affine_model(desired, desired.mean(axis=0), features)
        truth = truth_step(world, 0, affine, features, np.pi / 180.0)
    # W2 (the last controlled joint) rolls the camera about its optical axis at the start pose
    assert abs(abs(truth.J_a_true[3, -1]) - 1.0) < 1e-9
    assert np.all(np.abs(truth.J_a_true[:3, -1]) < 1e-9)
