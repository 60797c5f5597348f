"""The bytes of a tick's messages, written straight from the numbers: ROS 2 CDR (MCAP files and
ROS 2 bags) and ROS 1 serialisation (ROS 1 bags), without message objects.

A generic serialiser (the rosbags type store) spends most of a tick building message objects
and walking them: tens of microseconds per small message, over a millisecond per tick for ROS 1
with the viewer topics. Most of each per-tick message never changes within a log (frame ids,
joint names, sizes, K, marker colours and styles), so each message type here has a *template*:
its bytes compiled once per log (cached on everything constant in it, array lengths included)
into constant pieces around the few variable slots (stamps, numbers). A message is then one
``bytes.join`` of the pieces and the slots' bytes, each slot packed by ``struct`` or taken from
a numpy array.

The two serialisations, as :class:`Dialect`: CDR (XCDR1, little endian) starts with a 4-byte
encapsulation header, aligns every primitive to its size from the start of the payload, writes
a string as ``uint32`` length with the NUL, the bytes and the NUL, and a sequence as ``uint32``
count then the elements (the elements' alignment only if there are any, as rosbags and rclcpp
write it). ROS 1 packs without alignment, writes strings without the NUL, and its
std_msgs/Header starts with ``uint32 seq``. Both: fixed-size arrays without a count, bool as
one byte, little endian.

The tests check every function here against the type store's bytes for the same message, by
known answers and by property tests over random values.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Final

import numpy as np

from avs_cli.core.records import ServoStep
from avs_cli.geometry import quaternion_from_rows
from avs_cli.logio.records import FaultState, TruthStep

_U32: Final = struct.Struct("<I")
_TIME: Final = struct.Struct("<iI")
_TRANSFORM: Final = struct.Struct("<7d")
_THREE_F64: Final = struct.Struct("<3d")
_BOOL: Final = (b"\x00", b"\x01")
#: Sizes [bytes] of the primitives the templates hold.
_F64: Final = 8
_F32: Final = 4
_WORD: Final = 4  # uint32, int32
_TIME_BYTES: Final = 8
#: Templates kept per message type (one per distinct set of constants in a log: a handful).
_CACHED: Final = 64


@dataclass(frozen=True, eq=False)
class Dialect:
    """How one serialisation writes the primitives our messages use (see the module docstring)."""

    name: str
    #: bytes before the payload: CDR's encapsulation header (little-endian plain CDR)
    prefix: bytes
    #: whether primitives are aligned to their size from the start of the payload
    aligned: bool
    #: whether a string's length counts, and its bytes end with, a NUL
    nul_terminated: bool
    #: whether std_msgs/Header starts with ``uint32 seq``
    header_seq: bool


CDR: Final = Dialect("cdr", b"\x00\x01\x00\x00", aligned=True, nul_terminated=True, header_seq=False)
ROS1: Final = Dialect("ros1", b"", aligned=False, nul_terminated=False, header_seq=True)


#: A variable slot's bytes: packed by struct, or a C-contiguous numpy array's buffer
#: (``array.data``, no copy).
Slot = bytes | memoryview


class Template:
    """A message's bytes as constant pieces around variable slots: ``render(slots)`` joins them.

    Built by :class:`_Layout`; ``sizes`` are the slots' sizes [bytes], which the values given to
    :meth:`render` must have (they are the lengths the template was compiled for).
    """

    __slots__ = ("_parts", "sizes")

    def __init__(self, pieces: Sequence[bytes], sizes: Sequence[int]) -> None:
        assert len(pieces) == len(sizes) + 1
        parts: list[Slot] = [b""] * (2 * len(sizes) + 1)
        parts[::2] = pieces
        self._parts = parts
        self.sizes = tuple(sizes)

    def render(self, slots: Sequence[Slot]) -> bytes:
        parts = self._parts.copy()
        parts[1::2] = slots
        return b"".join(parts)


class _Layout:
    """Compiles one message's fields, in order, into a :class:`Template` (once per log)."""

    def __init__(self, dialect: Dialect) -> None:
        self._dialect = dialect
        self._pieces: list[bytes] = []
        self._sizes: list[int] = []
        self._current = bytearray(dialect.prefix)
        self._pos = 0  # offset in the payload: CDR aligns from the payload's start

    def _align(self, size: int) -> None:
        if self._dialect.aligned:
            pad = -self._pos % size
            self._current += bytes(pad)
            self._pos += pad

    def raw(self, data: bytes, align: int = 1) -> None:
        self._align(align)
        self._current += data
        self._pos += len(data)

    def u8(self, value: int) -> None:
        self.raw(bytes((value,)))

    def u32(self, value: int) -> None:
        self.raw(_U32.pack(value), _WORD)

    def i32(self, value: int) -> None:
        self.raw(struct.pack("<i", value), _WORD)

    def f32s(self, values: Sequence[float]) -> None:
        self.raw(struct.pack(f"<{len(values)}f", *values), _F32)

    def f64s(self, values: Sequence[float]) -> None:
        self.raw(struct.pack(f"<{len(values)}d", *values), _F64)

    def string(self, text: str) -> None:
        data = text.encode()
        if self._dialect.nul_terminated:
            data += b"\x00"
        self.u32(len(data))
        self.raw(data)

    def strings(self, texts: Sequence[str]) -> None:
        self.u32(len(texts))
        for text in texts:
            self.string(text)

    def slot(self, size: int, align: int) -> None:
        """A variable field of ``size`` bytes, aligned to ``align``, filled in per message."""
        self._align(align)
        self._pieces.append(bytes(self._current))
        self._sizes.append(size)
        self._current = bytearray()
        self._pos += size

    def time(self) -> None:
        """builtin_interfaces/Time (ROS 1 ``time``): a slot for :func:`time_bytes`."""
        self.slot(_TIME_BYTES, _WORD)

    def header(self, frame_id: str) -> None:
        """std_msgs/Header: a slot for :func:`header_bytes`, then ``frame_id``."""
        self.slot(_TIME_BYTES + (_WORD if self._dialect.header_seq else 0), _WORD)
        self.string(frame_id)

    def sequence(self, count: int, item_bytes: int, align: int) -> None:
        """A sequence of ``count`` items of ``item_bytes`` each (primitives, or messages whose
        fields need no padding between them): its count, then a slot if it has items."""
        self.u32(count)
        if count:
            self.slot(count * item_bytes, align)

    def build(self) -> Template:
        return Template([*self._pieces, bytes(self._current)], self._sizes)


