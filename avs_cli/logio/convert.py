"""A Tick as ROS 2 messages (CDR) and back: the one mapping every ROS-based log format shares.

Topics, per tick, all stamped with ``tick.stamp_ns`` (simulated time):

========================  ===========================  =====================================
topic                     type                         content
========================  ===========================  =====================================
``/camera/image``         sensor_msgs/msg/Image        the grey image the servo saw (mono8)
``/joint_states``         sensor_msgs/msg/JointState   all arm joints [rad, rad/s]
``/tf``                   tf2_msgs/msg/TFMessage       world→camera, world→target
``/avs/step``             avs_msgs/msg/ServoStep       the servo step record
``/truth/step``           avs_msgs/msg/TruthStep       ground truth, exact poses included
========================  ===========================  =====================================

plus one ``/avs/scenario`` (std_msgs/msg/String, the resolved scenario YAML) per log.

CDR comes from the rosbags type store (generated, numpy-backed code): it serialises a 512×512
mono8 image in ~10 µs, so no hand-written CDR is needed; a test checks its bytes against
``mcap_ros2``'s serialiser.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from functools import cache
from typing import Any, Final

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from avs_cli.core.records import ServoStep
from avs_cli.errors import LogError
from avs_cli.logio import msgs
from avs_cli.logio.records import JointState, Tick, TruthStep
from avs_cli.logio.transforms import quaternion_from_rotation

TOPIC_SCENARIO: Final = "/avs/scenario"
TOPIC_IMAGE: Final = "/camera/image"
TOPIC_JOINT_STATES: Final = "/joint_states"
TOPIC_TF: Final = "/tf"
TOPIC_SERVO_STEP: Final = "/avs/step"
TOPIC_TRUTH_STEP: Final = "/truth/step"

#: Message type per topic, in the order a tick's messages are written.
TICK_TOPICS: Final[dict[str, str]] = {
    TOPIC_IMAGE: msgs.IMAGE_TYPE,
    TOPIC_JOINT_STATES: msgs.JOINT_STATE_TYPE,
    TOPIC_TF: msgs.TF_MESSAGE_TYPE,
    TOPIC_SERVO_STEP: msgs.SERVO_STEP_TYPE,
    TOPIC_TRUTH_STEP: msgs.TRUTH_STEP_TYPE,
}
#: Every topic of an avs log and its message type.
TOPICS: Final[dict[str, str]] = {TOPIC_SCENARIO: msgs.STRING_TYPE, **TICK_TOPICS}
#: The topics a Tick is rebuilt from (/tf is for viewers: TruthStep carries the exact poses).
REQUIRED_TICK_TOPICS: Final = frozenset(TICK_TOPICS) - {TOPIC_TF}

WORLD_FRAME: Final = "world"
CAMERA_FRAME: Final = "camera"
TARGET_FRAME: Final = "target"
IMAGE_ENCODING: Final = "mono8"

_NS_PER_S: Final = 1_000_000_000
_INT32_MAX: Final = 2**31 - 1
_AFFINE_SIZE: Final = 4


@cache
def typestore() -> Typestore:
    """The ROS 2 Humble type store with avs_msgs registered (built once; never mutated after)."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    for typename, text in msgs.OWN_MSGS.items():
        store.register(get_types_from_msg(text, typename))
    return store


@cache
def ros1_typestore() -> Typestore:
    """The ROS 1 Noetic type store (Header has ``seq``) with tf2_msgs and avs_msgs registered.

    Its generated definitions and md5sums are the canonical ROS 1 ones (a test checks the
    standard types' md5sums against the values ``rosmsg md5`` prints), so ``rosbag`` accepts them.
    """
    store = get_typestore(Stores.ROS1_NOETIC)
    # Noetic's store lacks tf2_msgs; its one message is this (ROS 1 and ROS 2 agree).
    store.register(get_types_from_msg(msgs.TF_MESSAGE_MSG, msgs.TF_MESSAGE_TYPE))
    for typename, text in msgs.OWN_MSGS.items():
        store.register(get_types_from_msg(text, typename))
    return store


