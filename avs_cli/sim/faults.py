"""The fault layer: what goes wrong where the camera and the plant are made (issue 11).

Faults are applied to the image the camera renders and to the increments the motors get,
never inside the servo pipeline, which only sees the consequences. Per tick k, at t = k·period:

1. a camera bump due by t moves the camera on its mount (for good), then the camera renders;
2. the scene-side faults, in this order whatever the order the scenario lists them in:
   occlusion (a disc drawn over a marker where the sim
   projects it, or a rectangle), lighting (I' = g·I + o, ramped), motion blur, then pixel
   noise (gaussian or salt and pepper), as light → optics → sensor; then the camera's own
   noise (``camera.noise_std``), which the blur therefore does not smooth;
3. the transport: the frame goes into a short buffer; latency delivers the one ``frames``
   ticks old; a dropped frame (``mode``) repeats the previously delivered one, or is skipped:
   no image reaches the servo at that tick (:attr:`Injected.frame_skipped`; the driver then
   runs the servo's no-frame tick and logs the last delivered image, the one the servo holds).
   The first tick is never dropped (the servo registers its templates on it).

Randomness (noise, drops) comes from the injector's own Generators, seeded from the scenario
seed and a fixed stream key, so that a scenario without faults draws exactly what it drew
before. Each fault is active for start_s <= t < end_s. :class:`FaultInjector` reports what it
did at each tick as a :class:`Injected` (the log's ``/faults/active``).

Pixel noise comes from a bank (:class:`NoiseBank`): an image-sized random draw every tick
costs more than the 10 % of the tick the fault layer may take, so each noise fault draws
``NOISE_BANK_FRAMES`` images' worth of independent samples once, at its first tick, and every
tick reads them through a fresh random view (a stride and an offset). What that preserves and
what it does not is stated in :class:`NoiseBank`.
"""

from __future__ import annotations

import functools
import math
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, NamedTuple, Protocol

import cv2
import numpy as np

#: second entropy word of the fault stream's seed: [scenario seed, FAULT_STREAM]
FAULT_STREAM = 0xFA017
#: a noise fault's own stream: [scenario seed, FAULT_STREAM, NOISE_STREAM, its index in faults:]
NOISE_STREAM = 0x401
#: images' worth of samples in a noise fault's bank (4 MB at 512 x 512; drawn once per run)
NOISE_BANK_FRAMES = 8


@dataclass(frozen=True)
class Window:
    start_s: float
    end_s: float

    def active(self, t_s: float) -> bool:
        return self.start_s <= t_s < self.end_s


@dataclass(frozen=True)
class Occlusion:
    window: Window
    markers: tuple[int, ...] = ()
    region_px: tuple[int, int, int, int] | None = None
    grey: int = 217
    cover_scale: float = 1.5
    kind: str = "occlusion"


@dataclass(frozen=True)
class Noise:
    window: Window
    model: Literal["gaussian", "salt_pepper"] = "gaussian"
    std: float = 0.0
    rate: float = 0.0
    kind: str = "noise"


@dataclass(frozen=True)
class Lighting:
    window: Window
    gain: float = 1.0
    offset: float = 0.0
    ramp_s: float = 0.0
    kind: str = "lighting"

    def level(self, t_s: float) -> float:
        """Strength in [0, 1]: ramped up after start_s and down before end_s."""
        if self.ramp_s <= 0.0:
            return 1.0
        up = (t_s - self.window.start_s) / self.ramp_s
        down = (self.window.end_s - t_s) / self.ramp_s
        return float(min(1.0, max(0.0, min(up, down))))


#: up to this many taps an oblique blur filters its bounding box densely (at most 8 x 8, below
#: the size where cv2.filter2D turns to its DFT): measured at 512 x 512, that is 0.02-0.06 ms
#: faster than the shifted sums up to 7 taps, level at 8-9, slower beyond
DENSE_MAX_TAPS = 8


