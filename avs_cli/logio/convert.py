"""A Tick as ROS 2 messages (CDR) and back: the one mapping every ROS-based log format shares.

Topics, per tick, all stamped with ``tick.stamp_ns`` (simulated time), in this order:

==================================  ===================================  ================================
topic                               type                                 content
==================================  ===================================  ================================
``/camera/image``                   sensor_msgs/msg/Image                the grey image the servo saw
``/camera/camera_info``             sensor_msgs/msg/CameraInfo           the true K and size (viewers)
``/joint_states``                   sensor_msgs/msg/JointState           all arm joints [rad, rad/s]
``/tf``                             tf2_msgs/msg/TFMessage               the arm's links, world→target
``/camera/image/markers/tracked``   visualization_msgs/msg/ImageMarker   tracked points (POINTS)
``/camera/image/markers/desired``   visualization_msgs/msg/ImageMarker   desired points (POINTS)
``/camera/image/markers/templates`` visualization_msgs/msg/ImageMarker   template boxes (LINE_LIST)
``/camera/image/annotations``       foxglove_msgs/msg/ImageAnnotations   all three, for Foxglove
``/avs/step``                       avs_msgs/msg/ServoStep               the servo step record
``/truth/step``                     avs_msgs/msg/TruthStep               ground truth, exact poses
==================================  ===================================  ================================

and once per log, at the first tick's stamp (latched / transient local in the bags):
``/avs/scenario`` (std_msgs/msg/String, the resolved scenario YAML), ``/tf_static``
(tf2_msgs/msg/TFMessage: world→base_link, flange→camera_link→camera_optical_frame) and
``/robot_description`` (std_msgs/msg/String, the URDF). CameraInfo, /tf_static and
/robot_description come from the :class:`~avs_cli.logio.records.Scene` the sink is given.

Frames after REP 103/105: ``world``; ``base_link`` and the URDF's links to ``flange``;
``camera_link`` (x forward, y left, z up) and ``camera_optical_frame`` (x right, y down, z
forward: the image's frame); ``target``. A tick without link transforms (a log written
without the arm) puts world→camera_optical_frame on /tf directly. Overlay coordinates follow
Foxglove's convention, the top-left corner of the top-left pixel at (0, 0): an image point
(column, row) of ours (pixel centres at integers) is drawn at (column + 0.5, row + 0.5).

A tick's messages are written straight from the numbers by :mod:`.wire` (CDR for MCAP and
ROS 2 bags, ROS 1 serialisation for ROS 1 bags), with templates compiled once per log: the
type stores' generic serialisers spend most of a tick building message objects. The message
objects of :func:`tick_messages` stay as the reference: tests check that the type stores'
bytes for them equal :func:`serialize_tick`'s, and every message of a log against
``mcap_ros2``'s serialiser.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from functools import cache, lru_cache
from typing import TYPE_CHECKING, Any, Final, NamedTuple

import numpy as np
from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

from avs_cli.core.records import ServoStep
from avs_cli.errors import LogError
from avs_cli.geometry import quaternion_from_rotation
from avs_cli.logio import msgs, unwire, wire
from avs_cli.logio.records import CameraModel, FrameTransform, JointState, Scene, Tick, TruthStep

if TYPE_CHECKING:  # the type stores' message objects (generated dataclasses)
    from rosbags.typesys.store import Msg

TOPIC_SCENARIO: Final = "/avs/scenario"
TOPIC_TF_STATIC: Final = "/tf_static"
TOPIC_ROBOT_DESCRIPTION: Final = "/robot_description"
TOPIC_IMAGE: Final = "/camera/image"
TOPIC_CAMERA_INFO: Final = "/camera/camera_info"
TOPIC_JOINT_STATES: Final = "/joint_states"
TOPIC_TF: Final = "/tf"
TOPIC_MARKERS_TRACKED: Final = "/camera/image/markers/tracked"
TOPIC_MARKERS_DESIRED: Final = "/camera/image/markers/desired"
TOPIC_MARKERS_TEMPLATES: Final = "/camera/image/markers/templates"
TOPIC_ANNOTATIONS: Final = "/camera/image/annotations"
TOPIC_SERVO_STEP: Final = "/avs/step"
TOPIC_TRUTH_STEP: Final = "/truth/step"
#: What the fault layer injected at a tick; written only by runs whose scenario has faults.
TOPIC_FAULTS: Final = "/faults/active"

#: Message type per topic, in the order a tick's messages are written (/truth/step last of
#: the tick topics: a reader has the whole tick when it arrives).
TICK_TOPICS: Final[dict[str, str]] = {
    TOPIC_IMAGE: msgs.IMAGE_TYPE,
    TOPIC_CAMERA_INFO: msgs.CAMERA_INFO_TYPE,
    TOPIC_JOINT_STATES: msgs.JOINT_STATE_TYPE,
    TOPIC_TF: msgs.TF_MESSAGE_TYPE,
    TOPIC_MARKERS_TRACKED: msgs.IMAGE_MARKER_TYPE,
    TOPIC_MARKERS_DESIRED: msgs.IMAGE_MARKER_TYPE,
    TOPIC_MARKERS_TEMPLATES: msgs.IMAGE_MARKER_TYPE,
    TOPIC_ANNOTATIONS: msgs.FOXGLOVE_IMAGE_ANNOTATIONS_TYPE,
    TOPIC_SERVO_STEP: msgs.SERVO_STEP_TYPE,
    TOPIC_TRUTH_STEP: msgs.TRUTH_STEP_TYPE,
}
#: Topics written once per log, at the first tick's stamp (latched / transient local).
ONCE_TOPICS: Final[dict[str, str]] = {
    TOPIC_SCENARIO: msgs.STRING_TYPE,
    TOPIC_TF_STATIC: msgs.TF_MESSAGE_TYPE,
    TOPIC_ROBOT_DESCRIPTION: msgs.STRING_TYPE,
}
#: Every topic of an avs log and its message type.
TOPICS: Final[dict[str, str]] = {**ONCE_TOPICS, **TICK_TOPICS}
#: The topics a Tick is rebuilt from (the rest is for viewers: TruthStep carries the exact
#: poses, ServoStep the points the overlays draw).
REQUIRED_TICK_TOPICS: Final = frozenset(
    {TOPIC_IMAGE, TOPIC_JOINT_STATES, TOPIC_SERVO_STEP, TOPIC_TRUTH_STEP}
)
#: Once-per-log topics only a sink given a Scene writes (connected only then). CameraInfo is
#: connected in every log, with or without a Scene, so that its channel comes in the same
#: place among the tick topics whoever writes it (a copy of a recorded log included).
SCENE_TOPICS: Final = frozenset({TOPIC_TF_STATIC, TOPIC_ROBOT_DESCRIPTION})

WORLD_FRAME: Final = "world"
BASE_FRAME: Final = "base_link"
CAMERA_LINK_FRAME: Final = "camera_link"
CAMERA_FRAME: Final = "camera_optical_frame"
TARGET_FRAME: Final = "target"
IMAGE_ENCODING: Final = "mono8"
#: camera_link_R_camera_optical_frame: optical z = link x, optical x = -link y, optical
#: y = -link z (REP 103's rpy (-pi/2, 0, -pi/2)).
LINK_R_OPTICAL: Final = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])
#: Overlay styling: RGBA in [0, 1], sizes [px].
COLOR_TRACKED: Final = (0.1, 0.9, 0.1, 1.0)
COLOR_LOST: Final = (1.0, 0.5, 0.0, 1.0)
COLOR_DESIRED: Final = (0.9, 0.1, 0.1, 1.0)
COLOR_TEMPLATE: Final = (1.0, 0.85, 0.0, 1.0)
POINT_SIZE_PX: Final = 5.0
DESIRED_DIAMETER_PX: Final = 9.0
LINE_THICKNESS_PX: Final = 1.0
#: Our (column, row), pixel centres at integers → overlay coordinates (corner origin).
PIXEL_CORNER_OFFSET: Final = 0.5
#: ImageMarker.type, ImageMarker.action and PointsAnnotation.type constants (see the message
#: definitions; a test checks them against the type store's).
IMAGE_MARKER_ADD: Final = 0
IMAGE_MARKER_POINTS: Final = 4
IMAGE_MARKER_LINE_LIST: Final = 2
ANNOTATION_POINTS: Final = 1
ANNOTATION_LINE_LIST: Final = 4
#: ImageMarker namespace (ns) per overlay topic.
MARKER_NAMESPACES: Final = {
    TOPIC_MARKERS_TRACKED: "tracked",
    TOPIC_MARKERS_DESIRED: "desired",
    TOPIC_MARKERS_TEMPLATES: "templates",
}

_NS_PER_S: Final = 1_000_000_000
_INT32_MAX: Final = 2**31 - 1
_AFFINE_SIZE: Final = 4


@cache
def typestore() -> Typestore:
    """The type store of every type an avs log uses (:data:`~.msgs.LOG_MSGS`; built once,
    never mutated after). Its standard types have the field definitions and RIHS01 hashes of
    ROS 2 Humble's (a test compares them), but it is built from their ~25 definitions in ~50
    ms, where importing Humble's whole store of 150 types takes 0.1-0.3 s at every run's start."""
    store = get_typestore(Stores.EMPTY)
    types: dict = {}
    for typename, text in msgs.LOG_MSGS.items():
        types.update(get_types_from_msg(text, typename))
    store.register(types)
    return store


@cache
def humble_typestore() -> Typestore:
    """ROS 2 Humble's whole type store with foxglove_msgs and avs_msgs registered: decodes a
    standard type that no avs log uses (:func:`deserialize`)."""
    store = get_typestore(Stores.ROS2_HUMBLE)
    for typename, text in {**msgs.FOXGLOVE_MSGS, **msgs.OWN_MSGS}.items():
        store.register(get_types_from_msg(text, typename))
    return store


def _ros1_text(text: str) -> str:
    """A ROS 2 definition in ROS 1's spelling (the primitive ``time`` for stamps)."""
    return text.replace("builtin_interfaces/Time", "time")