@dataclass(frozen=True)
class Serialized:
    """One message ready for a log: topic, type, CDR bytes and its stamp [ns, simulated]."""

    topic: str
    msgtype: str
    data: bytes | memoryview
    stamp_ns: int


def _time(store: Typestore, stamp_ns: int) -> object:
    if not 0 <= stamp_ns // _NS_PER_S <= _INT32_MAX:
        raise LogError(
            f"stamp {stamp_ns} ns does not fit builtin_interfaces/Time (0 to 2^31 - 1 s)"
        )
    sec, nanosec = divmod(int(stamp_ns), _NS_PER_S)
    return store.types[msgs.TIME_TYPE](sec=sec, nanosec=nanosec)


def _header(store: Typestore, stamp_ns: int, frame_id: str, seq: int | None) -> object:
    header_type = store.types[msgs.HEADER_TYPE]
    if seq is None:
        return header_type(stamp=_time(store, stamp_ns), frame_id=frame_id)
    return header_type(seq=seq, stamp=_time(store, stamp_ns), frame_id=frame_id)


def _flat(array: np.ndarray, dtype: type = np.float64) -> np.ndarray:
    return np.ascontiguousarray(array, dtype=dtype).reshape(-1)


def _pose(name: str, T: np.ndarray) -> np.ndarray:
    T = np.asarray(T, dtype=np.float64)
    if T.shape != (4, 4):
        raise LogError(f"{name} must be a 4x4 homogeneous matrix, got shape {T.shape}")
    return T


def serialize_scenario(scenario_yaml: str, stamp_ns: int) -> Serialized:
    """The /avs/scenario message: the fully resolved scenario YAML."""
    message = typestore().types[msgs.STRING_TYPE](data=scenario_yaml)
    return Serialized(
        TOPIC_SCENARIO,
        msgs.STRING_TYPE,
        typestore().serialize_cdr(message, msgs.STRING_TYPE),
        stamp_ns,
    )


def serialize_tick(tick: Tick) -> list[Serialized]:
    """The messages of one tick as CDR, in ``TICK_TOPICS`` order, all stamped ``tick.stamp_ns``."""
    store = typestore()
    return [
        Serialized(topic, msgtype, store.serialize_cdr(message, msgtype), tick.stamp_ns)
        for topic, msgtype, message in tick_messages(tick, store)
    ]


def serialize_step(topic: str, tick: Tick, step: ServoStep) -> Serialized:
    """``step`` as an avs_msgs/msg/ServoStep (CDR) on ``topic``, with ``tick``'s stamp, joint
    names and units: how a re-run's steps go next to the recorded ``/avs/step``."""
    store = typestore()
    message = servo_step_message(dataclasses.replace(tick, servo=step), store)
    data = store.serialize_cdr(message, msgs.SERVO_STEP_TYPE)
    return Serialized(topic, msgs.SERVO_STEP_TYPE, data, tick.stamp_ns)


