"""camera.noise_std: the camera's own noise (a noise bank, seeded by the scenario)."""

import numpy as np
import pytest

from avs_cli.experiment.run import CameraNoise


@pytest.mark.parametrize("std", [2.0, 5.0])
def test_camera_noise_has_the_stated_marginal_and_fresh_frames(std):
    grey = np.full((96, 128), 128, np.uint8)
    noise = CameraNoise(std, seed=3)
    frames = [noise.apply(grey).astype(np.float64) - 128.0 for _ in range(6)]
    values = np.concatenate([f.ravel() for f in frames])
    # round(std·z): mean 0, variance std² + 1/12 (the rounding), within sampling error of 74k draws
    assert abs(values.mean()) < 0.05
    assert values.std() == pytest.approx(np.sqrt(std**2 + 1 / 12), rel=0.02)
    # pixels independent within a frame: neighbours uncorrelated
    f = frames[0]
    assert abs(np.corrcoef(f[:, :-1].ravel(), f[:, 1:].ravel())[0, 1]) < 0.05
    # every tick a new view: two frames differ in most pixels
    assert np.mean(frames[0] != frames[1]) > 0.5


def test_camera_noise_saturates_and_is_seeded():
    white = np.full((40, 50), 250, np.uint8)
    a = [CameraNoise(5.0, seed=1).apply(white) for _ in range(2)]
    assert np.array_equal(a[0], a[1])  # same seed, same first image
    assert a[0].max() == 255 and a[0].dtype == np.uint8
    assert not np.array_equal(a[0], CameraNoise(5.0, seed=2).apply(white))


def test_the_camera_noise_comes_after_a_blur_which_does_not_smooth_it():
    # the sensor sees what the optics let through: a blurred flat scene keeps the noise's full std
    from avs_cli.experiment.run import _observe_faulted
    from avs_cli.sim import faults as F

    class FlatWorld:
        def render(self):
            return np.full((96, 128), 128, np.uint8)

    blur = F.Blur(F.Window(0.0, 1e9), length_px=15, angle_deg=30.0)
    injector = F.FaultInjector((blur,), 0, 0.033)
    image, injected = _observe_faulted(FlatWorld(), CameraNoise(5.0, seed=3), injector, 0)
    assert injected.active == ("blur[0]",)
    values = image.astype(np.float64) - 128.0
    assert values.std() == pytest.approx(np.sqrt(5.0**2 + 1 / 12), rel=0.05)  # blurred first: ~5/sqrt(15)
    assert np.array_equal(image, CameraNoise(5.0, seed=3).apply(np.full((96, 128), 128, np.uint8)))