@dataclass(frozen=True)
class Blur:
    window: Window
    length_px: int = 2
    angle_deg: float = 0.0
    kind: str = "blur"

    def kernel(self) -> np.ndarray:
        """A normalised line kernel of ``length_px`` at ``angle_deg``."""
        return _line_filter(self.length_px, self.angle_deg).kernel.copy()

    def apply(self, image: np.ndarray, in_place: bool = False,
              drawn: tuple[int, int, int, int] | None = None) -> np.ndarray:
        """``image`` filtered with :meth:`kernel` (correlation, borders replicated), uint8;
        with ``in_place``, ``image`` itself may be changed and returned (the fault layer owns
        its renders), which spares filling a new image where the surround is flat. ``drawn``
        (x, y, w, h) [px], if given, holds every pixel that differs from the others' one grey
        level (the renderer says where it drew: :meth:`World.drawn_box`), which spares
        finding them.

        The taps are equal, so the filter is the sum of the image shifted to each tap, divided
        by their count. Three ways, by what is fastest (medians at 512 x 512,
        ``benchmarks/blur_speed.py``):

        - one row or one column of taps (angles near 0 or 90 deg): a box filter, whose cost
          does not grow with the length;
        - up to :data:`DENSE_MAX_TAPS` taps: :func:`cv2.filter2D` over the kernel's bounding
          box (at most 8 x 8, so never its DFT);
        - more: a plan made once per length and angle (:func:`_sum_plan`). The taps of a line
          repeat in a few patterns, so the sum over a run of taps is the sum over two shorter
          runs, shifted, and a run that occurs twice is summed once: up to 31 px, at most 8
          additions of whole uint16 images (exact), then one scaling by 1/taps rounded to
          uint8; the image is bordered (replicated) once.

        Why: :func:`cv2.filter2D` turns to its DFT for kernels from about 11 x 11 up (the
        whole kernel from 15 px; its bounding box from ~21 px at oblique angles), 3.4-4.2 ms.
        Measured at load ~1.1 on two cores: the sums 0.39-0.55 ms for 11-31 px (~0.03 ms an
        addition, plus ~0.15 ms to border and widen the image and to scale the sum), filter2D
        below its DFT 0.21-0.54 ms (7-11 px), the box 0.32-0.46 ms.

        A flat surround is not filtered (:func:`_surround`): where every pixel within the
        kernel's reach has one grey level, the result is that level's. When the image's
        corners agree, the pixels that differ from them are found (their bounding box, read
        4 pixels at a time, 0.025-0.046 ms at 512 x 512) and only that box, widened by the
        kernel's size, is filtered; the rest is filled. A noise-free render of the paper's
        target, 177 x 177 px of 512 x 512, is filtered over 14-18 % of its pixels. The result
        is bit for bit that of filtering the whole image (a test); a noisy image costs the
        corner check only (the camera's own noise is added after the faults).

        Every way equals filtering with the kernel up to the rounding of a sum that falls on a
        half (1 grey level at most).
        """
        line = _line_filter(self.length_px, self.angle_deg)
        surround = _surround(image, line, drawn)
        if surround is None:
            return _filter(image, line)
        (top, bottom, left, right), (inner_top, inner_left, height, width) = surround
        level = int(image[0, 0])
        blurred = _blurred_level(self.length_px, self.angle_deg, level)
        if in_place and blurred == level:
            out = image  # every pixel outside the exact part is ``level`` and stays it
        else:
            out = np.full_like(image, blurred)
        if height and width:
            exact = _exact_part(image[top:bottom, left:right], line, (inner_top, inner_left, height, width))
            out[top + inner_top:top + inner_top + height, left + inner_left:left + inner_left + width] = exact
        return out


def _exact_part(crop: np.ndarray, line: _LineFilter, part: _Box) -> np.ndarray:
    """``part`` (top, left, height, width) of ``crop`` filtered, a new array. Where the part
    lies the kernel's reach inside the crop on every side (the crop was not clipped by the
    image's border), the sums read the crop itself: no border, and only the part is summed
    (:func:`_sum_shifted` with ``bordered=True``, ~20 % fewer pixels than the whole crop at
    31 px); otherwise the crop is filtered whole, its border replicated as the image's."""
    top, left, height, width = part
    (kh, kw), (ax, ay) = line.taps.shape, line.anchor
    inside = (top == ay and left == ax and crop.shape[0] - top - height == kh - 1 - ay
              and crop.shape[1] - left - width == kw - 1 - ax)
    if inside and not line.box and cv2.countNonZero(line.taps) > DENSE_MAX_TAPS and crop.ndim == 2:
        return _sum_shifted(crop, line, bordered=True)
    return _filter(crop, line)[top:top + height, left:left + width]


