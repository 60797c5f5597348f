"""Rotation matrix ↔ quaternion: known answers and a property test over random rotations."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from avs_cli.geometry import quaternion_from_rotation, rotation_from_quaternion

unit_quaternions = (
    st.lists(st.floats(-1.0, 1.0, allow_nan=False), min_size=4, max_size=4)
    .map(np.array)
    .filter(lambda q: np.linalg.norm(q) > 1e-3)
    .map(lambda q: q / np.linalg.norm(q))
)


def rotation_about(axis: str, angle_rad: float) -> np.ndarray:
    c, s = np.cos(angle_rad), np.sin(angle_rad)
    i, j = {"x": (1, 2), "y": (2, 0), "z": (0, 1)}[axis]
    R = np.eye(3)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R


@pytest.mark.parametrize(
    ("R", "q"),
    [
        (np.eye(3), [0.0, 0.0, 0.0, 1.0]),
        (rotation_about("x", np.pi), [1.0, 0.0, 0.0, 0.0]),
        (rotation_about("y", np.pi), [0.0, 1.0, 0.0, 0.0]),
        (rotation_about("z", np.pi), [0.0, 0.0, 1.0, 0.0]),
        (rotation_about("z", np.pi / 2), [0.0, 0.0, np.sqrt(0.5), np.sqrt(0.5)]),
        (rotation_about("x", -np.pi / 3), [-0.5, 0.0, 0.0, np.sqrt(0.75)]),
    ],
)
def test_known_rotations_give_their_known_quaternions(R, q) -> None:
    np.testing.assert_allclose(quaternion_from_rotation(R), q, atol=1e-15)


@given(unit_quaternions)
def test_random_rotations_round_trip_through_their_quaternion(q) -> None:
    R = rotation_from_quaternion(q)
    back = quaternion_from_rotation(R)
    np.testing.assert_allclose(rotation_from_quaternion(back), R, atol=1e-14)
    # q and -q are the same rotation (at w = 0 both have w >= 0): either may come back.
    assert min(np.abs(back - q).max(), np.abs(back + q).max()) < 1e-12


@given(unit_quaternions)
def test_the_quaternion_is_unit_with_non_negative_w(q) -> None:
    back = quaternion_from_rotation(rotation_from_quaternion(q))
    assert abs(np.linalg.norm(back) - 1.0) < 1e-15
    assert back[3] >= 0.0


@pytest.mark.parametrize("axis", ["x", "y", "z"])
def test_rotations_near_half_a_turn_stay_accurate(axis) -> None:
    R = rotation_about(axis, np.pi - 1e-9)
    np.testing.assert_allclose(rotation_from_quaternion(quaternion_from_rotation(R)), R, atol=1e-15)


def test_a_matrix_of_the_wrong_shape_is_refused() -> None:
    with pytest.raises(ValueError, match=r"\(3, 3\) rotation matrix"):
        quaternion_from_rotation(np.eye(4))
