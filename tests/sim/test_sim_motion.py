"""The scripted target motion: excursion profiles and the target pose offset."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from avs_cli.errors import SimError
from avs_cli.sim.config import Motion
from avs_cli.sim.motion import excursion, rotation_about, target_offset, validate_motion

RIGHT = Motion("translate", (1.0, 0.0, 0.0), 0.25, 4.0, 17.0)


def test_cosine_profile_is_zero_at_start_one_at_mid_and_zero_at_end() -> None:
    assert excursion(RIGHT, 4.0) == 0.0
    assert excursion(RIGHT, 10.5) == pytest.approx(1.0)
    assert excursion(RIGHT, 17.0) == 0.0


def test_cosine_profile_is_one_half_at_a_quarter_of_the_interval() -> None:
    assert excursion(RIGHT, 4.0 + 13.0 / 4.0) == pytest.approx(0.5)


def test_triangle_profile_rises_linearly_and_returns() -> None:
    tri = Motion("translate", (0.0, 1.0, 0.0), 0.2, 0.0, 10.0, "triangle")
    values = [excursion(tri, t) for t in (0.0, 2.5, 5.0, 7.5, 10.0)]
    assert values == pytest.approx([0.0, 0.5, 1.0, 0.5, 0.0])


def test_excursion_is_zero_outside_the_interval() -> None:
    assert excursion(RIGHT, 0.0) == 0.0
    assert excursion(RIGHT, 3.999) == 0.0
    assert excursion(RIGHT, 17.001) == 0.0
    assert excursion(RIGHT, 100.0) == 0.0


@given(st.floats(-10.0, 30.0), st.sampled_from(["cosine", "triangle"]))
def test_excursion_stays_within_zero_and_one(t_s: float, profile: str) -> None:
    m = Motion("translate", (1.0, 0.0, 0.0), 0.1, 2.0, 9.0, profile)  # type: ignore[arg-type]
    assert 0.0 <= excursion(m, t_s) <= 1.0


def test_target_offset_is_identity_with_no_motion_running() -> None:
    assert np.array_equal(target_offset((RIGHT,), 20.0), np.eye(4))
    assert np.array_equal(target_offset((), 5.0), np.eye(4))


def test_translation_peaks_at_amount_along_the_unit_axis() -> None:
    m = Motion("translate", (0.0, -2.0, 0.0), 0.2, 27.0, 36.0)
    T = target_offset((m,), 31.5)
    np.testing.assert_allclose(T[:3, 3], [0.0, -0.2, 0.0], atol=1e-12)
    np.testing.assert_allclose(T[:3, :3], np.eye(3), atol=1e-12)


def test_rotation_turns_about_the_axis_through_the_target_centre() -> None:
    m = Motion("rotate", (0.0, 0.0, 1.0), 10.0, 46.0, 52.0)
    T = target_offset((m,), 49.0)
    c, s = math.cos(math.radians(10.0)), math.sin(math.radians(10.0))
    np.testing.assert_allclose(T[:3, :3], [[c, -s, 0], [s, c, 0], [0, 0, 1]], atol=1e-12)
    np.testing.assert_allclose(T[:3, 3], 0.0, atol=1e-12)


def test_overlapping_translations_add() -> None:
    a = Motion("translate", (1.0, 0.0, 0.0), 0.1, 0.0, 2.0)
    b = Motion("translate", (0.0, 0.0, 1.0), 0.3, 0.0, 2.0)
    np.testing.assert_allclose(target_offset((a, b), 1.0)[:3, 3], [0.1, 0.0, 0.3], atol=1e-12)


def test_overlapping_rotations_compose_in_the_listed_order() -> None:
    a = Motion("rotate", (1.0, 0.0, 0.0), 20.0, 0.0, 2.0)
    b = Motion("rotate", (0.0, 1.0, 0.0), 30.0, 0.0, 2.0)
    rx = rotation_about((1.0, 0.0, 0.0), math.radians(20.0))
    ry = rotation_about((0.0, 1.0, 0.0), math.radians(30.0))
    expected = ry @ rx
    np.testing.assert_allclose(target_offset((a, b), 1.0)[:3, :3], expected, atol=1e-12)


def test_the_paper_path_returns_to_the_start_between_phases_and_at_the_end() -> None:
    path = (
        RIGHT,
        Motion("translate", (0.0, -1.0, 0.0), 0.20, 27.0, 36.0),
        Motion("rotate", (0.0, 0.0, 1.0), 10.0, 46.0, 52.0),
        Motion("translate", (0.0, 0.0, 1.0), 0.10, 62.0, 74.0),
    )
    for t_s in (0.0, 20.0, 40.0, 57.0, 80.0):
        np.testing.assert_allclose(target_offset(path, t_s), np.eye(4), atol=1e-12)


@given(
    st.tuples(st.floats(-1, 1), st.floats(-1, 1), st.floats(-1, 1)).filter(
        lambda a: np.linalg.norm(a) > 1e-3
    ),
    st.floats(-180.0, 180.0),
    st.floats(0.0, 10.0),
)
def test_target_offset_rotation_is_orthonormal(
    axis: tuple[float, float, float], deg: float, t_s: float
) -> None:
    R = target_offset((Motion("rotate", axis, deg, 0.0, 10.0),), t_s)[:3, :3]
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(R) == pytest.approx(1.0)


def test_a_zero_axis_is_rejected() -> None:
    with pytest.raises(SimError, match="zero vector"):
        target_offset((Motion("translate", (0.0, 0.0, 0.0), 0.1, 0.0, 1.0),), 0.5)


def test_a_motion_that_ends_before_it_starts_is_rejected() -> None:
    with pytest.raises(SimError, match="must be after start_s"):
        validate_motion(Motion("translate", (1.0, 0.0, 0.0), 0.1, 5.0, 5.0))