@functools.lru_cache(maxsize=1024)
def _blurred_level(length_px: int, angle_deg: float, level: int) -> int:
    """What the blur makes of a flat ``level``: filtered as any image is (it is ``level``
    itself unless the scaling rounds otherwise), so that a filled pixel is bit for bit a
    filtered one."""
    return int(_filter(np.full((1, 1), level, np.uint8), _line_filter(length_px, angle_deg))[0, 0])


#: filter only the pixels near what differs from a flat surround when they are at most this
#: share of the image (above it, the bounding and filling cost more than they save)
SURROUND_MAX_SHARE = 0.5


_Box = tuple[int, int, int, int]


def _surround(image: np.ndarray, line: _LineFilter, drawn: _Box | None = None) -> tuple[_Box, _Box] | None:
    """Where a blur must filter, if ``image`` (grey) is flat around what it shows: the crop to
    filter (top, bottom, left, right) and, inside that crop, the part of its result that is
    exact (top, left, height, width); None to filter the whole image.

    ``drawn`` (x, y, w, h), if given, is a box that holds every pixel off the surround's level
    (where the renderer drew): used instead of reading the image to find them when it leaves
    the top-left pixel out, which then shows the level.

    The pixels that differ from the corners' level lie in a box B. Output pixel p reads input
    p + d for the taps' offsets d in [-a, k - 1 - a] (k the kernel's bounding box, a its
    anchor, per axis), so it differs from the level only if p lies in B widened by k - 1 - a
    before and a after: the exact part. Those pixels read B widened by k - 1 on both sides:
    the crop (clipped to the image, whose border the filter replicates as for the whole
    image), so that no pixel of the exact part reads past the crop but at the image's border.
    """
    if image.ndim != 2:
        return None
    rows, cols = image.shape
    if drawn is not None and (drawn[2] == 0 or drawn[3] == 0 or drawn[0] > 0 or drawn[1] > 0):
        found = drawn if drawn[2] and drawn[3] else None
    else:
        level = image[0, 0]
        if image[0, -1] != level or image[-1, 0] != level or image[-1, -1] != level:
            return None
        found = _differing_box(image, int(level))
    if found is None:  # one grey level everywhere
        return (0, 0, 0, 0), (0, 0, 0, 0)
    x, y, w, h = found
    (kh, kw), (ax, ay) = line.taps.shape, line.anchor
    top, bottom = max(0, y - (kh - 1)), min(rows, y + h + kh - 1)
    left, right = max(0, x - (kw - 1)), min(cols, x + w + kw - 1)
    if (bottom - top) * (right - left) > SURROUND_MAX_SHARE * rows * cols:
        return None
    exact_top, exact_bottom = max(0, y - (kh - 1 - ay)), min(rows, y + h + ay)
    exact_left, exact_right = max(0, x - (kw - 1 - ax)), min(cols, x + w + ax)
    return ((top, bottom, left, right),
            (exact_top - top, exact_left - left, exact_bottom - exact_top, exact_right - exact_left))


#: the grey level repeated in the 4 bytes of a uint32
_BYTES_OF_ONE = 0x01010101


def _differing_box(image: np.ndarray, level: int) -> tuple[int, int, int, int] | None:
    """(x, y, w, h) of a box holding every pixel of ``image`` (grey uint8) other than ``level``,
    None if there is none. Read 4 pixels at a time as one int32 where the rows allow (OpenCV's
    comparison and bounding box of the words: 0.025 ms at 512 x 512 in the cache, 0.046 out of
    it, where the bytes take 0.08 and a numpy scan of 8-byte words 0.034 and 0.079): the box is
    then widened to whole words, which only makes it larger."""
    rows, cols = image.shape
    if cols % 4 or not image.flags.c_contiguous or image.size < 64:
        # numpy, not OpenCV: OpenCV takes an array of up to 4 elements for a scalar
        differs = image != level
        in_rows = np.flatnonzero(differs.any(axis=1))
        if in_rows.size == 0:
            return None
        in_cols = np.flatnonzero(differs[in_rows[0]:in_rows[-1] + 1].any(axis=0))
        x0, y0 = int(in_cols[0]), int(in_rows[0])
        return x0, y0, int(in_cols[-1]) + 1 - x0, int(in_rows[-1]) + 1 - y0
    word = int(np.array([level * _BYTES_OF_ONE], np.uint32).view(np.int32)[0])
    x, y, w, h = cv2.boundingRect(cv2.compare(image.view(np.int32), word, cv2.CMP_NE))
    return None if w == 0 else (4 * x, y, 4 * w, h)