def time_bytes(sec: int, nanosec: int) -> bytes:
    """The bytes of a builtin_interfaces/Time (ROS 1 ``time``: the same bytes for sec >= 0)."""
    return _TIME.pack(sec, nanosec)


def header_bytes(dialect: Dialect, seq: int, stamp: bytes) -> bytes:
    """The variable part of a std_msgs/Header: ``stamp`` (:func:`time_bytes`), after ROS 1's seq."""
    return _U32.pack(seq) + stamp if dialect.header_seq else stamp


def f64_array(values: object) -> np.ndarray:
    """``values`` as a C-contiguous little-endian float64 array (itself when it already is
    one): its buffer is the values in row-major order, as a flattened message field holds them."""
    return np.ascontiguousarray(values, dtype="<f8")


def _typed(values: object, dtype: str) -> np.ndarray:
    return np.ascontiguousarray(values, dtype=dtype)


# -- sensor_msgs ---------------------------------------------------------------------------


@lru_cache(maxsize=_CACHED)
def _image_template(dialect: Dialect, frame_id: str, height: int, width: int, encoding: str) -> Template:
    layout = _Layout(dialect)
    layout.header(frame_id)
    layout.u32(height)
    layout.u32(width)
    layout.string(encoding)
    layout.u8(0)  # is_bigendian
    layout.u32(width)  # step: one byte per pixel
    layout.sequence(height * width, 1, 1)
    return layout.build()