@cache
def ros1_typestore() -> Typestore:
    """The ROS 1 Noetic type store (Header has ``seq``) with tf2_msgs and avs_msgs registered.

    Its generated definitions and md5sums are the canonical ROS 1 ones (a test checks the
    standard types' md5sums against the values ``rosmsg md5`` prints), so ``rosbag`` accepts them.
    """
    store = get_typestore(Stores.ROS1_NOETIC)
    # Noetic's store lacks tf2_msgs; its one message is this (ROS 1 and ROS 2 agree).
    store.register(get_types_from_msg(msgs.TF_MESSAGE_MSG, msgs.TF_MESSAGE_TYPE))
    # foxglove_msgs' ROS 1 definitions are the ROS 2 ones with ``time`` stamps.
    for typename, text in msgs.FOXGLOVE_MSGS.items():
        store.register(get_types_from_msg(_ros1_text(text), typename))
    for typename, text in msgs.OWN_MSGS.items():
        store.register(get_types_from_msg(text, typename))
    return store


class Serialized(NamedTuple):
    """One message ready for a log: topic, type, its bytes (CDR, or ROS 1 in ROS 1 bags) and
    its stamp [ns, simulated]. A NamedTuple: a tick makes ten of them, a frozen dataclass costs
    ~3 µs each to build."""

    topic: str
    msgtype: str
    data: bytes | memoryview
    stamp_ns: int


