"""The direct serialisation (logio.wire) writes exactly the bytes the rosbags type stores write
for the same messages: ROS 2 CDR and ROS 1, known answers and random ticks."""

from __future__ import annotations

import dataclasses
import struct

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from logio_factories import build_tick, synthetic_scene

from avs_cli.core.records import ServoStep
from avs_cli.geometry import quaternion_from_rotation, quaternion_from_rows
from avs_cli.logio import wire
from avs_cli.logio.convert import (
    TICK_TOPICS,
    TOPIC_FAULTS,
    ros1_typestore,
    serialize_step,
    serialize_tick,
    servo_step_message,
    tick_messages,
    typestore,
)
from avs_cli.logio.records import FaultState, FrameTransform, JointState, Scene, Tick

DIALECTS = {"cdr": wire.CDR, "ros1": wire.ROS1}


def reference_bytes(tick: Tick, scene: Scene | None, dialect: wire.Dialect, seq: int) -> list[tuple[str, bytes]]:
    """(topic, bytes) of the tick's message objects serialised by the type store."""
    if dialect is wire.CDR:
        store = typestore()
        return [
            (topic, bytes(store.serialize_cdr(message, msgtype)))
            for topic, msgtype, message in tick_messages(tick, store, scene=scene)
        ]
    store = ros1_typestore()
    return [
        (topic, bytes(store.serialize_ros1(message, msgtype)))
        for topic, msgtype, message in tick_messages(tick, store, seq=seq, scene=scene)
    ]


def assert_same_bytes(tick: Tick, scene: Scene | None, dialect: wire.Dialect, seq: int = 0) -> None:
    direct = [(m.topic, bytes(m.data)) for m in serialize_tick(tick, scene, dialect, seq=seq)]
    expected = reference_bytes(tick, scene, dialect, seq)
    assert [topic for topic, _ in direct] == [topic for topic, _ in expected]
    for (topic, got), (_, want) in zip(direct, expected, strict=True):
        assert got == want, f"{dialect.name} {topic}"


# -- known answers -------------------------------------------------------------------------


def test_a_joint_state_in_cdr_is_the_hand_written_bytes() -> None:
    data = wire.joint_state(wire.CDR, wire.time_bytes(1, 2), ("a",), np.array([1.0]), np.zeros(0))
    expected = (
        b"\x00\x01\x00\x00"  # encapsulation: little-endian plain CDR
        + struct.pack("<iI", 1, 2)  # stamp
        + struct.pack("<I", 1) + b"\x00"  # frame_id "" (length with the NUL)
        + b"\x00" * 3  # to 4
        + struct.pack("<I", 1) + struct.pack("<I", 2) + b"a\x00"  # name: ["a"]
        + b"\x00" * 2  # to 4
        + struct.pack("<I", 1) + struct.pack("<d", 1.0)  # position (already at 8)
        + struct.pack("<I", 0)  # velocity: empty, so no padding to 8
        + struct.pack("<I", 0)  # effort
    )
    assert data == expected
    message = typestore().types["sensor_msgs/msg/JointState"](
        header=typestore().types["std_msgs/msg/Header"](
            stamp=typestore().types["builtin_interfaces/msg/Time"](sec=1, nanosec=2), frame_id=""
        ),
        name=["a"], position=np.array([1.0]), velocity=np.zeros(0), effort=np.zeros(0),
    )
    assert bytes(typestore().serialize_cdr(message, "sensor_msgs/msg/JointState")) == expected


def test_a_joint_state_in_ros1_is_the_hand_written_bytes() -> None:
    header = wire.header_bytes(wire.ROS1, 7, wire.time_bytes(1, 2))
    data = wire.joint_state(wire.ROS1, header, ("a",), np.array([1.0]), np.zeros(0))
    expected = (
        struct.pack("<III", 7, 1, 2)  # seq, stamp
        + struct.pack("<I", 0)  # frame_id "" (no NUL in ROS 1)
        + struct.pack("<II", 1, 1) + b"a"  # name: ["a"]
        + struct.pack("<I", 1) + struct.pack("<d", 1.0)  # position, no alignment
        + struct.pack("<II", 0, 0)  # velocity, effort
    )
    assert data == expected


