"""The shipped PA-10-like URDF: joints, spec limits, zero pose, and our own FK."""

from __future__ import annotations

import math
from collections.abc import Iterator
from importlib import resources
from typing import NamedTuple

import numpy as np
import pybullet as pb
import pytest

from avs_cli.sim.config import PA10_JOINTS
from avs_cli.sim.world import FLANGE_LINK, ArmKinematics

#: PA10-7C specification: joint range [deg] and max speed [rad/s].
SPEC_RANGE_DEG = {"S1": 177, "S2": 91, "S3": 174, "E1": 137, "E2": 255, "W1": 165, "W2": 360}
SPEC_SPEED_RAD_S = {"S1": 1.0, "S2": 1.0, "S3": 2.0, "E1": 2.0}
SPEC_SPEED_RAD_S |= {"E2": 2 * math.pi, "W1": 2 * math.pi, "W2": 2 * math.pi}
#: base-to-shoulder + upper arm + forearm + wrist-to-flange [m]
SPEC_REACH_M = 0.317 + 0.450 + 0.480 + 0.070


class LoadedArm(NamedTuple):
    client: int
    body: int
    joints: dict[str, int]  # name -> pybullet joint index
    flange: int  # pybullet link index of the flange


@pytest.fixture(scope="module")
def arm() -> Iterator[LoadedArm]:
    client = pb.connect(pb.DIRECT)
    with resources.as_file(resources.files("avs_cli.sim").joinpath("pa10.urdf")) as path:
        body = pb.loadURDF(str(path), useFixedBase=True, physicsClientId=client)
    joints, flange = {}, -1
    for j in range(pb.getNumJoints(body, physicsClientId=client)):
        info = pb.getJointInfo(body, j, physicsClientId=client)
        if info[2] == pb.JOINT_REVOLUTE:
            joints[info[1].decode()] = j
        if info[12].decode() == FLANGE_LINK:
            flange = j
    yield LoadedArm(client, body, joints, flange)
    pb.disconnect(physicsClientId=client)


def _kinematics() -> ArmKinematics:
    return ArmKinematics(resources.files("avs_cli.sim").joinpath("pa10.urdf").read_text())


def _flange_pose(arm: LoadedArm, q_rad: np.ndarray) -> np.ndarray:
    client, body, joints, flange = arm
    for name, q in zip(PA10_JOINTS, q_rad):
        pb.resetJointState(body, joints[name], float(q), physicsClientId=client)
    state = pb.getLinkState(body, flange, computeForwardKinematics=True, physicsClientId=client)
    T = np.eye(4)
    T[:3, :3] = np.reshape(pb.getMatrixFromQuaternion(state[5]), (3, 3))
    T[:3, 3] = state[4]
    return T


def test_the_urdf_has_seven_revolute_joints_named_s1_to_w2_base_to_tip(arm: LoadedArm) -> None:
    assert tuple(arm.joints) == PA10_JOINTS


@pytest.mark.parametrize("name", PA10_JOINTS)
def test_joint_limits_are_the_pa10_7c_spec(arm: LoadedArm, name: str) -> None:
    client, body, joints, _ = arm
    info = pb.getJointInfo(body, joints[name], physicsClientId=client)
    lower, upper, effort, speed = info[8:12]
    assert math.degrees(upper) == pytest.approx(SPEC_RANGE_DEG[name], abs=1e-3)
    assert lower == -upper
    assert speed == pytest.approx(SPEC_SPEED_RAD_S[name], abs=1e-5)
    assert effort > 0.0


def test_with_all_joints_zero_the_arm_points_straight_up(arm: LoadedArm) -> None:
    T = _flange_pose(arm, np.zeros(7))
    np.testing.assert_allclose(T[:3, 3], [0.0, 0.0, SPEC_REACH_M], atol=1e-9)
    np.testing.assert_allclose(T[:3, 2], [0.0, 0.0, 1.0], atol=1e-9)


@pytest.mark.parametrize("name", ["S2", "E1", "W1"])
def test_a_positive_pitch_tilts_the_arm_toward_plus_x(arm: LoadedArm, name: str) -> None:
    q = np.zeros(7)
    q[PA10_JOINTS.index(name)] = math.radians(10.0)
    tool_z = _flange_pose(arm, q)[:3, 2]
    assert tool_z[0] > 0.1 and abs(tool_z[1]) < 1e-9


def test_the_start_pose_makes_the_tool_axis_horizontal_along_plus_x(arm: LoadedArm) -> None:
    q = np.radians([0.0, 20.0, 0.0, 40.0, 0.0, 30.0, 0.0])
    np.testing.assert_allclose(_flange_pose(arm, q)[:3, 2], [1.0, 0.0, 0.0], atol=1e-9)


def test_numpy_forward_kinematics_matches_pybullet(arm: LoadedArm) -> None:
    kinematics = _kinematics()
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform(-2.0, 2.0, size=7)
        np.testing.assert_allclose(kinematics.w_T_tip(q), _flange_pose(arm, q), atol=1e-6)