def _sec_nanosec(stamp_ns: int) -> tuple[int, int]:
    """(sec, nanosec) of ``stamp_ns``; LogError if it does not fit builtin_interfaces/Time."""
    if not 0 <= stamp_ns // _NS_PER_S <= _INT32_MAX:
        raise LogError(
            f"stamp {stamp_ns} ns does not fit builtin_interfaces/Time (0 to 2^31 - 1 s)"
        )
    sec, nanosec = divmod(int(stamp_ns), _NS_PER_S)
    return sec, nanosec


def _time(store: Typestore, stamp_ns: int) -> Msg:
    sec, nanosec = _sec_nanosec(stamp_ns)
    return store.types[msgs.TIME_TYPE](sec=sec, nanosec=nanosec)


def _header(store: Typestore, stamp_ns: int, frame_id: str, seq: int | None) -> Msg:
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


def serialize_tick(
    tick: Tick, scene: Scene | None = None, dialect: wire.Dialect = wire.CDR, seq: int = 0
) -> list[Serialized]:
    """The messages of one tick in ``TICK_TOPICS`` order, all stamped ``tick.stamp_ns``: CDR
    (``wire.CDR``) or ROS 1 (``wire.ROS1``, whose headers carry ``seq``), written by
    :mod:`.wire`; the same bytes as the type store's for :func:`tick_messages`' objects.
    Without a ``scene`` (or a camera in it) there is no CameraInfo."""
    stamp_ns = tick.stamp_ns
    stamp = wire.time_bytes(*_sec_nanosec(stamp_ns))
    header = wire.header_bytes(dialect, seq, stamp)
    image = _checked_image(tick)
    w_T_c = _pose("w_T_c", tick.w_T_c)
    w_T_t = _pose("w_T_t", tick.w_T_t)
    J_a_hat, J_x_hat = _checked_jacobians(tick)
    out = [
        Serialized(
            TOPIC_IMAGE, msgs.IMAGE_TYPE,
            wire.image(dialect, header, CAMERA_FRAME, image, IMAGE_ENCODING), stamp_ns,
        )
    ]
    if scene is not None and scene.camera is not None:
        camera = _checked_camera(scene.camera, image.shape)
        info = wire.camera_info(dialect, header, CAMERA_FRAME, camera.height_px, camera.width_px, _K(camera))
        out.append(Serialized(TOPIC_CAMERA_INFO, msgs.CAMERA_INFO_TYPE, info, stamp_ns))
    joints = tick.joints
    out.append(Serialized(
        TOPIC_JOINT_STATES, msgs.JOINT_STATE_TYPE,
        wire.joint_state(dialect, header, tuple(joints.names), joints.position_rad, joints.velocity_rad_s),
        stamp_ns,
    ))
    tf = wire.tf_message(dialect, header, tf_transforms(tick))
    out.append(Serialized(TOPIC_TF, msgs.TF_MESSAGE_TYPE, tf, stamp_ns))
    out += _overlay_wire(tick, scene.template_px if scene is not None else 0, dialect, header, stamp)
    servo = wire.servo_step(
        dialect, header, CAMERA_FRAME, tick.servo, tuple(tick.controlled_joints), tick.joint_unit,
        tick.angle_unit, J_a_hat, J_x_hat,
    )
    out.append(Serialized(TOPIC_SERVO_STEP, msgs.SERVO_STEP_TYPE, servo, stamp_ns))
    truth = wire.truth_step(dialect, header, CAMERA_FRAME, tick.truth, w_T_c, w_T_t)
    out.append(Serialized(TOPIC_TRUTH_STEP, msgs.TRUTH_STEP_TYPE, truth, stamp_ns))
    if tick.faults is not None:
        faults = wire.fault_state(dialect, header, CAMERA_FRAME, tick.faults)
        out.append(Serialized(TOPIC_FAULTS, msgs.FAULT_STATE_TYPE, faults, stamp_ns))
    return out