def test_an_image_is_the_fixed_fields_then_the_pixels_unchanged() -> None:
    pixels = np.arange(6, dtype=np.uint8).reshape(2, 3)
    data = wire.image(wire.CDR, wire.time_bytes(5, 6), "cam", pixels, "mono8")
    expected = (
        b"\x00\x01\x00\x00" + struct.pack("<iI", 5, 6) + struct.pack("<I", 4) + b"cam\x00"
        + struct.pack("<II", 2, 3) + struct.pack("<I", 6) + b"mono8\x00"
        + b"\x00"  # is_bigendian
        + b"\x00"  # to 4
        + struct.pack("<I", 3) + struct.pack("<I", 6) + bytes(range(6))
    )
    assert data == expected


def test_the_quaternion_of_rows_is_the_rotations_quaternion_bit_for_bit() -> None:
    rng = np.random.default_rng(3)
    for R in (np.eye(3), np.diag([1.0, -1.0, -1.0]), np.diag([-1.0, 1.0, -1.0]), np.diag([-1.0, -1.0, 1.0])):
        assert quaternion_from_rows(R.tolist()) == tuple(quaternion_from_rotation(R))
    for _ in range(200):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        R = q * np.sign(np.linalg.det(q))
        T = np.eye(4)
        T[:3, :3] = R
        assert quaternion_from_rows(T.tolist()) == tuple(quaternion_from_rotation(R))


# -- whole ticks against the type stores -------------------------------------------------


def with_links(tick: Tick, rng: np.random.Generator, count: int = 3) -> Tick:
    links = []
    for i in range(count):
        q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        T = np.eye(4)
        T[:3, :3] = q * np.sign(np.linalg.det(q))
        T[:3, 3] = rng.normal(size=3)
        links.append(FrameTransform(f"l{i}", f"l{i + 1}", T))
    return dataclasses.replace(tick, transforms=tuple(links))


@pytest.mark.parametrize("dialect", DIALECTS.values(), ids=DIALECTS.keys())
def test_every_message_of_a_tick_with_a_scene_is_the_type_stores_bytes(dialect) -> None:
    rng = np.random.default_rng(11)
    for k in range(4):
        tick = with_links(build_tick(k, rng), rng)
        scene = synthetic_scene(tick.image.shape)
        assert_same_bytes(tick, scene, dialect, seq=k)
    assert [topic for topic, _ in reference_bytes(tick, scene, dialect, 0)] == list(TICK_TOPICS)


@pytest.mark.parametrize("dialect", DIALECTS.values(), ids=DIALECTS.keys())
def test_a_tick_without_a_scene_links_or_templates_is_the_type_stores_bytes(dialect) -> None:
    rng = np.random.default_rng(12)
    tick = build_tick(1, rng)
    assert_same_bytes(tick, None, dialect, seq=1)
    assert_same_bytes(tick, Scene(template_px=0), dialect, seq=2)


@pytest.mark.parametrize("dialect", DIALECTS.values(), ids=DIALECTS.keys())
def test_a_ticks_faults_are_the_type_stores_bytes(dialect) -> None:
    rng = np.random.default_rng(13)
    faults = FaultState(
        step=3, active=("occlusion[0]", "lighting[2]"), level=(1.0, 0.25), image_age_ticks=2,
        frame_repeated=True, occluded_markers=(1, 3),
    )
    skipped = FaultState(step=5, active=("drop_frames[1]",), level=(1.0,), image_age_ticks=1, frame_skipped=True)
    for state in (faults, FaultState(step=4), skipped):
        tick = dataclasses.replace(build_tick(3, rng), faults=state)
        assert_same_bytes(tick, synthetic_scene(tick.image.shape), dialect, seq=3)
        assert serialize_tick(tick, None, dialect)[-1].topic == TOPIC_FAULTS


@pytest.mark.parametrize("dialect", DIALECTS.values(), ids=DIALECTS.keys())
def test_an_extra_servo_step_is_the_type_stores_bytes(dialect) -> None:
    rng = np.random.default_rng(14)
    tick = build_tick(2, rng)
    step = dataclasses.replace(
        tick.servo, skip_reason="lost", safe_stop_reason="diverged", shear=0.5, aspect=-0.25,
        tracker_status=np.array([0, 1, 2, 3], np.uint8), points_used=3,
    )
    got = serialize_step("/reprocess/step", tick, step, dialect, seq=9).data
    if dialect is wire.CDR:
        store = typestore()
        message = servo_step_message(dataclasses.replace(tick, servo=step), store)
        want = store.serialize_cdr(message, "avs_msgs/msg/ServoStep")
    else:
        store = ros1_typestore()
        message = servo_step_message(dataclasses.replace(tick, servo=step), store, seq=9)
        want = store.serialize_ros1(message, "avs_msgs/msg/ServoStep")
    assert bytes(got) == bytes(want)