def _filter(image: np.ndarray, line: _LineFilter) -> np.ndarray:
    """``image`` correlated with ``line.kernel``, borders replicated: the fastest way for its
    taps (:meth:`Blur.apply`)."""
    if line.box:
        ksize = (line.taps.shape[1], line.taps.shape[0])
        return cv2.boxFilter(image, -1, ksize, anchor=line.anchor, borderType=cv2.BORDER_REPLICATE)
    if cv2.countNonZero(line.taps) <= DENSE_MAX_TAPS:
        return cv2.filter2D(image, -1, line.taps, anchor=line.anchor, borderType=cv2.BORDER_REPLICATE)
    return _sum_shifted(image, line)


class _Add(NamedTuple):
    """One step of a sum plan, in the frame of the bordered image: buffer ``out`` gets buffer
    ``a`` plus buffer ``b`` read ``b_at`` (rows, cols) further, over the pixels whose taps all
    fall inside: ``low`` from the top left, ``high`` from the bottom right. A buffer holds the
    sum over some taps indexed by where its first tap falls, so ``a`` (the first taps) is read
    where it is written: the sum may be made in place. Buffer 0 starts with the image."""

    a: int
    b: int
    b_at: tuple[int, int]
    low: tuple[int, int]
    high: tuple[int, int]
    out: int


class _SumPlan(NamedTuple):
    steps: tuple[_Add, ...]
    first: tuple[int, int]  # (row, col) of the first tap in the kernel's bounding box
    buffers: int


class _LineFilter(NamedTuple):
    kernel: np.ndarray  # (size, size) float32, anchored at its centre
    taps: np.ndarray  # its bounding box
    anchor: tuple[int, int]  # (x, y) of the kernel's centre in ``taps``
    box: bool  # one row or one column of taps
    plan: _SumPlan  # the sum of the taps, as additions of shifted sums


@functools.lru_cache(maxsize=64)
def _line_filter(length_px: int, angle_deg: float) -> _LineFilter:
    """The blur's kernel, made once per length and angle, and how to filter with it."""
    size = length_px if length_px % 2 else length_px + 1
    k = np.zeros((size, size), np.float32)
    c = (size - 1) / 2.0
    a = math.radians(angle_deg)
    half = (length_px - 1) / 2.0
    p0 = (int(round(c - half * math.cos(a))), int(round(c + half * math.sin(a))))
    p1 = (int(round(c + half * math.cos(a))), int(round(c - half * math.sin(a))))
    cv2.line(k, p0, p1, 1.0, 1)
    k /= k.sum()
    k.setflags(write=False)
    rows, cols = np.nonzero(k)
    taps = k[rows.min():rows.max() + 1, cols.min():cols.max() + 1]
    centre = size // 2
    return _LineFilter(k, taps, (centre - int(cols.min()), centre - int(rows.min())),
                       min(taps.shape) == 1 and bool(np.all(taps > 0)), _sum_plan(taps))


_Taps = tuple[tuple[int, int], ...]  # (row, col) of each tap, from the first one


def _from_first(taps: _Taps) -> _Taps:
    row0, col0 = taps[0]
    return tuple((r - row0, c - col0) for r, c in taps)