@lru_cache(maxsize=8)
def _K(camera: CameraModel) -> tuple[float, ...]:
    """``camera.K`` as nine floats, row-major (once per camera: a log has one)."""
    return tuple(np.asarray(camera.K, dtype=np.float64).reshape(-1).tolist())


def _checked_image(tick: Tick) -> np.ndarray:
    image = np.asarray(tick.image)
    if image.ndim != 2 or image.dtype != np.uint8:
        raise LogError(f"tick image must be a 2-D uint8 array, got {image.ndim}-D {image.dtype}")
    return image


def _checked_camera(camera: CameraModel, shape: tuple[int, ...]) -> CameraModel:
    height, width = shape
    if (camera.height_px, camera.width_px) != (height, width):
        raise LogError(
            f"camera model is {camera.width_px}x{camera.height_px} px, the image {width}x{height}"
        )
    return camera


def _checked_jacobians(tick: Tick) -> tuple[np.ndarray, np.ndarray]:
    """The servo step's Ĵ_a and Ĵ_x as float64 matrices; LogError unless both are 2-D with one
    column per controlled joint (and the affine vectors have four elements)."""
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
    return J_a_hat, J_x_hat


def tf_transforms(tick: Tick) -> list[tuple[str, str, np.ndarray]]:
    """(parent, child, parent_T_child) of a tick's /tf: its link transforms (or, without
    them, world→camera_optical_frame), then world→target."""
    if tick.transforms:
        entries = [(ft.parent, ft.child, _pose(ft.child, ft.parent_T_child)) for ft in tick.transforms]
    else:
        entries = [(WORLD_FRAME, CAMERA_FRAME, _pose("w_T_c", tick.w_T_c))]
    entries.append((WORLD_FRAME, TARGET_FRAME, _pose("w_T_t", tick.w_T_t)))
    return entries


def scene_messages(
    scene: Scene, store: Typestore, stamp_ns: int, seq: int | None = None
) -> list[tuple[str, str, Msg]]:
    """(topic, type, message) of the once-per-log scene topics: /tf_static (if the scene has
    fixed transforms) and /robot_description (if it has a URDF)."""
    types = store.types
    out: list[tuple[str, str, Msg]] = []
    if scene.static_transforms:
        transforms = [
            _transform(
                types, _header(store, stamp_ns, ft.parent, seq), ft.child,
                _pose(ft.child, ft.parent_T_child),
            )
            for ft in scene.static_transforms
        ]
        out.append(
            (TOPIC_TF_STATIC, msgs.TF_MESSAGE_TYPE, types[msgs.TF_MESSAGE_TYPE](transforms=transforms))
        )
    if scene.robot_description:
        description = types[msgs.STRING_TYPE](data=scene.robot_description)
        out.append((TOPIC_ROBOT_DESCRIPTION, msgs.STRING_TYPE, description))
    return out