def image(dialect: Dialect, header: bytes, frame_id: str, pixels: np.ndarray, encoding: str) -> bytes:
    """sensor_msgs/Image of ``pixels`` (H, W) with one byte per pixel (step = W)."""
    pixels = np.ascontiguousarray(pixels)
    height, width = pixels.shape
    template = _image_template(dialect, frame_id, height, width, encoding)
    return template.render((header, pixels.data) if pixels.size else (header,))


@lru_cache(maxsize=_CACHED)
def _camera_info_template(
    dialect: Dialect, frame_id: str, height: int, width: int, K: tuple[float, ...]
) -> Template:
    layout = _Layout(dialect)
    layout.header(frame_id)
    layout.u32(height)
    layout.u32(width)
    layout.string("plumb_bob")
    layout.u32(5)
    layout.f64s((0.0,) * 5)  # d: no distortion
    layout.f64s(K)  # k
    layout.f64s((1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0))  # r = I
    layout.f64s((*K[0:3], 0.0, *K[3:6], 0.0, *K[6:9], 0.0))  # p = [K | 0]
    layout.u32(0)  # binning_x
    layout.u32(0)  # binning_y
    for _ in range(4):  # roi: x_offset, y_offset, height, width
        layout.u32(0)
    layout.u8(0)  # roi.do_rectify
    return layout.build()


def camera_info(
    dialect: Dialect, header: bytes, frame_id: str, height: int, width: int, K: tuple[float, ...]
) -> bytes:
    """sensor_msgs/CameraInfo of a pinhole camera ``K`` (9 values, row-major) without
    distortion: d = 5 zeros (plumb_bob), r = I, p = [K | 0], no binning, no ROI."""
    return _camera_info_template(dialect, frame_id, height, width, K).render((header,))


@lru_cache(maxsize=_CACHED)
def _joint_state_template(
    dialect: Dialect, names: tuple[str, ...], n_position: int, n_velocity: int
) -> Template:
    layout = _Layout(dialect)
    layout.header("")
    layout.strings(names)
    layout.sequence(n_position, _F64, _F64)
    layout.sequence(n_velocity, _F64, _F64)
    layout.sequence(0, _F64, _F64)  # effort
    return layout.build()


def joint_state(
    dialect: Dialect, header: bytes, names: tuple[str, ...], position: object, velocity: object
) -> bytes:
    """sensor_msgs/JointState (frame_id empty) without efforts."""
    p, v = f64_array(position), f64_array(velocity)
    template = _joint_state_template(dialect, names, p.size, v.size)
    return template.render([header, *(a.data for a in (p, v) if a.size)])


# -- tf2_msgs ------------------------------------------------------------------------------


@lru_cache(maxsize=_CACHED)
def _tf_template(dialect: Dialect, frames: tuple[tuple[str, str], ...]) -> Template:
    layout = _Layout(dialect)
    layout.u32(len(frames))
    for parent, child in frames:
        layout.header(parent)
        layout.string(child)
        layout.slot(_TRANSFORM.size, _F64)  # Vector3 translation, Quaternion rotation
    return layout.build()


def tf_message(
    dialect: Dialect, header: bytes, transforms: Sequence[tuple[str, str, np.ndarray]]
) -> bytes:
    """tf2_msgs/TFMessage of ``(parent, child, parent_T_child (4, 4))``, every header the same;
    rotations as :func:`~avs_cli.geometry.quaternion_from_rotation`'s quaternions."""
    template = _tf_template(dialect, tuple((parent, child) for parent, child, _ in transforms))
    slots: list[Slot] = []
    for _, _, T in transforms:
        rows = T.tolist()
        slots.append(header)
        slots.append(_TRANSFORM.pack(rows[0][3], rows[1][3], rows[2][3], *quaternion_from_rows(rows)))
    return template.render(slots)