def _sum_plan(taps: np.ndarray) -> _SumPlan:
    """How to sum the image shifted to each tap of ``taps`` with few whole-image additions.

    The taps are ordered along the line (one per column, or one per row when the line is
    steeper than 45 deg); the sum over a run of consecutive taps is the sum over its two
    parts, split where the fewest distinct runs have to be summed (runs with the same shape
    are summed once and shifted). The split is chosen per shape, by trying every one. Then
    buffers are given by liveness, in place where the first part is not needed again: each
    buffer costs cache (a 512 x 512 uint16 image is 0.5 MB; beyond four, the sums slow down
    by half).
    """
    rows, cols = np.nonzero(taps)
    along_cols = taps.shape[1] >= taps.shape[0]
    ordered = tuple(sorted(zip(rows.tolist(), cols.tolist(), strict=True),
                           key=lambda t: (t[1], t[0]) if along_cols else t))
    best: dict[_Taps, tuple[frozenset[_Taps], int]] = {}

    def choose(run: _Taps) -> frozenset[_Taps]:
        if len(run) == 1:
            return frozenset()
        if run not in best:
            options = []
            for m in range(1, len(run)):
                made = frozenset([run]) | choose(_from_first(run[:m])) | choose(_from_first(run[m:]))
                options.append((len(made), abs(2 * m - len(run)), m, made))
            _, _, m, made = min(options, key=lambda o: o[:3])
            best[run] = (made, m)
        return best[run][0]

    sums: list[tuple[int, int, tuple[int, int], tuple[int, int], tuple[int, int]]] = []
    node_of: dict[_Taps, int] = {}  # node 0 is the bordered image, sum i makes node i + 1

    def emit(run: _Taps) -> int:
        if len(run) == 1:
            return 0
        if run not in node_of:
            m = best[run][1]
            a, b = emit(_from_first(run[:m])), emit(_from_first(run[m:]))
            low = (-min(r for r, _ in run), -min(c for _, c in run))
            high = (max(r for r, _ in run), max(c for _, c in run))
            sums.append((a, b, run[m], low, high))
            node_of[run] = len(sums)
        return node_of[run]

    whole = _from_first(ordered)
    choose(whole)
    emit(whole)
    last_use = {n: i for i, (a, b, *_) in enumerate(sums) for n in (a, b)}
    buffer_of: dict[int, int] = {0: 0}
    free: list[int] = []
    steps: list[_Add] = []
    for i, (a, b, b_at, low, high) in enumerate(sums):
        if last_use[a] == i and a != b:
            out = buffer_of[a]  # same pixel read and written: safe in place
        else:
            out = free.pop() if free else max(buffer_of.values()) + 1
            if last_use[a] == i:
                free.append(buffer_of[a])
        if last_use[b] == i and b != a:
            free.append(buffer_of[b])
        buffer_of[i + 1] = out
        steps.append(_Add(buffer_of[a], buffer_of[b], b_at, low, high, out))
    return _SumPlan(tuple(steps), ordered[0], 1 + max(buffer_of.values()))


#: per thread, the uint16 buffers of the last image shape and plan filtered: new buffers every
#: call cost more than the sums (the pages of ~4 MB are faulted in again each time, 1-2 ms)
_WORKSPACE = threading.local()


def _buffers(shape: tuple[int, int], count: int) -> list[np.ndarray]:
    """``count`` uint16 images of ``shape``: views of flat buffers kept for the next call,
    grown only when a call needs more (a blur of a moving target's crop asks for a new shape
    every tick)."""
    size = shape[0] * shape[1]
    held = [flat for flat in getattr(_WORKSPACE, "buffers", []) if flat.size >= size]
    held.extend(np.empty(size, np.uint16) for _ in range(count - len(held)))
    _WORKSPACE.buffers = held
    return [flat[:size].reshape(shape) for flat in held[:count]]


def _sum_shifted(image: np.ndarray, line: _LineFilter, bordered: bool = False) -> np.ndarray:
    """``image`` correlated with ``line.kernel`` by ``line.plan``: exact uint16 sums (31 taps
    of 255 fit) in reused buffers, the image bordered (replicated) and widened once, scaled by
    1/taps and rounded to uint8 at the end. Adding uint8 to uint16 directly costs ten times
    more than uint16 to uint16. A colour image is summed one channel at a time.

    With ``bordered``, ``image`` already holds its border: the kernel's bounding box less one
    around what is wanted (the anchor's side first), and the result is the inner part only,
    smaller than ``image`` by that."""
    if image.ndim == 3:
        return cv2.merge([_sum_shifted(channel, line, bordered) for channel in cv2.split(image)])
    kh, kw = line.taps.shape
    if bordered:
        height, width = image.shape[0] - (kh - 1), image.shape[1] - (kw - 1)
        padded_shape = image.shape
    else:
        height, width = image.shape
        padded_shape = (height + kh - 1, width + kw - 1)
    buffers = _buffers(padded_shape, line.plan.buffers)
    if bordered:
        np.copyto(buffers[0], image)
    else:
        # border the uint8 image, then widen it: 0.064 ms, against 0.077 widening first (512 x 512)
        top_rows, left_cols = line.anchor[1], line.anchor[0]
        np.copyto(buffers[0], cv2.copyMakeBorder(image, top_rows, kh - 1 - top_rows, left_cols,
                                                 kw - 1 - left_cols, cv2.BORDER_REPLICATE))
    for step in line.plan.steps:
        row0, row1 = step.low[0], padded_shape[0] - step.high[0]
        col0, col1 = step.low[1], padded_shape[1] - step.high[1]
        b_row, b_col = step.b_at
        cv2.add(buffers[step.a][row0:row1, col0:col1],
                buffers[step.b][row0 + b_row:row1 + b_row, col0 + b_col:col1 + b_col],
                dst=buffers[step.out][row0:row1, col0:col1])
    first_row, first_col = line.plan.first
    total = buffers[line.plan.steps[-1].out][first_row:first_row + height, first_col:first_col + width]
    return cv2.convertScaleAbs(total, alpha=1.0 / cv2.countNonZero(line.taps))