def serialize_scene(scene: Scene, stamp_ns: int) -> list[Serialized]:
    """:func:`scene_messages` as CDR."""
    store = typestore()
    return [
        Serialized(topic, msgtype, store.serialize_cdr(message, msgtype), stamp_ns)
        for topic, msgtype, message in scene_messages(scene, store, stamp_ns)
    ]


def camera_static_transforms(
    flange_frame: str, flange_T_optical: np.ndarray
) -> tuple[FrameTransform, FrameTransform]:
    """flange→camera_link and camera_link→camera_optical_frame of a camera whose optical
    frame sits at ``flange_T_optical`` (4, 4) in ``flange_frame``."""
    link_T_optical = np.eye(4)
    link_T_optical[:3, :3] = LINK_R_OPTICAL
    flange_T_link = np.asarray(flange_T_optical, dtype=np.float64) @ link_T_optical.T
    return (
        FrameTransform(flange_frame, CAMERA_LINK_FRAME, flange_T_link),
        FrameTransform(CAMERA_LINK_FRAME, CAMERA_FRAME, link_T_optical),
    )


def serialize_step(
    topic: str, tick: Tick, step: ServoStep, dialect: wire.Dialect = wire.CDR, seq: int = 0
) -> Serialized:
    """``step`` as an avs_msgs/msg/ServoStep on ``topic`` (CDR, or ROS 1 with header ``seq``),
    with ``tick``'s stamp, joint names and units: how a re-run's steps go next to the recorded
    ``/avs/step``."""
    tick = dataclasses.replace(tick, servo=step)
    J_a_hat, J_x_hat = _checked_jacobians(tick)
    header = wire.header_bytes(dialect, seq, wire.time_bytes(*_sec_nanosec(tick.stamp_ns)))
    data = wire.servo_step(
        dialect, header, CAMERA_FRAME, step, tuple(tick.controlled_joints), tick.joint_unit,
        tick.angle_unit, J_a_hat, J_x_hat,
    )
    return Serialized(topic, msgs.SERVO_STEP_TYPE, data, tick.stamp_ns)


def tick_messages(
    tick: Tick,
    store: Typestore,
    seq: int | None = None,
    scene: Scene | None = None,
) -> list[tuple[str, str, Msg]]:
    """(topic, type, message object) of one tick, in ``TICK_TOPICS`` order: the reference
    :func:`serialize_tick` is tested against (the sinks write that, not these objects).

    ``store`` is :func:`typestore` (ROS 2) or :func:`ros1_typestore`; for ROS 1 pass ``seq``,
    the headers' sequence number (ROS 2 headers have none). Without a ``scene`` (or a camera
    in it) there is no CameraInfo.
    """
    types = store.types
    stamp = tick.stamp_ns

    def header(frame_id: str) -> Msg:
        return _header(store, stamp, frame_id, seq)
    image = _checked_image(tick)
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
        transforms=[_transform(types, header(parent), child, T) for parent, child, T in tf_transforms(tick)]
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

    template_px = scene.template_px if scene is not None else 0
    out: list[tuple[str, str, Msg]] = [(TOPIC_IMAGE, msgs.IMAGE_TYPE, image_msg)]
    if scene is not None and scene.camera is not None:
        info = camera_info_message(store, header(CAMERA_FRAME), scene.camera, (height, width))
        out.append((TOPIC_CAMERA_INFO, msgs.CAMERA_INFO_TYPE, info))
    overlays = overlay_messages(tick, store, header(CAMERA_FRAME), _time(store, stamp), template_px)
    out += [
        (TOPIC_JOINT_STATES, msgs.JOINT_STATE_TYPE, joint_msg),
        (TOPIC_TF, msgs.TF_MESSAGE_TYPE, tf_msg),
        *overlays,
        (TOPIC_SERVO_STEP, msgs.SERVO_STEP_TYPE, step_msg),
        (TOPIC_TRUTH_STEP, msgs.TRUTH_STEP_TYPE, truth_msg),
    ]
    if tick.faults is not None:
        out.append((TOPIC_FAULTS, msgs.FAULT_STATE_TYPE, fault_state_message(tick, store, seq)))
    return out


