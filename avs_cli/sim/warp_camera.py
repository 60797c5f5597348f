"""A fast camera model: the target's image synthesised by a projective warp of its texture.

The scene seen by the eye-in-hand camera is one plane: the target plate with four dark disc
markers, on the renderer's white background (nothing else is in view). Its image under the
pinhole camera is therefore a homography of a texture of that plane, which
``cv2.warpPerspective`` computes in a fraction of a millisecond, where pybullet's tiny renderer
rasterises the whole scene in software (~10 ms at 512×512).

The model matches :meth:`World.render` (pybullet's ``ER_TINY_RENDERER``) in everything but
the edges:

- **Projection**: the same K as the world's ground truth (``World.intrinsics``), which is
  measured against pybullet's rendered images: pybullet samples pixel (col, row) at the pixel
  corner, so the principal point is (W/2, H/2 - 1), not the centre. A point X_t of the
  target lands at K c_T_t X_t, exactly as ``World.project_markers`` says.
- **Geometry**: the discs are the same ``marker_segments``-sided polygons as pybullet's
  meshes, in the marker plane (``marker_standoff_m`` in front of the plate face); the plate is
  the square face of the box. The warp uses the marker plane for the whole texture, so the
  marker centres project exactly; the plate outline, 2 mm behind, is off by
  ``standoff / distance`` of its distance from the principal point (< 0.1 px at the paper's
  2 m). The box's 1 cm sides are not drawn (sub-pixel at the paper's views).
- **Grey levels**: flat shading (ambient 1, no diffuse or specular, as ``World.render``):
  each surface renders at ``floor(255 · grey)``, the background at 255.
- **Edges are anti-aliased**, where pybullet samples one point per pixel: the texture holds
  each texel's area coverage (a supersampled polygon fill, averaged with ``INTER_AREA``) at
  ``SUPERSAMPLE`` texels per image pixel at the target's start distance, and the warp
  interpolates it bilinearly. A pixel on an edge therefore takes an intermediate grey level
  close to its covered fraction, as a real camera's pixel integrates light.

Noise is not added here: the experiment layer adds the scenario's noise to whichever image the
world renders, the same way for both renderers.

When part of the textured plane is not in front of the camera (the camera closer than the
near plane to it, or behind it) a homography cannot image it; :meth:`WarpCamera.render` then
returns None and the world falls back to pybullet's renderer for that frame.
"""

from __future__ import annotations

import math

import cv2
import numpy as np
import numpy.typing as npt

from avs_cli.sim.config import CameraConfig, TargetConfig

FloatArray = npt.NDArray[np.float64]

#: texels per image pixel at the target's start distance (the texture is sharper than the image)
SUPERSAMPLE = 2
#: polygon-fill supersampling per texel when the texture is built (its edge coverage resolution)
FILL_SUPERSAMPLE = 8
#: white texels around the plate, so that its outline is interpolated inside the texture [texels]
MARGIN_TEXELS = 4
#: the renderer's background grey level (pybullet's tiny renderer clears to white)
BACKGROUND_GREY = 255
#: extra pixels around the warped region of interest (bilinear footprint and round-off)
ROI_PAD_PX = 2


def flat_grey_level(grey: float) -> int:
    """The 8-bit level a flat-shaded surface of colour ``grey`` in [0, 1] renders at
    (pybullet's tiny renderer truncates colour × 255)."""
    return math.floor(255.0 * grey + 1e-9)


def target_texture(target: TargetConfig, texel_m: float) -> tuple[npt.NDArray[np.uint8], FloatArray]:
    """The target plane's texture (rows, cols) uint8 and its texel→plane map M (3, 3): the
    texel centre (u, v) lies at M @ (u, v, 1) = (x_t, y_t, 1) [m] in the target frame
    (x right, y down, centre of the plate at 0). Edge texels hold their area coverage."""
    half_plate = 0.5 * target.size_m
    n = math.ceil(target.size_m / texel_m) + 2 * MARGIN_TEXELS
    extent_m = n * texel_m
    fine = n * FILL_SUPERSAMPLE
    fine_m = texel_m / FILL_SUPERSAMPLE
    canvas = np.full((fine, fine), BACKGROUND_GREY, np.uint8)
    shift = 8  # fractional bits of cv2.fillPoly's vertex coordinates
    scale = float(1 << shift)

    def fine_px(xy_m: FloatArray) -> npt.NDArray[np.int32]:
        # fine pixel centres at integers: plane point x ↦ (x + extent/2) / fine_m - 1/2
        px = (xy_m + 0.5 * extent_m) / fine_m - 0.5
        return np.rint(px * scale).astype(np.int32)

    corners = np.array(
        [[-half_plate, -half_plate], [half_plate, -half_plate], [half_plate, half_plate], [-half_plate, half_plate]]
    )
    cv2.fillPoly(canvas, [fine_px(corners)], flat_grey_level(target.plate_grey), cv2.LINE_8, shift)
    h = 0.5 * target.marker_spacing_m
    angles = 2.0 * np.pi * np.arange(target.marker_segments) / target.marker_segments
    polygon = target.marker_radius_m * np.column_stack([np.cos(angles), np.sin(angles)])
    discs = [fine_px(polygon + c) for c in ((-h, -h), (h, -h), (h, h), (-h, h))]
    cv2.fillPoly(canvas, discs, flat_grey_level(target.marker_grey), cv2.LINE_8, shift)
    texture = np.asarray(cv2.resize(canvas, (n, n), interpolation=cv2.INTER_AREA), dtype=np.uint8)
    # texel centre u sits at plane x = (u + 1/2) texel - extent/2
    offset = 0.5 * texel_m - 0.5 * extent_m
    M = np.array([[texel_m, 0.0, offset], [0.0, texel_m, offset], [0.0, 0.0, 1.0]])
    return texture, M