@dataclass(frozen=True)
class DropFrames:
    """Each tick, with probability ``rate``, the frame is lost: ``repeat`` delivers the previous
    one again, ``skip`` delivers none."""

    window: Window
    rate: float = 0.0
    mode: Literal["repeat", "skip"] = "repeat"
    kind: str = "drop_frames"


@dataclass(frozen=True)
class Latency:
    window: Window
    frames: int = 1
    kind: str = "latency"


@dataclass(frozen=True)
class CameraBump:
    """At ``window.start_s`` the camera moves by c_T_c' (4, 4) in its own frame."""

    window: Window
    c_T_bumped: np.ndarray
    kind: str = "camera_bump"


@dataclass(frozen=True)
class Actuator:
    """``joint``: index among the controlled joints; ``offset_rad`` per tick."""

    window: Window
    joint: int
    stuck: bool = False
    gain: float = 1.0
    offset_rad: float = 0.0
    kind: str = "actuator"


Fault = Occlusion | Noise | Lighting | Blur | DropFrames | Latency | CameraBump | Actuator


def bump_transform(translation_m, rotation_deg) -> np.ndarray:
    """c_T_c' (4, 4) of a translation [m] and a rotation vector [deg], both in the camera frame."""
    T = np.eye(4)
    T[:3, :3], _ = cv2.Rodrigues(np.radians(np.asarray(rotation_deg, float)).reshape(3, 1))
    T[:3, 3] = translation_m
    return T


class NoiseBank:
    """A noise fault's samples, drawn once, and a fresh view of them per tick.

    At the first tick, ``frames`` x H x W independent samples of the fault's per-pixel noise
    (gaussian: round(std·z), z ~ N(0, 1); salt_pepper: +255 with probability rate/2, -255 with
    rate/2, else 0) are drawn from the fault's own Generator and kept as one flat stream of
    L = frames·H·W, split into its positive and negative parts (uint8). At every tick the same
    Generator picks a stride p in [W, 2W) and an offset o in [0, L - (H - 1)·p - W]: pixel
    (i, j) gets sample o + i·p + j (a strided view: nothing is copied), and
    I' = sat(sat(I + n⁺) - n⁻), which is sat(I + n) exactly, since one of the parts is zero.

    Preserved: each pixel's value at a tick is one bank sample, so its marginal is exactly the
    noise's (a rounded gaussian of ``std``; salt or pepper at ``rate``); within a frame every
    pixel has its own sample (p >= W: rows never overlap), so pixels are independent; the same
    pixel at two ticks gets the same sample only if o + i·p repeats (about 1 in 10^6 at
    512 x 512), so its values over time are uncorrelated. Not preserved: independence between
    ticks as wholes. Every tick reads the same L samples, so a row's samples at one tick lie,
    with probability about p/(frames·W) (1/8 to 1/4), partly in some row of another tick,
    shifted along it. A whole frame is a rigidly shifted copy of another (by at most d px)
    only when the two ticks draw the same stride and one of (2d + 1)² offsets: at 512 x 512
    and d = 3, about 7e-8 per pair of ticks, so a template match is not pulled by its own
    noise coming back. Same seed, same images.
    """

    def __init__(self, fault: Noise, rng: np.random.Generator, shape: tuple[int, ...], frames: int) -> None:
        self.shape = shape
        height, width = shape
        self._count = frames * height * width
        if fault.model == "gaussian":
            noise = rng.standard_normal(self._count, dtype=np.float32)
            noise *= np.float32(fault.std)
            np.rint(noise, out=noise)
            np.clip(noise, -255.0, 255.0, out=noise)
        else:
            draw = rng.random(self._count, dtype=np.float32)
            noise = np.where(draw < fault.rate / 2, -255.0, np.where(draw < fault.rate, 255.0, 0.0))
        self._plus = np.maximum(noise, 0.0).astype(np.uint8)
        self._minus = np.maximum(-noise, 0.0).astype(np.uint8)
        self._rng = rng

    def apply(self, image: np.ndarray) -> np.ndarray:
        """``image`` (uint8, the bank's shape) with this tick's view of the noise."""
        height, width = self.shape
        stride = int(self._rng.integers(width, 2 * width))
        offset = int(self._rng.integers(self._count - (height - 1) * stride - width + 1))
        # views (numpy checks they lie inside the stream: the last sample is offset +
        # (H - 1)·stride + W - 1 <= L - 1); the constructor, as it costs a tenth of as_strided
        plus = np.ndarray((height, width), np.uint8, self._plus, offset, (stride, 1))
        minus = np.ndarray((height, width), np.uint8, self._minus, offset, (stride, 1))
        out = cv2.add(image, plus)  # uint8 arithmetic saturates at 0 and 255
        return cv2.subtract(out, minus, dst=out)