def fault_state_message(tick: Tick, store: Typestore, seq: int | None = None) -> Msg:
    """The avs_msgs/msg/FaultState message object of ``tick.faults``."""
    faults = tick.faults
    assert faults is not None
    return store.types[msgs.FAULT_STATE_TYPE](
        header=_header(store, tick.stamp_ns, CAMERA_FRAME, seq),
        step=faults.step,
        active=list(faults.active),
        level=_flat(np.asarray(faults.level, float)),
        image_age_ticks=int(faults.image_age_ticks),
        frame_repeated=bool(faults.frame_repeated),
        occluded_markers=_flat(np.asarray(faults.occluded_markers, np.uint32), np.uint32),
        frame_skipped=bool(faults.frame_skipped),
    )


def camera_info_message(
    store: Typestore, header: Msg, camera: CameraModel, shape: tuple[int, int]
) -> Msg:
    """sensor_msgs/CameraInfo of the true pinhole ``camera``: no distortion, R = I, P = [K | 0]."""
    height, width = shape
    K = np.asarray(_checked_camera(camera, shape).K, dtype=np.float64)
    types = store.types
    roi = types[msgs.REGION_OF_INTEREST_TYPE](
        x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
    )
    matrices = {
        "d": np.zeros(5),
        "k": K.reshape(-1),
        "r": np.eye(3).reshape(-1),
        "p": np.hstack([K, np.zeros((3, 1))]).reshape(-1),
    }
    if store is ros1_typestore():  # ROS 1 spells them D, K, R, P
        matrices = {key.upper(): value for key, value in matrices.items()}
    return types[msgs.CAMERA_INFO_TYPE](
        header=header,
        height=height,
        width=width,
        distortion_model="plumb_bob",
        binning_x=0,
        binning_y=0,
        roi=roi,
        **matrices,
    )


def template_box_corners(points: np.ndarray, template_px: int) -> np.ndarray:
    """(P, 4, 2) corners of the ``template_px``-wide boxes centred on ``points`` (P, 2), in the
    points' own pixel convention: the outer edges of the pixels a template covers."""
    return np.asarray(points, dtype=np.float64)[:, None, :] + _box_corner_offsets(template_px)[None, :, :]


@cache
def _box_corner_offsets(template_px: int) -> np.ndarray:
    """(4, 2) offsets of a template box's corners from its centre [px], clockwise from top left."""
    half = template_px / 2.0
    return np.array([[-half, -half], [half, -half], [half, half], [-half, half]])


@cache
def _box_edge_offsets(template_px: int) -> np.ndarray:
    """(8, 2) offsets of the LINE_LIST points of a box's four edges (corner pairs) from its centre."""
    return _box_corner_offsets(template_px)[[0, 1, 1, 2, 2, 3, 3, 0]]


#: A tracked point's colour, indexed by "the tracker lost it".
_RGBA_BY_LOST: Final = np.array([COLOR_TRACKED, COLOR_LOST])


