"""The fault layer: what goes wrong where the camera and the plant are made (issue 11).

Faults are applied to the image the camera renders and to the increments the motors get,
never inside the servo pipeline, which only sees the consequences. Per tick k, at t = k·period:

1. a camera bump due by t moves the camera on its mount (for good), then the camera renders;
2. the scene-side faults, in this order: occlusion (a disc drawn over a marker where the sim
   projects it, or a rectangle), lighting (I' = g·I + o, ramped), motion blur, then pixel
   noise (gaussian or salt and pepper), as light → optics → sensor;
3. the transport: the frame goes into a short buffer; latency delivers the one ``frames``
   ticks old, a dropped frame repeats the previously delivered one.

Randomness (noise, drops) comes from the injector's own Generator, seeded from the scenario
seed and a fixed stream key, so that a scenario without faults draws exactly what it drew
before. Each fault is active for start_s <= t < end_s. :class:`FaultInjector` reports what it
did at each tick as a :class:`Injected` (the log's ``/faults/active``).
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass
from typing import Literal, Protocol

import cv2
import numpy as np

#: second entropy word of the fault stream's seed: [scenario seed, FAULT_STREAM]
FAULT_STREAM = 0xFA017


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


@dataclass(frozen=True)
class Blur:
    window: Window
    length_px: int = 2
    angle_deg: float = 0.0
    kind: str = "blur"

    def kernel(self) -> np.ndarray:
        """A normalised line kernel of ``length_px`` at ``angle_deg``."""
        size = self.length_px if self.length_px % 2 else self.length_px + 1
        k = np.zeros((size, size), np.float32)
        c = (size - 1) / 2.0
        a = math.radians(self.angle_deg)
        half = (self.length_px - 1) / 2.0
        p0 = (int(round(c - half * math.cos(a))), int(round(c + half * math.sin(a))))
        p1 = (int(round(c + half * math.cos(a))), int(round(c - half * math.sin(a))))
        cv2.line(k, p0, p1, 1.0, 1)
        return k / k.sum()


@dataclass(frozen=True)
class DropFrames:
    window: Window
    rate: float = 0.0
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


@dataclass(frozen=True)
class Injected:
    """What the injector did at one tick (see the module docstring)."""

    step: int
    active: tuple[str, ...]
    level: tuple[float, ...]
    image_age_ticks: int
    frame_repeated: bool
    occluded_markers: tuple[int, ...]


class FaultedWorld(Protocol):
    """What the injector needs of the plant (:class:`~avs_cli.sim.world.World` has it)."""

    def project_markers(self) -> np.ndarray: ...  # (4, 2) [px] true marker centres
    def marker_radius_px(self) -> np.ndarray: ...  # (4,) [px] their projected radii
    def bump_camera(self, c_T_bumped: np.ndarray) -> None: ...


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

    def observe(self, k: int, world: FaultedWorld, render: Callable[[], np.ndarray]) -> tuple[np.ndarray, Injected]:
        """The image the servo gets at tick k, and what was done to it. ``world`` is the open
        :class:`~avs_cli.sim.world.World` (bumps, marker projections); ``render`` renders it
        (with the scenario's own camera noise)."""
        t = k * self.period_s
        active: list[str] = []
        level: list[float] = []
        for i, f in enumerate(self.faults):
            if isinstance(f, CameraBump) and t >= f.window.start_s and i not in self._bumped:
                world.bump_camera(f.c_T_bumped)
                self._bumped.add(i)
        image = render()
        occluded: list[int] = []
        for i, f in enumerate(self.faults):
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
            elif isinstance(f, Lighting):
                strength = f.level(t)
                gain = 1.0 + strength * (f.gain - 1.0)
                # saturating (0..255), rounded: what a sensor's clipped response does
                image = cv2.addWeighted(image, gain, image, 0.0, strength * f.offset)
            elif isinstance(f, Blur):
                image = cv2.filter2D(image, -1, f.kernel(), borderType=cv2.BORDER_REPLICATE)
            elif isinstance(f, Noise):
                image = self._noise(image, f)
            if not isinstance(f, (DropFrames, Latency)):
                active.append(f"{f.kind}[{i}]")
                level.append(strength)
        image, age, repeated = self._transport(k, t, image, active, level)
        return image, Injected(k, tuple(active), tuple(level), age, repeated, tuple(sorted(set(occluded))))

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

    def _noise(self, image: np.ndarray, f: Noise) -> np.ndarray:
        # OpenCV's generator fills the image-sized array (3-4x faster than numpy's), seeded at
        # every tick from the injector's own stream: the same scenario and seed, the same noise
        cv2.setRNGSeed(int(self._rng.integers(2**31)))
        if f.model == "gaussian":
            noise = np.empty(image.shape, np.float32)
            cv2.randn(noise, 0.0, f.std)
            return cv2.add(image, noise, dtype=cv2.CV_8U)  # rounded and saturated to 0..255
        draw = np.empty(image.shape, np.uint16)
        cv2.randu(draw, 0, 65536)
        hit = draw < int(round(f.rate * 65536))
        image = image.copy()
        image[hit] = np.where(draw[hit] & 1, 255, 0).astype(np.uint8)  # salt or pepper, evenly
        return image

    def _transport(self, k, t, image, active, level) -> tuple[np.ndarray, int, bool]:
        self._frames.append((k, image))
        source_k, frame = self._frames[-1]
        for i, f in enumerate(self.faults):
            if isinstance(f, Latency) and f.window.active(t):
                source_k, frame = self._frames[max(0, len(self._frames) - 1 - f.frames)]
                active.append(f"{f.kind}[{i}]")
                level.append(1.0)
        repeated = False
        for i, f in enumerate(self.faults):
            if isinstance(f, DropFrames) and f.window.active(t):
                active.append(f"{f.kind}[{i}]")
                level.append(1.0)
                if self._delivered is not None and self._rng.random() < f.rate:
                    source_k, frame = self._delivered
                    repeated = True
        self._delivered = (source_k, frame)
        return frame, k - source_k, repeated
