"""The warp camera (avs_cli.sim.warp_camera) against pybullet's tiny renderer and the truth."""

from __future__ import annotations

import numpy as np
import pytest
from sim_helpers import disc_centroids, match_to, small_config

from avs_cli.sim.config import ArmConfig, CameraConfig, Motion, SimConfig, TargetConfig
from avs_cli.sim.warp_camera import BACKGROUND_GREY, WarpCamera, flat_grey_level
from avs_cli.sim.world import World


def weighted_centroids(image: np.ndarray, near: np.ndarray, radius_px: float) -> np.ndarray:
    """(P, 2) darkness-weighted centroids of the discs around ``near`` (P, 2): each pixel
    weighs by how much darker than the plate it is, which is its disc coverage."""
    plate = float(np.median(image[(image > 100) & (image < 250)]))
    rows, cols = np.mgrid[0 : image.shape[0], 0 : image.shape[1]]
    weight = np.clip(plate - image.astype(float), 0.0, None)
    out = []
    for col, row in near:
        window = (cols - col) ** 2 + (rows - row) ** 2 <= (1.6 * radius_px) ** 2
        w = weight * window
        out.append([(w * cols).sum() / w.sum(), (w * rows).sum() / w.sum()])
    return np.array(out)


def moved_world(world: World, scale: float = 1.0) -> None:
    """The arm moved off its start pose (a tilted, rolled view; ``scale`` < 1 for the small
    images, whose markers sit closer to the border)."""
    world.command(scale * np.radians([4.0, -3.0, 3.0, 2.0, 5.0, 12.0]))
    for _ in range(25):
        world.advance()


def paper_like(**camera) -> SimConfig:
    """The paper's geometry (target 2 m away, 3 cm discs) at a small image size."""
    return SimConfig(camera=CameraConfig(**{"width_px": 256, "height_px": 256, **camera}))


def test_the_image_is_a_2d_uint8_of_the_configured_size_with_pybullets_grey_levels() -> None:
    cfg = SimConfig(camera=CameraConfig(width_px=200, height_px=150))
    with World(cfg) as world:
        image = world.render_warp()
        reference = world.render_pybullet()
    assert image is not None
    assert image.shape == (150, 200) and image.dtype == np.uint8
    levels = np.unique(image)
    assert set(np.unique(reference).tolist()) == {
        BACKGROUND_GREY,
        flat_grey_level(cfg.target.plate_grey),
        flat_grey_level(cfg.target.marker_grey),
    }
    # flat shading: the same level as pybullet's inside each surface, wherever both agree
    interior = (reference == np.roll(reference, 1, 0)) & (reference == np.roll(reference, -1, 0))
    interior &= (reference == np.roll(reference, 1, 1)) & (reference == np.roll(reference, -1, 1))
    assert np.mean(image[interior] == reference[interior]) > 0.999
    for level in np.unique(reference):
        assert level in levels
    # anti-aliased: some pixels on the edges take grey levels in between
    assert len(levels) > 3


@pytest.mark.parametrize("moved", [False, True])
def test_marker_centres_land_where_the_true_projection_puts_them(moved: bool) -> None:
    cfg = paper_like()
    with World(cfg) as world:
        if moved:
            moved_world(world)
        image = world.render_warp()
        true = world.project_markers()
        radius_px = cfg.target.marker_radius_m * world.intrinsics()[1, 1] / cfg.target.distance_m
    assert image is not None
    found = weighted_centroids(image, true, radius_px)
    assert np.max(np.linalg.norm(found - true, axis=1)) < 0.05


@pytest.mark.parametrize("size", [(160, 160), (161, 121)])
def test_a_points_projection_matches_pybullets_rendering_within_half_a_pixel(size) -> None:
    cfg = small_config(Motion("translate", (0.6, -0.4, 0.3), 0.1, 0.0, 2.0))
    cfg = SimConfig(camera=CameraConfig(width_px=size[0], height_px=size[1]), target=cfg.target)
    with World(cfg) as world:
        moved_world(world, 0.3)
        warp = world.render_warp()
        reference = world.render_pybullet()
        true = world.project_markers()
    assert warp is not None
    # the same binary threshold on both images: the discs' centroids agree
    a = match_to(disc_centroids(reference), true)
    b = match_to(disc_centroids(warp), true)
    assert np.max(np.linalg.norm(a - b, axis=1)) < 0.5
    assert np.max(np.linalg.norm(b - true, axis=1)) < 0.5