@dataclass(frozen=True)
class Injected:
    """What the injector did at one tick (see the module docstring)."""

    step: int
    active: tuple[str, ...]
    level: tuple[float, ...]
    image_age_ticks: int
    frame_repeated: bool
    occluded_markers: tuple[int, ...]
    #: no image reached the servo at this tick (the image returned is the last delivered one)
    frame_skipped: bool = False
    #: a camera bump moved the camera on its mount at this tick (before it rendered)
    camera_bumped: bool = False


class FaultedWorld(Protocol):
    """What the injector needs of the plant (:class:`~avs_cli.sim.world.World` has it)."""

    def project_markers(self) -> np.ndarray: ...  # (4, 2) [px] true marker centres
    def marker_radius_px(self) -> np.ndarray: ...  # (4,) [px] their projected radii
    def bump_camera(self, c_T_bumped: np.ndarray) -> None: ...
    def drawn_box(self) -> tuple[int, int, int, int] | None: ...  # where the last render drew, if known


#: the order the scene-side faults act on the image: what is in front of the target, the light,
#: the optics, the sensor (the camera's own noise comes after all of them)
_IMAGE_ORDER: dict[type, int] = {Occlusion: 1, Lighting: 2, Blur: 3, Noise: 4}


class FaultInjector:
    """Applies a scenario's faults, tick by tick. Stateful (the frame buffer, the bumps done,
    the random stream); one per run."""

    def __init__(self, faults: tuple[Fault, ...], seed: int, period_s: float) -> None:
        self.faults = faults
        self.period_s = period_s
        self._rng = np.random.default_rng([int(seed), FAULT_STREAM])
        depth = 1 + max((f.frames for f in faults if isinstance(f, Latency)), default=0)
        self._frames: deque[tuple[int, np.ndarray]] = deque(maxlen=depth)
        self._delivered: tuple[int, np.ndarray] | None = None
        self._bumped: set[int] = set()
        self._seed = int(seed)
        self._banks: dict[int, NoiseBank] = {}
        # the scene-side faults as light -> optics -> sensor, whatever order the scenario lists
        # them in (stable: two of a kind keep theirs); the others do not touch the image
        self._order = sorted(range(len(faults)), key=lambda i: _IMAGE_ORDER.get(type(faults[i]), 0))

    def observe(self, k: int, world: FaultedWorld, render: Callable[[], np.ndarray],
                sensor: Callable[[np.ndarray], np.ndarray] | None = None) -> tuple[np.ndarray, Injected]:
        """The image the servo gets at tick k, and what was done to it. ``world`` is the open
        :class:`~avs_cli.sim.world.World` (bumps, marker projections); ``render`` renders it
        into a new image each call, which the faults may change in place (``World.render`` does);
        ``sensor`` (the scenario's own camera noise) is applied after the scene-side faults,
        as the sensor sees the light the optics let through, before the transport."""
        t = k * self.period_s
        active: list[str] = []
        level: list[float] = []
        bumped = False
        for i, f in enumerate(self.faults):
            if isinstance(f, CameraBump) and t >= f.window.start_s and i not in self._bumped:
                world.bump_camera(f.c_T_bumped)
                self._bumped.add(i)
                bumped = True
        image = render()
        # where the render drew (outside it, one grey level), while the faults keep that true;
        # only the world's own render is known to have drawn there
        own = world is not None and getattr(render, "__self__", None) is world and hasattr(world, "drawn_box")
        drawn = world.drawn_box() if own else None
        occluded: list[int] = []
        for i in self._order:
            f = self.faults[i]
            if isinstance(f, CameraBump):
                if i in self._bumped:
                    active.append(f"{f.kind}[{i}]")
                    level.append(1.0)
                continue
            if isinstance(f, Actuator) or not f.window.active(t):
                continue
            strength = 1.0
            if isinstance(f, Occlusion):
                image = self._occlude(image, f, world, occluded)
                drawn = None
            elif isinstance(f, Lighting):
                strength = f.level(t)
                gain = 1.0 + strength * (f.gain - 1.0)
                # saturating (0..255), rounded: what a sensor's clipped response does
                image = cv2.addWeighted(image, gain, image, 0.0, strength * f.offset)  # flat stays flat
            elif isinstance(f, Blur):
                image, drawn = f.apply(image, in_place=True, drawn=drawn), None
            elif isinstance(f, Noise):
                image, drawn = self._bank(i, f, image.shape).apply(image), None
            if not isinstance(f, (DropFrames, Latency)):
                active.append(f"{f.kind}[{i}]")
                level.append(strength)
        if sensor is not None:
            image = sensor(image)
        image, age, repeated, skipped = self._transport(k, t, image, active, level)
        injected = Injected(k, tuple(active), tuple(level), age, repeated, tuple(sorted(set(occluded))), skipped,
                            bumped)
        return image, injected

    def command(self, t_s: float, increment_rad: np.ndarray) -> tuple[np.ndarray, list[str]]:
        """The increments (6,) [rad] the motors get at t_s, and the actuator faults active."""
        u = np.array(increment_rad, float)
        active = []
        for i, f in enumerate(self.faults):
            if isinstance(f, Actuator) and f.window.active(t_s):
                u[f.joint] = 0.0 if f.stuck else f.gain * u[f.joint] + f.offset_rad
                active.append(f"{f.kind}[{i}]")
        return u, active

    def actuator_active(self, t_s: float) -> list[str]:
        return [f"{f.kind}[{i}]" for i, f in enumerate(self.faults)
                if isinstance(f, Actuator) and f.window.active(t_s)]

    # ---- the individual faults ---------------------------------------------------------
    def _occlude(self, image: np.ndarray, f: Occlusion, world: FaultedWorld, occluded: list[int]) -> np.ndarray:
        image = image.copy()
        if f.region_px is not None:
            col, row, width, height = f.region_px
            image[row:row + height, col:col + width] = f.grey
            return image
        centres = world.project_markers()
        radii = world.marker_radius_px()
        for m in f.markers:
            c = centres[m]
            if not np.all(np.isfinite(c)):
                continue
            r = int(math.ceil(f.cover_scale * radii[m]))
            cv2.circle(image, (int(round(c[0])), int(round(c[1]))), r, int(f.grey), -1, lineType=cv2.LINE_8)
            occluded.append(m)
        return image

    def _bank(self, i: int, f: Noise, shape: tuple[int, ...]) -> NoiseBank:
        bank = self._banks.get(i)
        if bank is None or bank.shape != shape:
            rng = np.random.default_rng([self._seed, FAULT_STREAM, NOISE_STREAM, i])
            bank = self._banks[i] = NoiseBank(f, rng, shape, NOISE_BANK_FRAMES)
        return bank

    def _transport(self, k, t, image, active, level) -> tuple[np.ndarray, int, bool, bool]:
        self._frames.append((k, image))
        source_k, frame = self._frames[-1]
        for i, f in enumerate(self.faults):
            if isinstance(f, Latency) and f.window.active(t):
                source_k, frame = self._frames[max(0, len(self._frames) - 1 - f.frames)]
                active.append(f"{f.kind}[{i}]")
                level.append(1.0)
        repeated = skipped = False
        for i, f in enumerate(self.faults):
            if isinstance(f, DropFrames) and f.window.active(t):
                active.append(f"{f.kind}[{i}]")
                level.append(1.0)
                if self._delivered is not None and self._rng.random() < f.rate:
                    source_k, frame = self._delivered
                    repeated = f.mode == "repeat"
                    skipped = skipped or f.mode == "skip"
        if skipped:  # nothing new delivered: the servo holds the last image
            repeated = False
        self._delivered = (source_k, frame)
        return frame, k - source_k, repeated, skipped