# -- property: random ticks ----------------------------------------------------------------

_names = st.text(min_size=0, max_size=10)
_finite = st.floats(allow_nan=False, allow_infinity=False, width=64)


@st.composite
def random_ticks(draw: st.DrawFn) -> tuple[Tick, Scene | None, int]:
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    n_points = draw(st.integers(0, 6))
    n_joints = draw(st.integers(1, 7))
    shape = (draw(st.integers(1, 9)), draw(st.integers(1, 9)))
    joints = tuple(draw(st.lists(_names, min_size=n_joints, max_size=n_joints)))
    stamp_ns = draw(st.integers(0, (2**31 - 1) * 1_000_000_000 + 999_999_999))
    scale = 10.0 ** draw(st.integers(-3, 6))
    servo = ServoStep(
        step=draw(st.integers(0, 2**32 - 1)),
        points=rng.normal(scale=scale, size=(n_points, 2)),
        points_desired=rng.normal(scale=scale, size=(n_points, 2)),
        affine=rng.normal(size=4),
        affine_desired=np.array([0.0, 0.0, 1.0, 0.0]),
        affine_valid=draw(st.booleans()),
        J_a_hat=rng.normal(size=(4, n_joints)),
        J_x_hat=rng.normal(size=(2 * n_points, n_joints)),
        command=rng.normal(size=n_joints),
        command_applied=rng.normal(size=n_joints),
        tracker_scores=rng.uniform(0, 30, n_points),
        tracker_lost=rng.uniform(size=n_points) < 0.5,
        estimator_skipped=draw(st.booleans()),
        tracker_status=rng.integers(0, 4, n_points).astype(np.uint8),
        points_used=draw(st.integers(0, 2**32 - 1)),
        skip_reason=draw(_names),
        safe_stop_reason=draw(_names),
        shear=draw(_finite),
        aspect=draw(_finite),
        null_share=draw(_finite),
    )
    base = build_tick(0, rng, shape=shape, n_points=max(n_points, 1))
    tick = dataclasses.replace(
        base,
        stamp_ns=stamp_ns,
        image=rng.integers(0, 256, size=shape, dtype=np.uint8),
        joints=JointState(joints, rng.normal(size=n_joints), rng.normal(size=draw(st.integers(0, n_joints)))),
        servo=servo,
        truth=dataclasses.replace(
            base.truth,
            points_true=rng.normal(size=(n_points, 2)),
            J_a_true=rng.normal(size=(4, n_joints)),
            J_x_true=rng.normal(size=(2 * n_points, n_joints)),
        ),
        controlled_joints=joints,
        joint_unit=draw(st.sampled_from(("deg", "rad"))),
        angle_unit=draw(st.sampled_from(("deg", "rad"))),
    )
    tick = with_links(tick, rng, draw(st.integers(0, 9)))
    if draw(st.booleans()):
        tick = dataclasses.replace(tick, w_T_c=with_links(tick, rng, 1).transforms[0].parent_T_child)
    scene = draw(
        st.sampled_from((None, "camera", "boxes")).map(
            lambda kind: None if kind is None else synthetic_scene(shape, template_px=0 if kind == "camera" else 7)
        )
    )
    return tick, scene, draw(st.integers(0, 2**32 - 1))


@settings(max_examples=60, deadline=None)
@given(random_ticks())
def test_random_ticks_are_the_type_stores_bytes_in_cdr(case) -> None:
    tick, scene, _ = case
    assert_same_bytes(tick, scene, wire.CDR)


@settings(max_examples=60, deadline=None)
@given(random_ticks())
def test_random_ticks_are_the_type_stores_bytes_in_ros1(case) -> None:
    tick, scene, seq = case
    assert_same_bytes(tick, scene, wire.ROS1, seq=seq)



def test_the_overlay_type_constants_are_the_definitions_constants() -> None:
    from avs_cli.logio import convert

    for store in (typestore(), ros1_typestore()):
        marker = store.types["visualization_msgs/msg/ImageMarker"]
        points = store.types["foxglove_msgs/msg/PointsAnnotation"]
        assert (convert.IMAGE_MARKER_ADD, convert.IMAGE_MARKER_POINTS, convert.IMAGE_MARKER_LINE_LIST) == (
            marker.ADD, marker.POINTS, marker.LINE_LIST
        )
        assert (convert.ANNOTATION_POINTS, convert.ANNOTATION_LINE_LIST) == (points.POINTS, points.LINE_LIST)