def tick_messages(
    tick: Tick, store: Typestore, seq: int | None = None
) -> list[tuple[str, str, object]]:
    """(topic, type, message object) of one tick, in ``TICK_TOPICS`` order.

    ``store`` is :func:`typestore` (ROS 2) or :func:`ros1_typestore`; for ROS 1 pass ``seq``,
    the headers' sequence number (ROS 2 headers have none).
    """
    types = store.types
    stamp = tick.stamp_ns

    def header(frame_id: str) -> object:
        return _header(store, stamp, frame_id, seq)
    image = np.asarray(tick.image)
    if image.ndim != 2 or image.dtype != np.uint8:
        raise LogError(f"tick image must be a 2-D uint8 array, got {image.ndim}-D {image.dtype}")
    height, width = image.shape
    image_msg = types[msgs.IMAGE_TYPE](
        header=header(CAMERA_FRAME),
        height=height,
        width=width,
        encoding=IMAGE_ENCODING,
        is_bigendian=0,
        step=width,
        data=_flat(image, np.uint8),
    )

    joints = tick.joints
    joint_msg = types[msgs.JOINT_STATE_TYPE](
        header=header(""),
        name=list(joints.names),
        position=_flat(joints.position_rad),
        velocity=_flat(joints.velocity_rad_s),
        effort=np.zeros(0, dtype=np.float64),
    )

    w_T_c = _pose("w_T_c", tick.w_T_c)
    w_T_t = _pose("w_T_t", tick.w_T_t)
    tf_msg = types[msgs.TF_MESSAGE_TYPE](
        transforms=[
            _transform(types, header(WORLD_FRAME), CAMERA_FRAME, w_T_c),
            _transform(types, header(WORLD_FRAME), TARGET_FRAME, w_T_t),
        ]
    )

    step_msg = servo_step_message(tick, store, seq)

    truth = tick.truth
    truth_msg = types[msgs.TRUTH_STEP_TYPE](
        header=header(CAMERA_FRAME),
        step=truth.step,
        points_true=_flat(truth.points_true),
        j_a_true=_flat(truth.J_a_true),
        j_x_true=_flat(truth.J_x_true),
        w_t_c=_flat(w_T_c),
        w_t_t=_flat(w_T_t),
    )

    messages = (image_msg, joint_msg, tf_msg, step_msg, truth_msg)
    return [
        (topic, msgtype, message)
        for (topic, msgtype), message in zip(TICK_TOPICS.items(), messages, strict=True)
    ]


def servo_step_message(tick: Tick, store: Typestore, seq: int | None = None) -> object:
    """The avs_msgs/msg/ServoStep message object of ``tick.servo`` (see :func:`tick_messages`)."""
    types = store.types
    servo = tick.servo
    n_joints = len(tick.controlled_joints)
    J_a_hat = np.asarray(servo.J_a_hat, dtype=np.float64)
    J_x_hat = np.asarray(servo.J_x_hat, dtype=np.float64)
    for name, value in (("affine", servo.affine), ("affine_desired", servo.affine_desired)):
        if np.size(value) != _AFFINE_SIZE:
            raise LogError(f"servo.{name} must have 4 elements, got {np.size(value)}")
    for name, matrix in (("J_a_hat", J_a_hat), ("J_x_hat", J_x_hat)):
        if matrix.ndim != 2 or matrix.shape[1] != n_joints:
            raise LogError(
                f"servo.{name} must be 2-D with {n_joints} columns (controlled joints),"
                f" got shape {matrix.shape}"
            )
    step_msg = types[msgs.SERVO_STEP_TYPE](
        header=_header(store, tick.stamp_ns, CAMERA_FRAME, seq),
        step=servo.step,
        joint_names=list(tick.controlled_joints),
        joint_unit=tick.joint_unit,
        angle_unit=tick.angle_unit,
        points=_flat(servo.points),
        points_desired=_flat(servo.points_desired),
        affine=_flat(servo.affine),
        affine_desired=_flat(servo.affine_desired),
        affine_valid=bool(servo.affine_valid),
        rows_j_a=J_a_hat.shape[0],
        j_a_hat=_flat(J_a_hat),
        rows_j_x=J_x_hat.shape[0],
        j_x_hat=_flat(J_x_hat),
        command=_flat(servo.command),
        command_applied=_flat(servo.command_applied),
        tracker_scores=_flat(servo.tracker_scores),
        tracker_lost=_flat(servo.tracker_lost, np.bool_),
        estimator_skipped=bool(servo.estimator_skipped),
    )
    return step_msg