def test_marker_centroids_agree_between_the_renderers_within_a_fifth_of_a_pixel() -> None:
    cfg = paper_like(width_px=512, height_px=512)
    with World(cfg) as world:
        moved_world(world)
        warp = world.render_warp()
        reference = world.render_pybullet()
        true = world.project_markers()
        radius_px = cfg.target.marker_radius_m * world.intrinsics()[1, 1] / cfg.target.distance_m
    assert warp is not None
    a = weighted_centroids(reference, true, radius_px)
    b = weighted_centroids(warp, true, radius_px)
    assert np.max(np.linalg.norm(a - b, axis=1)) < 0.2
    # and the images differ only along edges: the plate and discs cover the same pixels
    differs = np.abs(warp.astype(int) - reference.astype(int)) > 0
    assert differs.mean() < 0.01


def test_the_plate_outline_matches_pybullets() -> None:
    cfg = paper_like()
    with World(cfg) as world:
        moved_world(world)
        warp = world.render_warp()
        reference = world.render_pybullet()
    assert warp is not None

    def extent(image: np.ndarray) -> np.ndarray:
        rows, cols = np.nonzero(image < 250)
        return np.array([cols.min(), cols.max(), rows.min(), rows.max()])

    assert np.max(np.abs(extent(warp) - extent(reference))) <= 1


def test_the_world_renders_with_the_configured_renderer() -> None:
    cfg = small_config()
    warp_cfg = SimConfig(camera=CameraConfig(width_px=160, height_px=160, renderer="warp"), target=cfg.target)
    with World(warp_cfg) as world:
        assert np.array_equal(world.render(), world.render_warp())
    with World(cfg) as world:
        assert np.array_equal(world.render(), world.render_pybullet())


def test_the_same_poses_give_the_same_image() -> None:
    cfg = small_config()
    with World(cfg) as a, World(cfg) as b:
        moved_world(a)
        moved_world(b)
        assert np.array_equal(a.render_warp(), b.render_warp())


def _camera() -> WarpCamera:
    cam, tgt = CameraConfig(width_px=128, height_px=128), TargetConfig()
    K = np.array([[200.0, 0.0, 64.0], [0.0, 200.0, 63.0], [0.0, 0.0, 1.0]])
    return WarpCamera(cam, tgt, K, -0.007)


def test_a_target_behind_the_near_plane_is_not_warped() -> None:
    c_T_t = np.eye(4)
    c_T_t[2, 3] = 0.1  # 10 cm in front, tilted 80°: one edge of the 0.5 m plate is behind the camera
    angle = np.radians(80.0)
    c_T_t[:3, :3] = [[np.cos(angle), 0.0, np.sin(angle)], [0.0, 1.0, 0.0], [-np.sin(angle), 0.0, np.cos(angle)]]
    assert _camera().render(c_T_t) is None


def test_a_plate_seen_from_behind_shows_no_markers() -> None:
    c_T_t = np.eye(4)
    c_T_t[2, 3] = 2.0
    camera = _camera()
    front = camera.render(c_T_t)
    c_T_t[:3, :3] = np.diag([-1.0, 1.0, -1.0])  # turned about the vertical axis
    back = camera.render(c_T_t)
    assert front is not None and back is not None
    assert front.min() == 0
    assert back.min() == flat_grey_level(TargetConfig().plate_grey)


def test_a_target_out_of_view_gives_the_background() -> None:
    c_T_t = np.eye(4)
    c_T_t[:3, 3] = [5.0, 0.0, 2.0]
    image = _camera().render(c_T_t)
    assert image is not None and np.all(image == BACKGROUND_GREY)


def test_the_world_falls_back_to_pybullet_when_the_target_reaches_the_near_plane() -> None:
    # the target comes 1.97 m toward the camera from 2 m: 3 cm away, inside the 5 cm near plane
    motion = Motion("translate", (0.0, 0.0, -1.0), 1.97, 0.0, 2.0)
    cfg = SimConfig(
        camera=CameraConfig(width_px=64, height_px=64, renderer="warp"),
        target=TargetConfig(motions=(motion,)),
        arm=ArmConfig(gravity=False),
    )
    with World(cfg) as world:
        assert world.render_warp() is not None
        for _ in range(30):  # 0.99 s: the peak of the cosine excursion
            world.advance()
        assert world.render_warp() is None
        assert np.array_equal(world.render(), world.render_pybullet())