# -- visualization_msgs --------------------------------------------------------------------


@lru_cache(maxsize=_CACHED)
def _image_marker_template(
    dialect: Dialect,
    frame_id: str,
    ns: str,
    kind: int,
    scale: float,
    outline_color: tuple[float, ...],
    n_points: int,
    n_colors: int,
) -> Template:
    layout = _Layout(dialect)
    layout.header(frame_id)
    layout.string(ns)
    layout.i32(0)  # id
    layout.i32(kind)
    layout.i32(0)  # action ADD
    layout.f64s((0.0, 0.0, 0.0))  # position
    layout.f32s((scale, *outline_color))  # scale, outline_color
    layout.u8(0)  # filled
    layout.f32s((0.0, 0.0, 0.0, 0.0))  # fill_color
    layout.i32(0)  # lifetime 0 = forever (Duration sec; ROS 1 int32 nsec, ROS 2 uint32 nanosec)
    layout.u32(0)
    layout.sequence(n_points, 3 * _F64, _F64)  # geometry_msgs/Point: x, y, z
    layout.sequence(n_colors, 4 * _F32, _F32)  # std_msgs/ColorRGBA: r, g, b, a
    return layout.build()


def image_marker(
    dialect: Dialect,
    header: bytes,
    frame_id: str,
    ns: str,
    kind: int,
    scale: float,
    outline_color: tuple[float, ...],
    points_xyz: np.ndarray,
    outline_colors: np.ndarray,
) -> bytes:
    """visualization_msgs/ImageMarker (id 0, action ADD, position 0, not filled, lifetime 0 =
    forever) with ``points_xyz`` (N, 3) as its points and ``outline_colors`` (M, 4) RGBA."""
    points = f64_array(points_xyz)
    colors = _typed(outline_colors, "<f4")
    template = _image_marker_template(
        dialect, frame_id, ns, kind, scale, outline_color, points.size // 3, colors.size // 4
    )
    return template.render([header, *(a.data for a in (points, colors) if a.size)])


# -- foxglove_msgs -------------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class CircleStyle:
    """What every circle of a foxglove_msgs/CircleAnnotation list shares: sizes [px], RGBA."""

    diameter: float
    thickness: float
    fill_color: tuple[float, float, float, float]
    outline_color: tuple[float, float, float, float]


@dataclass(frozen=True, eq=False)
class PointsStyle:
    """What a foxglove_msgs/PointsAnnotation holds besides its points and per-point colours."""

    kind: int
    outline_color: tuple[float, float, float, float]
    fill_color: tuple[float, float, float, float]
    thickness: float


@lru_cache(maxsize=_CACHED)
def _annotations_template(
    dialect: Dialect,
    circle_style: CircleStyle,
    n_circles: int,
    points: tuple[tuple[PointsStyle, int, int], ...],
) -> Template:
    layout = _Layout(dialect)
    layout.u32(n_circles)
    style = circle_style
    for _ in range(n_circles):
        layout.time()
        layout.slot(2 * _F64, _F64)  # position: foxglove_msgs/Point2
        layout.f64s((style.diameter, style.thickness, *style.fill_color, *style.outline_color))
    layout.u32(len(points))
    for points_style, n_points, n_colors in points:
        layout.time()
        layout.u8(points_style.kind)
        layout.sequence(n_points, 2 * _F64, _F64)  # foxglove_msgs/Point2
        layout.f64s(points_style.outline_color)
        layout.sequence(n_colors, 4 * _F64, _F64)  # foxglove_msgs/Color
        layout.f64s((*points_style.fill_color, points_style.thickness))
    layout.u32(0)  # texts
    return layout.build()


