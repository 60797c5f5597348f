"""CDR for the viewer messages that a tick writes many small parts of, without message objects.

The rosbags type store serialises arrays of numbers at memcpy speed, but a message made of
many small messages (a TFMessage of nine TransformStamped, ImageAnnotations of circles and
points, ImageMarker point lists) costs tens of microseconds per element in object building
and generated code, several times the whole tick's other messages. These functions write the
same bytes straight from the numbers: CDR (XCDR1, little endian), each primitive aligned to its
size from the start of the payload (after the 4-byte encapsulation header), a string as
``uint32`` length with the NUL, the bytes and the NUL, a sequence as ``uint32`` count then
elements. A test checks every message of a log against ``mcap_ros2``'s serialiser, and
:mod:`tests` check these against the type store's bytes for the same message.
"""

from __future__ import annotations

import struct
from collections.abc import Sequence
from functools import lru_cache
from typing import Final

import numpy as np

#: CDR encapsulation header: little-endian plain CDR, no options.
ENCAPSULATION: Final = b"\x00\x01\x00\x00"
_HEADER_BYTES: Final = len(ENCAPSULATION)
_U32: Final = struct.Struct("<I")
_STAMP: Final = struct.Struct("<iI")


class CdrWriter:
    """Appends CDR fields to a buffer, aligning each to its size."""

    __slots__ = ("buffer",)

    def __init__(self) -> None:
        self.buffer = bytearray(ENCAPSULATION)

    def align(self, size: int) -> None:
        pad = -(len(self.buffer) - _HEADER_BYTES) % size
        if pad:
            self.buffer += b"\x00" * pad

    def u8(self, value: int) -> None:
        self.buffer.append(value)

    def u32(self, value: int) -> None:
        self.align(4)
        self.buffer += _U32.pack(value)

    def i32(self, value: int) -> None:
        self.align(4)
        self.buffer += struct.pack("<i", value)

    def stamp(self, sec: int, nanosec: int) -> None:
        self.align(4)
        self.buffer += _STAMP.pack(sec, nanosec)

    def string(self, text: str) -> None:
        data = text.encode()
        self.u32(len(data) + 1)
        self.buffer += data
        self.buffer.append(0)

    def f64s(self, values: np.ndarray | Sequence[float]) -> None:
        """Consecutive float64 values (a fixed array, or nested messages of float64 only)."""
        self.align(8)
        if isinstance(values, np.ndarray):
            self.buffer += np.ascontiguousarray(values, dtype="<f8").tobytes()
        else:  # a few numbers: struct is ~10x cheaper than a numpy round trip
            self.buffer += struct.pack(f"<{len(values)}d", *values)

    def f32s(self, values: np.ndarray | Sequence[float]) -> None:
        self.align(4)
        if isinstance(values, np.ndarray):
            self.buffer += np.ascontiguousarray(values, dtype="<f4").tobytes()
        else:
            self.buffer += struct.pack(f"<{len(values)}f", *values)

    def header(self, sec: int, nanosec: int, frame_id: str) -> None:
        """std_msgs/Header (builtin_interfaces/Time stamp, string frame_id)."""
        self.stamp(sec, nanosec)
        self.string(frame_id)

    def bytes(self) -> bytes:
        return bytes(self.buffer)


def tf_message(
    sec: int,
    nanosec: int,
    transforms: Sequence[tuple[str, str, np.ndarray, np.ndarray]],
) -> bytes:
    """tf2_msgs/TFMessage of ``(parent, child, translation (3,), quaternion xyzw (4,))``,
    every header stamped (sec, nanosec)."""
    w = CdrWriter()
    w.u32(len(transforms))
    for parent, child, translation, quaternion in transforms:
        w.header(sec, nanosec, parent)
        w.string(child)
        w.f64s((*translation.tolist(), *quaternion.tolist()))  # Vector3, Quaternion: 7 float64
    return w.bytes()


@lru_cache(maxsize=64)
def _image_marker_prefix(frame_id: str, ns: str, kind: int, scale: float, outline_color: tuple[float, ...]) -> bytes:
    """An ImageMarker's bytes up to its ``points`` sequence, at stamp 0 (restamped per tick):
    for one overlay they are the same every tick."""
    w = CdrWriter()
    w.header(0, 0, frame_id)
    w.string(ns)
    w.i32(0)  # id
    w.i32(kind)
    w.i32(0)  # action ADD
    w.f64s((0.0, 0.0, 0.0))  # position
    w.f32s((scale, *outline_color))  # scale, outline_color
    w.u8(0)  # filled
    w.f32s((0.0, 0.0, 0.0, 0.0))  # fill_color
    w.stamp(0, 0)  # lifetime (builtin_interfaces/Duration: int32 sec, uint32 nanosec)
    return w.bytes()


def image_marker(
    sec: int,
    nanosec: int,
    frame_id: str,
    ns: str,
    kind: int,
    scale: float,
    outline_color: Sequence[float],
    points_xy: np.ndarray,
    outline_colors: np.ndarray,
) -> bytes:
    """visualization_msgs/ImageMarker (action ADD, id 0, position 0, not filled, lifetime 0
    = forever) with ``points_xy`` (N, 2) as Points at z = 0 and ``outline_colors`` (M, 4) RGBA."""
    w = CdrWriter()
    w.buffer = bytearray(
        restamped(_image_marker_prefix(frame_id, ns, kind, float(scale), tuple(outline_color)), sec, nanosec)
    )
    points = np.asarray(points_xy, dtype=np.float64).reshape(-1, 2)
    w.u32(len(points))
    if len(points):
        xyz = np.zeros((len(points), 3))
        xyz[:, :2] = points
        w.f64s(xyz)
    colors = np.asarray(outline_colors, dtype=np.float64).reshape(-1, 4)
    w.u32(len(colors))
    if len(colors):
        w.f32s(colors)
    return w.bytes()


def image_annotations(
    sec: int,
    nanosec: int,
    circles: Sequence[tuple[np.ndarray, float, float, Sequence[float], Sequence[float]]],
    points: Sequence[tuple[int, np.ndarray, Sequence[float], np.ndarray, Sequence[float], float]],
) -> bytes:
    """foxglove_msgs/ImageAnnotations, every annotation stamped (sec, nanosec), no texts.

    ``circles``: (position (2,), diameter, thickness, fill RGBA, outline RGBA);
    ``points``: (type, points (N, 2), outline RGBA, outline_colors (M, 4), fill RGBA, thickness).
    """
    w = CdrWriter()
    w.u32(len(circles))
    for position, diameter, thickness, fill, outline in circles:
        w.stamp(sec, nanosec)
        w.f64s((*position.tolist(), diameter, thickness, *fill, *outline))
    w.u32(len(points))
    for kind, xy, outline, outline_colors, fill, thickness in points:
        w.stamp(sec, nanosec)
        w.u8(kind)
        xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
        w.u32(len(xy))
        if len(xy):
            w.f64s(xy)
        w.f64s(outline)
        colors = np.asarray(outline_colors, dtype=np.float64).reshape(-1, 4)
        w.u32(len(colors))
        if len(colors):
            w.f64s(colors)
        w.f64s((*fill, thickness))
    w.u32(0)  # texts
    return w.bytes()


def restamped(template: bytes, sec: int, nanosec: int) -> bytes:
    """``template``, a CDR message whose first field is a std_msgs/Header, with its stamp
    replaced (how a constant message such as CameraInfo is written each tick)."""
    out = bytearray(template)
    _STAMP.pack_into(out, _HEADER_BYTES, sec, nanosec)
    return bytes(out)