class WarpCamera:
    """The image of the target plane under the pinhole camera K, by one homography warp.

    ``K`` (3, 3) [px] is the world's camera matrix; ``marker_z_m`` the target-frame z of the
    marker plane (toward the camera is -z); ``near_m`` the nearest depth drawn.
    """

    def __init__(self, camera: CameraConfig, target: TargetConfig, K: FloatArray, marker_z_m: float) -> None:
        self._size = (camera.width_px, camera.height_px)
        self._near_m = camera.near_m
        self._K = np.asarray(K, dtype=np.float64)
        texel_m = target.distance_m / (self._K[1, 1] * SUPERSAMPLE)
        self.texture, M = target_texture(target, texel_m)
        # texel (u, v, 1) -> homogeneous target point (x, y, z, 1) on the marker plane
        self._t_from_texel = np.array(
            [[M[0, 0], 0.0, M[0, 2]], [0.0, M[1, 1], M[1, 2]], [0.0, 0.0, marker_z_m], [0.0, 0.0, 1.0]]
        )
        last = self.texture.shape[1] - 0.5
        self._texture_corners = np.array(
            [[-0.5, -0.5, 1.0], [last, -0.5, 1.0], [last, last, 1.0], [-0.5, last, 1.0]]
        )
        # the texture without markers, seen from behind the plate
        self._back = np.where(
            self.texture == BACKGROUND_GREY, BACKGROUND_GREY, flat_grey_level(target.plate_grey)
        ).astype(np.uint8)

    def homography(self, c_T_t: FloatArray) -> FloatArray:
        """H (3, 3): texel (u, v, 1) ↦ homogeneous image point, for the target pose ``c_T_t``
        (4, 4) in the camera frame (OpenCV axes)."""
        return self._K @ (c_T_t[:3, :] @ self._t_from_texel)

    def render(self, c_T_t: FloatArray) -> npt.NDArray[np.uint8] | None:
        """The image (H, W) uint8 for the target pose ``c_T_t`` (4, 4) in the camera frame, or
        None when the textured plane is not wholly in front of the near plane. Afterwards
        :attr:`drawn` is the box (x, y, w, h) [px] it drew the plane in: every pixel outside it
        is ``BACKGROUND_GREY`` (None when it rendered nothing)."""
        self.drawn: tuple[int, int, int, int] | None = None
        depth = (c_T_t[2, :] @ self._t_from_texel) @ self._texture_corners.T
        if np.any(depth <= self._near_m):
            return None
        H = self.homography(c_T_t)
        corners = (H @ self._texture_corners.T).T
        corners = corners[:, :2] / corners[:, 2:3]
        width, height = self._size
        lo = np.floor(corners.min(axis=0)).astype(int) - ROI_PAD_PX
        hi = np.ceil(corners.max(axis=0)).astype(int) + ROI_PAD_PX
        x0, y0 = max(int(lo[0]), 0), max(int(lo[1]), 0)
        x1, y1 = min(int(hi[0]), width - 1), min(int(hi[1]), height - 1)
        image = np.full((height, width), BACKGROUND_GREY, np.uint8)
        if x0 > x1 or y0 > y1:
            self.drawn = (0, 0, 0, 0)
            return image
        self.drawn = (x0, y0, x1 - x0 + 1, y1 - y0 + 1)
        # the camera looks at the plate's back when the plate normal (-z_t) points away from it
        normal_c = -c_T_t[:3, 2]
        facing = float(normal_c @ c_T_t[:3, 3]) < 0.0
        shift = np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]])
        image[y0 : y1 + 1, x0 : x1 + 1] = cv2.warpPerspective(
            self.texture if facing else self._back,
            shift @ H,
            (x1 - x0 + 1, y1 - y0 + 1),
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=BACKGROUND_GREY,
        )
        return image