def image_annotations(
    dialect: Dialect,
    stamp: bytes,
    circle_style: CircleStyle,
    circle_positions: np.ndarray,
    points: Sequence[tuple[PointsStyle, np.ndarray, np.ndarray]],
) -> bytes:
    """foxglove_msgs/ImageAnnotations, every annotation stamped ``stamp``, no texts: one circle
    per row of ``circle_positions`` (N, 2), and per ``(style, points (K, 2), outline_colors
    (M, 4))`` one PointsAnnotation."""
    positions = f64_array(circle_positions)
    arrays = [(style, f64_array(xy), f64_array(colors)) for style, xy, colors in points]
    template = _annotations_template(
        dialect,
        circle_style,
        positions.size // 2,
        tuple((style, xy.size // 2, colors.size // 4) for style, xy, colors in arrays),
    )
    raw = positions.tobytes()
    slots: list[Slot] = []
    for offset in range(0, len(raw), 2 * _F64):
        slots += (stamp, raw[offset : offset + 2 * _F64])
    for _, xy, colors in arrays:
        slots.append(stamp)
        slots += [a.data for a in (xy, colors) if a.size]
    return template.render(slots)


# -- avs_msgs ------------------------------------------------------------------------------


@lru_cache(maxsize=_CACHED)
def _servo_step_template(
    dialect: Dialect,
    frame_id: str,
    joint_names: tuple[str, ...],
    joint_unit: str,
    angle_unit: str,
    sizes: tuple[int, ...],
    skip_reason: str,
    safe_stop_reason: str,
) -> Template:
    n_points, n_desired, rows_j_a, n_j_a, rows_j_x, n_j_x, n_command, n_applied, n_scores = sizes[:9]
    n_lost, n_status = sizes[9:]
    layout = _Layout(dialect)
    layout.header(frame_id)
    layout.slot(_WORD, _WORD)  # step
    layout.strings(joint_names)
    layout.string(joint_unit)
    layout.string(angle_unit)
    layout.sequence(n_points, _F64, _F64)
    layout.sequence(n_desired, _F64, _F64)
    layout.slot(4 * _F64, _F64)  # affine
    layout.slot(4 * _F64, _F64)  # affine_desired
    layout.slot(1, 1)  # affine_valid
    layout.u32(rows_j_a)
    layout.sequence(n_j_a, _F64, _F64)
    layout.u32(rows_j_x)
    layout.sequence(n_j_x, _F64, _F64)
    layout.sequence(n_command, _F64, _F64)
    layout.sequence(n_applied, _F64, _F64)
    layout.sequence(n_scores, _F64, _F64)
    layout.sequence(n_lost, 1, 1)  # tracker_lost: bool[]
    layout.slot(1, 1)  # estimator_skipped
    layout.sequence(n_status, 1, 1)  # tracker_status: uint8[]
    layout.slot(_WORD, _WORD)  # points_used
    layout.string(skip_reason)
    layout.string(safe_stop_reason)
    layout.slot(3 * _F64, _F64)  # shear, aspect, null_share
    return layout.build()


def servo_step(
    dialect: Dialect,
    header: bytes,
    frame_id: str,
    servo: ServoStep,
    joint_names: tuple[str, ...],
    joint_unit: str,
    angle_unit: str,
    J_a_hat: np.ndarray,
    J_x_hat: np.ndarray,
) -> bytes:
    """avs_msgs/ServoStep of ``servo``; ``J_a_hat`` and ``J_x_hat`` are its checked 2-D
    float64 matrices (their row counts go into ``rows_j_a``, ``rows_j_x``)."""
    arrays = [
        f64_array(servo.points),
        f64_array(servo.points_desired),
        f64_array(J_a_hat),
        f64_array(J_x_hat),
        f64_array(servo.command),
        f64_array(servo.command_applied),
        f64_array(servo.tracker_scores),
        _typed(servo.tracker_lost, "?"),
        _typed(servo.tracker_status, "u1"),
    ]
    points, desired, j_a, j_x, command, applied, scores, lost, status = arrays
    sizes = (
        points.size, desired.size, J_a_hat.shape[0], j_a.size, J_x_hat.shape[0], j_x.size,
        command.size, applied.size, scores.size, lost.size, status.size,
    )
    template = _servo_step_template(
        dialect, frame_id, joint_names, joint_unit, angle_unit, sizes,
        servo.skip_reason, servo.safe_stop_reason,
    )
    slots: list[Slot] = [header, _U32.pack(servo.step)]
    slots += [a.data for a in (points, desired) if a.size]
    slots += (f64_array(servo.affine).data, f64_array(servo.affine_desired).data, _BOOL[bool(servo.affine_valid)])
    slots += [a.data for a in (j_a, j_x, command, applied, scores, lost) if a.size]
    slots.append(_BOOL[bool(servo.estimator_skipped)])
    if status.size:
        slots.append(status.data)
    slots.append(_U32.pack(int(servo.points_used)))
    slots.append(_THREE_F64.pack(float(servo.shear), float(servo.aspect), float(servo.null_share)))
    return template.render(slots)


@lru_cache(maxsize=_CACHED)
def _truth_step_template(dialect: Dialect, frame_id: str, sizes: tuple[int, int, int]) -> Template:
    layout = _Layout(dialect)
    layout.header(frame_id)
    layout.slot(_WORD, _WORD)  # step
    for size in sizes:  # points_true, j_a_true, j_x_true
        layout.sequence(size, _F64, _F64)
    layout.slot(16 * _F64, _F64)  # w_t_c
    layout.slot(16 * _F64, _F64)  # w_t_t
    return layout.build()


def truth_step(
    dialect: Dialect, header: bytes, frame_id: str, truth: TruthStep, w_T_c: np.ndarray, w_T_t: np.ndarray
) -> bytes:
    """avs_msgs/TruthStep of ``truth`` with the poses ``w_T_c`` and ``w_T_t`` (4, 4)."""
    arrays = (f64_array(truth.points_true), f64_array(truth.J_a_true), f64_array(truth.J_x_true))
    sizes = (arrays[0].size, arrays[1].size, arrays[2].size)
    template = _truth_step_template(dialect, frame_id, sizes)
    slots: list[Slot] = [header, _U32.pack(truth.step), *(a.data for a in arrays if a.size)]
    slots += (f64_array(w_T_c).data, f64_array(w_T_t).data)
    return template.render(slots)


@lru_cache(maxsize=_CACHED)
def _fault_state_template(
    dialect: Dialect, frame_id: str, active: tuple[str, ...], n_level: int, n_occluded: int
) -> Template:
    layout = _Layout(dialect)
    layout.header(frame_id)
    layout.slot(_WORD, _WORD)  # step
    layout.strings(active)
    layout.sequence(n_level, _F64, _F64)
    layout.slot(_WORD, _WORD)  # image_age_ticks
    layout.slot(1, 1)  # frame_repeated
    layout.sequence(n_occluded, _WORD, _WORD)
    layout.slot(1, 1)  # frame_skipped
    return layout.build()


def fault_state(dialect: Dialect, header: bytes, frame_id: str, faults: FaultState) -> bytes:
    """avs_msgs/FaultState of ``faults``."""
    level = f64_array(np.asarray(faults.level, dtype=float))
    occluded = _typed(np.asarray(faults.occluded_markers, dtype=np.uint32), "<u4")
    template = _fault_state_template(dialect, frame_id, tuple(faults.active), level.size, occluded.size)
    slots: list[Slot] = [header, _U32.pack(faults.step)]
    if level.size:
        slots.append(level.data)
    slots += (_U32.pack(int(faults.image_age_ticks)), _BOOL[bool(faults.frame_repeated)])
    if occluded.size:
        slots.append(occluded.data)
    slots.append(_BOOL[bool(faults.frame_skipped)])
    return template.render(slots)
