"""Helpers for the simulation tests: small images, short runs, rendered disc centroids."""

from __future__ import annotations

import cv2
import numpy as np

from avs_cli.sim.config import CameraConfig, Motion, SimConfig, TargetConfig

#: Grey level below which a pixel belongs to a marker disc (plate ~216, background 255).
DARK_THRESHOLD = 100


def small_config(*motions: Motion, **target: float) -> SimConfig:
    """160 x 160 image, target at 1 m with 8 px-radius discs: fast and still measurable."""
    tgt = {"distance_m": 1.0, "marker_radius_m": 0.04, **target}
    return SimConfig(
        camera=CameraConfig(width_px=160, height_px=160),
        target=TargetConfig(motions=tuple(motions), **tgt),  # type: ignore[arg-type]
    )


def disc_centroids(image: np.ndarray) -> np.ndarray:
    """(n, 2) centroids [px] of the dark blobs in ``image``, pixel (0, 0)'s centre at (0, 0)."""
    mask = (image < DARK_THRESHOLD).astype(np.uint8)
    count, _, _, centroids = cv2.connectedComponentsWithStats(mask)
    return centroids[1:count]


def match_to(points: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """``points`` reordered so row i is the point nearest ``reference[i]``."""
    nearest = [int(np.argmin(np.linalg.norm(points - r, axis=1))) for r in reference]
    return points[nearest]