def _overlay_geometry(
    tick: Tick, template_px: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Tracked points (P, 2), desired points (P, 2), template box edges as LINE_LIST point
    pairs (8P, 2), all in overlay coordinates, and the tracked points' colours (P, 4) RGBA."""
    servo = tick.servo
    tracked = np.asarray(servo.points, dtype=np.float64).reshape(-1, 2) + PIXEL_CORNER_OFFSET
    desired = np.asarray(servo.points_desired, dtype=np.float64).reshape(-1, 2) + PIXEL_CORNER_OFFSET
    lost = np.asarray(servo.tracker_lost, dtype=bool).reshape(-1)
    if lost.size != len(tracked):
        lost = np.zeros(len(tracked), dtype=bool)
    if template_px > 0:  # each corner is the point plus an offset: template_box_corners' numbers
        segments = (tracked[:, None, :] + _box_edge_offsets(template_px)).reshape(-1, 2)
    else:
        segments = np.zeros((0, 2))
    tracked_colors = _RGBA_BY_LOST.take(lost.view(np.uint8), axis=0)
    return tracked, desired, segments, tracked_colors


#: The overlays' styles in foxglove_msgs/ImageAnnotations (see :func:`overlay_messages`).
_CLEAR: Final = (0.0, 0.0, 0.0, 0.0)
_DESIRED_CIRCLES: Final = wire.CircleStyle(DESIRED_DIAMETER_PX, LINE_THICKNESS_PX, _CLEAR, COLOR_DESIRED)
_TRACKED_POINTS: Final = wire.PointsStyle(ANNOTATION_POINTS, COLOR_TRACKED, COLOR_TRACKED, POINT_SIZE_PX)
_TEMPLATE_LINES: Final = wire.PointsStyle(ANNOTATION_LINE_LIST, COLOR_TEMPLATE, _CLEAR, LINE_THICKNESS_PX)


def _overlay_wire(
    tick: Tick, template_px: int, dialect: wire.Dialect, header: bytes, stamp: bytes
) -> list[Serialized]:
    """:func:`overlay_messages` written by :mod:`.wire` (the same bytes)."""
    tracked, desired, segments, colors = _overlay_geometry(tick, template_px)
    no_colors = np.zeros((0, 4))
    # the three markers' points as geometry_msgs/Point (z = 0), in one array
    n_tracked, n_desired = len(tracked), len(desired)
    xyz = np.zeros((n_tracked + n_desired + len(segments), 3))
    xyz[:, :2] = np.concatenate((tracked, desired, segments))
    markers = (
        (TOPIC_MARKERS_TRACKED, IMAGE_MARKER_POINTS, POINT_SIZE_PX, COLOR_TRACKED, xyz[:n_tracked], colors),
        (TOPIC_MARKERS_DESIRED, IMAGE_MARKER_POINTS, DESIRED_DIAMETER_PX, COLOR_DESIRED,
         xyz[n_tracked : n_tracked + n_desired], no_colors),
        (TOPIC_MARKERS_TEMPLATES, IMAGE_MARKER_LINE_LIST, LINE_THICKNESS_PX, COLOR_TEMPLATE,
         xyz[n_tracked + n_desired :], no_colors),
    )
    stamp_ns = tick.stamp_ns
    out = [
        Serialized(
            topic, msgs.IMAGE_MARKER_TYPE,
            wire.image_marker(
                dialect, header, CAMERA_FRAME, MARKER_NAMESPACES[topic], kind, scale, color, points, point_colors
            ),
            stamp_ns,
        )
        for topic, kind, scale, color, points, point_colors in markers
    ]
    annotations = wire.image_annotations(
        dialect, stamp, _DESIRED_CIRCLES, desired,
        ((_TRACKED_POINTS, tracked, colors), (_TEMPLATE_LINES, segments, no_colors)),
    )
    out.append(Serialized(TOPIC_ANNOTATIONS, msgs.FOXGLOVE_IMAGE_ANNOTATIONS_TYPE, annotations, stamp_ns))
    return out


def overlay_messages(
    tick: Tick, store: Typestore, header: Msg, stamp: Msg, template_px: int
) -> list[tuple[str, str, Msg]]:
    """The three ImageMarker overlays (tracked points, desired points, template boxes) and
    the one foxglove ImageAnnotations holding all three, in overlay coordinates (corner
    origin, see the module docstring). Lost templates' points are drawn in ``COLOR_LOST``."""
    types = store.types
    tracked, desired, segments, colors = _overlay_geometry(tick, template_px)
    tracked_colors = [tuple(c) for c in colors.tolist()]

    rgba = types[msgs.COLOR_RGBA_TYPE]
    point = types[msgs.POINT_TYPE]
    marker = types[msgs.IMAGE_MARKER_TYPE]
    forever = types[msgs.DURATION_TYPE](sec=0, nanosec=0)
    origin = point(x=0.0, y=0.0, z=0.0)
    no_fill = rgba(0.0, 0.0, 0.0, 0.0)

    def image_marker(
        topic: str, kind: int, pts: np.ndarray, colors: list[tuple[float, ...]], color: tuple[float, ...],
        scale: float,
    ) -> Msg:
        return marker(
            header=header,
            ns=MARKER_NAMESPACES[topic],
            id=0,
            type=kind,
            action=IMAGE_MARKER_ADD,
            position=origin,
            scale=scale,
            outline_color=rgba(*color),
            filled=0,
            fill_color=no_fill,
            lifetime=forever,
            points=[point(x=float(x), y=float(y), z=0.0) for x, y in pts],
            outline_colors=[rgba(*c) for c in colors],
        )

    out: list[tuple[str, str, Msg]] = [
        (TOPIC_MARKERS_TRACKED, msgs.IMAGE_MARKER_TYPE, image_marker(
            TOPIC_MARKERS_TRACKED, IMAGE_MARKER_POINTS, tracked, tracked_colors, COLOR_TRACKED, POINT_SIZE_PX)),
        (TOPIC_MARKERS_DESIRED, msgs.IMAGE_MARKER_TYPE, image_marker(
            TOPIC_MARKERS_DESIRED, IMAGE_MARKER_POINTS, desired, [], COLOR_DESIRED, DESIRED_DIAMETER_PX)),
        (TOPIC_MARKERS_TEMPLATES, msgs.IMAGE_MARKER_TYPE, image_marker(
            TOPIC_MARKERS_TEMPLATES, IMAGE_MARKER_LINE_LIST, segments, [], COLOR_TEMPLATE, LINE_THICKNESS_PX)),
    ]

    color = types[msgs.FOXGLOVE_COLOR_TYPE]
    point2 = types[msgs.FOXGLOVE_POINT2_TYPE]
    annotation = types[msgs.FOXGLOVE_POINTS_ANNOTATION_TYPE]
    circle = types[msgs.FOXGLOVE_CIRCLE_ANNOTATION_TYPE]
    clear = color(r=0.0, g=0.0, b=0.0, a=0.0)
    annotations = types[msgs.FOXGLOVE_IMAGE_ANNOTATIONS_TYPE](
        circles=[
            circle(
                timestamp=stamp,
                position=point2(x=float(x), y=float(y)),
                diameter=DESIRED_DIAMETER_PX,
                thickness=LINE_THICKNESS_PX,
                fill_color=clear,
                outline_color=color(*COLOR_DESIRED),
            )
            for x, y in desired
        ],
        points=[
            annotation(
                timestamp=stamp,
                type=ANNOTATION_POINTS,
                points=[point2(x=float(x), y=float(y)) for x, y in tracked],
                outline_color=color(*COLOR_TRACKED),
                outline_colors=[color(*c) for c in tracked_colors],
                fill_color=color(*COLOR_TRACKED),
                thickness=POINT_SIZE_PX,
            ),
            annotation(
                timestamp=stamp,
                type=ANNOTATION_LINE_LIST,
                points=[point2(x=float(x), y=float(y)) for x, y in segments],
                outline_color=color(*COLOR_TEMPLATE),
                outline_colors=[],
                fill_color=clear,
                thickness=LINE_THICKNESS_PX,
            ),
        ],
        texts=[],
    )
    out.append((TOPIC_ANNOTATIONS, msgs.FOXGLOVE_IMAGE_ANNOTATIONS_TYPE, annotations))
    return out


def servo_step_message(tick: Tick, store: Typestore, seq: int | None = None) -> Msg:
    """The avs_msgs/msg/ServoStep message object of ``tick.servo`` (see :func:`tick_messages`)."""
    types = store.types
    servo = tick.servo
    J_a_hat, J_x_hat = _checked_jacobians(tick)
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
        tracker_status=_flat(servo.tracker_status, np.uint8),
        points_used=int(servo.points_used),
        skip_reason=servo.skip_reason,
        safe_stop_reason=servo.safe_stop_reason,
        shear=float(servo.shear),
        aspect=float(servo.aspect),
        null_share=float(servo.null_share),
    )
    return step_msg


