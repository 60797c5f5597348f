"""Affine features, eqs. (6)-(12): known answers and property tests."""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from avs_cli.core.features import (
    FeatureConfig,
    affine_features,
    feature_origin,
    similarity_matrix,
)

SQUARE = np.array([[200.0, 200.0], [300.0, 200.0], [300.0, 300.0], [200.0, 300.0]])


def transformed(points_desired, origin, lam, phi_rad, d):
    A = similarity_matrix(lam, phi_rad)
    return (points_desired - origin) @ A.T + d + origin


@settings(max_examples=200, deadline=None)
@given(
    dx=st.floats(-100, 100),
    dy=st.floats(-100, 100),
    lam=st.floats(0.3, 3.0),
    phi_deg=st.floats(-170, 170),
)
def test_affine_features_recover_the_similarity_that_made_the_view(dx, dy, lam, phi_deg):
    origin = SQUARE.mean(axis=0)
    points = transformed(SQUARE, origin, lam, np.radians(phi_deg), np.array([dx, dy]))
    fit = affine_features(points, SQUARE, origin, FeatureConfig(angle_unit="deg"))
    assert fit.valid
    np.testing.assert_allclose(fit.x_a, [dx, dy, lam, phi_deg], atol=1e-8)
    assert fit.residual_rms_px < 1e-8


def test_phi_is_reported_in_radians_when_asked():
    origin = SQUARE.mean(axis=0)
    points = transformed(SQUARE, origin, 1.0, 0.2, np.zeros(2))
    fit = affine_features(points, SQUARE, origin, FeatureConfig(angle_unit="rad"))
    assert fit.x_a[3] == pytest.approx(0.2, abs=1e-12)


def test_the_unchanged_view_gives_the_desired_affine_vector():
    fit = affine_features(SQUARE, SQUARE, SQUARE.mean(0), FeatureConfig())
    np.testing.assert_allclose(fit.x_a, [0, 0, 1, 0], atol=1e-12)


def test_a_mirrored_view_is_degenerate_and_reported_without_nan():
    mirrored = SQUARE.copy()
    mirrored[:, 0] = -mirrored[:, 0]
    fit = affine_features(mirrored, SQUARE, SQUARE.mean(0), FeatureConfig())
    assert not fit.valid
    assert np.all(np.isfinite(fit.x_a))
    assert fit.x_a[2] == 0.0


def test_collinear_desired_points_are_degenerate():
    line = np.array([[0.0, 0.0], [1.0, 1.0], [2.0, 2.0], [3.0, 3.0]])
    fit = affine_features(line + 1.0, line, line.mean(0), FeatureConfig())
    assert not fit.valid
    assert np.all(np.isfinite(fit.x_a))


def test_the_origin_convention_changes_d_for_a_scaled_view():
    # Scaling about the image corner moves the centroid: d measured from the centroid is
    # that translation, d measured from the pixel origin is zero.
    points = SQUARE * 1.1
    at_corner = affine_features(points, SQUARE, np.zeros(2), FeatureConfig())
    about_centroid = affine_features(points, SQUARE, SQUARE.mean(0), FeatureConfig())
    np.testing.assert_allclose(at_corner.x_a[:2], [0, 0], atol=1e-9)
    np.testing.assert_allclose(about_centroid.x_a[:2], 0.1 * SQUARE.mean(0), atol=1e-9)
    assert at_corner.x_a[2] == pytest.approx(about_centroid.x_a[2])


def test_feature_origin_names_three_conventions():
    np.testing.assert_allclose(feature_origin(SQUARE, (512, 512), "desired_centroid"), [250, 250])
    np.testing.assert_allclose(feature_origin(SQUARE, (480, 640), "image_centre"), [319.5, 239.5])
    np.testing.assert_allclose(feature_origin(SQUARE, (480, 640), "pixel_origin"), [0, 0])


def test_a_non_similar_affine_view_leaves_a_residual_only_when_not_affine():
    # A general affine map is fitted exactly (residual 0); a perspective one is not.
    A = np.array([[1.1, 0.2], [-0.05, 0.9]])
    origin = SQUARE.mean(0)
    affine_view = (SQUARE - origin) @ A.T + origin
    assert affine_features(affine_view, SQUARE, origin, FeatureConfig()).residual_rms_px < 1e-9
    perspective = SQUARE.copy()
    perspective[0] += [5.0, 0.0]
    assert affine_features(perspective, SQUARE, origin, FeatureConfig()).residual_rms_px > 0.5