def _transform(
    types: Mapping[str, Any], header: object, child_frame: str, w_T_x: np.ndarray
) -> object:
    x, y, z, w = quaternion_from_rotation(w_T_x[:3, :3])
    tx, ty, tz = w_T_x[:3, 3]
    return types[msgs.TRANSFORM_STAMPED_TYPE](
        header=header,
        child_frame_id=child_frame,
        transform=types[msgs.TRANSFORM_TYPE](
            translation=types[msgs.VECTOR3_TYPE](x=float(tx), y=float(ty), z=float(tz)),
            rotation=types[msgs.QUATERNION_TYPE](x=float(x), y=float(y), z=float(z), w=float(w)),
        ),
    )


def deserialize(data: bytes | memoryview, msgtype: str) -> object:
    """A message object (rosbags dataclass) from CDR bytes; LogError if they don't decode."""
    try:
        return typestore().deserialize_cdr(data, msgtype)
    except Exception as error:  # rosbags raises plain struct/index/value errors on bad bytes
        raise LogError(f"cannot decode a {msgtype} message: {error}") from error


def _reshape(name: str, values: np.ndarray, columns: int) -> np.ndarray:
    if columns == 0 or values.size % columns:
        raise LogError(f"{name} has {values.size} values, not a multiple of {columns} columns")
    return values.reshape(-1, columns)


def tick_from_messages(stamp_ns: int, decoded: Mapping[str, Any]) -> Tick:
    """Rebuild the Tick stamped ``stamp_ns`` from its decoded messages, keyed by topic.

    Arrays are views on the message bytes (read-only), not copies.
    """
    image_msg = decoded[TOPIC_IMAGE]
    joint_msg = decoded[TOPIC_JOINT_STATES]
    step_msg = decoded[TOPIC_SERVO_STEP]
    truth_msg = decoded[TOPIC_TRUTH_STEP]
    if image_msg.encoding != IMAGE_ENCODING or image_msg.step != image_msg.width:
        raise LogError(
            f"image at {stamp_ns} ns is {image_msg.encoding} with step {image_msg.step};"
            f" expected {IMAGE_ENCODING} with step = width"
        )
    if step_msg.step != truth_msg.step:
        raise LogError(
            f"servo step {step_msg.step} and truth step {truth_msg.step} share stamp {stamp_ns} ns"
        )
    servo = servo_step_from_message(step_msg)
    n_joints = len(step_msg.joint_names)
    s = step_msg
    t = truth_msg
    truth = TruthStep(
        step=int(t.step),
        points_true=_reshape("points_true", t.points_true, 2),
        J_a_true=_reshape("j_a_true", t.j_a_true, n_joints),
        J_x_true=_reshape("j_x_true", t.j_x_true, n_joints),
    )
    return Tick(
        stamp_ns=stamp_ns,
        image=image_msg.data.reshape(image_msg.height, image_msg.width),
        joints=JointState(
            names=tuple(joint_msg.name),
            position_rad=joint_msg.position,
            velocity_rad_s=joint_msg.velocity,
        ),
        w_T_c=t.w_t_c.reshape(4, 4),
        w_T_t=t.w_t_t.reshape(4, 4),
        servo=servo,
        truth=truth,
        controlled_joints=tuple(s.joint_names),
        joint_unit=s.joint_unit,
        angle_unit=s.angle_unit,
    )


def servo_step_from_message(message: Any) -> ServoStep:
    """The ServoStep record of a decoded avs_msgs/msg/ServoStep message (arrays are views)."""
    s = message
    n_joints = len(s.joint_names)
    return ServoStep(
        step=int(s.step),
        points=_reshape("points", s.points, 2),
        points_desired=_reshape("points_desired", s.points_desired, 2),
        affine=s.affine,
        affine_desired=s.affine_desired,
        affine_valid=bool(s.affine_valid),
        J_a_hat=_reshape("j_a_hat", s.j_a_hat, n_joints),
        J_x_hat=_reshape("j_x_hat", s.j_x_hat, n_joints),
        command=s.command,
        command_applied=s.command_applied,
        tracker_scores=s.tracker_scores,
        tracker_lost=s.tracker_lost,
        estimator_skipped=bool(s.estimator_skipped),
    )