def _transform(
    types: Mapping[str, Any], header: Msg, child_frame: str, w_T_x: np.ndarray
) -> Msg:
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


@cache
def cdr_decoder() -> unwire.MessageDecoder:
    """The process's direct decoder of CDR messages of :func:`typestore`'s types (see
    :mod:`.unwire`), falling back to :func:`deserialize`. One serves every log: its plans
    are kept per layout, and a plan decodes only messages of its own layout."""
    return unwire.MessageDecoder(typestore(), deserialize)


def deserialize(data: bytes | memoryview, msgtype: str) -> Any:
    """A message object (a rosbags dataclass generated from the definition: its fields are
    attributes by name) from CDR bytes; LogError if they don't decode."""
    store = typestore() if msgtype in msgs.LOG_MSGS else humble_typestore()
    try:
        return store.deserialize_cdr(data, msgtype)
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
        tracker_status=s.tracker_status,
        points_used=int(s.points_used),
        skip_reason=str(s.skip_reason),
        safe_stop_reason=str(s.safe_stop_reason),
        # absent from logs written before these fields existed (their schema ends earlier)
        shear=float(getattr(s, "shear", 0.0)),
        aspect=float(getattr(s, "aspect", 0.0)),
        null_share=float(getattr(s, "null_share", 0.0)),
    )
