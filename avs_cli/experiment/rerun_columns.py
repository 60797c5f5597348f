"""A log's ticks sent to rerun as columns (``rr.send_columns``), static things once, a blueprint.

``avs replay --rrd/--spawn/--serve`` used to call ``rr.log`` some 40 times per tick; here the
ticks are gathered in blocks of :data:`BLOCK_TICKS` and each entity's block goes out as one
``send_columns`` call on the ``sim_time`` and ``tick`` timelines (the images in blocks of
:data:`IMAGE_BLOCK_TICKS`, one blob column each, the image format logged once). What does
not change over a run is logged once, as static: the resolved scenario (``scenario``), the
desired points, the camera's ``Pinhole`` (from the scenario's true camera model: it only places the image in the 3-D
view, the servo never sees it), the target's plate and markers, the marker and box sizes.

Entities (``world/camera`` is the camera pose in the world, OpenCV frame, so its child
``world/camera/image`` holds the pinhole and the image and the 2-D overlays):

=====================================  ==========================================  ============
entity                                 what                                        from topic
=====================================  ==========================================  ============
``world/camera/image``                 the grey image the servo saw (+ Pinhole)    /camera/image
``world/camera/image/tracked``         tracked points (red where lost)             /avs/step
``world/camera/image/templates``       template boxes around the tracked points    /avs/step
``world/camera/image/desired``         desired points (static)                     /avs/step
``features/{d_x,d_y,lambda,phi}``      x_a and ``features/desired/...``            /avs/step
``errors/point_i``                     ‖x_i − x_id‖ [px]                           /avs/step
``command/{recorded,applied}/<joint>`` u(k) per joint [joint_unit per tick]        /avs/step
``jacobian/{J_a_hat,J_x_hat,..}``      Ĵ_a, Ĵ_x, J_a, J_x entries (row-major)      /avs/step, /truth/step
``jacobian/error/{J_a,J_x}``           ‖Ĵ − J‖_F over time                         /truth/step
``world/camera``, ``world/target``     camera and target poses (exact)             /truth/step or /tf
``world/target/{plate,markers}``       the target's geometry (static)              scenario
``joints/<name>``                      joint positions [rad]                       /joint_states
=====================================  ==========================================  ============

The blueprint: the image with its overlays, the four affine features, the point errors, the
commands and the 3-D view side by side.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Final

import numpy as np

from avs_cli.experiment.scenario import Scenario
from avs_cli.logio.convert import (
    TOPIC_IMAGE,
    TOPIC_JOINT_STATES,
    TOPIC_SERVO_STEP,
    TOPIC_TF,
    TOPIC_TRUTH_STEP,
)
from avs_cli.logio.records import Tick

#: Ticks per send_columns call of every entity but the image.
BLOCK_TICKS: Final = 256
#: Ticks per send_columns call of the image (a 512x512 block of 32: 8 MiB). Sent as soon as
#: they are gathered, so that their memory (and the chunks they are views on) is used again
#: instead of mapped afresh: with blocks of 256 images (64 MiB) the paper log's replay took
#: ~830,000 page faults, 2 s of system time and 0.9 GB of memory (15 Dec 2026, 20:47: 3.6 against 1.8 s).
IMAGE_BLOCK_TICKS: Final = 32
SIM_TIMELINE: Final = "sim_time"
TICK_TIMELINE: Final = "tick"
FEATURE_NAMES: Final = ("d_x", "d_y", "lambda", "phi")
IMAGE: Final = "world/camera/image"
#: What a gathered tick holds in place of an image already sent.
_SENT: Final = np.zeros((0, 0), np.uint8)
#: Colours [RGB] of the drawn points.
TRACKED_RGB: Final = (40, 200, 40)
LOST_RGB: Final = (230, 30, 30)
DESIRED_RGB: Final = (40, 120, 255)
#: How far in front of the camera the image is drawn in the 3-D view [m].
IMAGE_PLANE_M: Final = 0.4


def blueprint(rr: Any) -> Any:
    """Image with overlays and the 3-D view on the left; features, point errors, commands on
    the right."""
    rrb = rr.blueprint
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(
                rrb.Spatial2DView(name="image: tracked, desired, templates", origin=IMAGE),
                rrb.Spatial3DView(name="3-D: camera, image, target", origin="world"),
            ),
            rrb.Vertical(
                rrb.Grid(*(rrb.TimeSeriesView(name=n, origin="features", contents=[f"features/{n}",
                                                                                  f"features/desired/{n}"])
                           for n in FEATURE_NAMES)),
                rrb.TimeSeriesView(name="point errors [px]", origin="errors"),
                rrb.TimeSeriesView(name="commands [joint unit / tick]", origin="command"),
            ),
            column_shares=[1, 1],
        ),
        collapse_panels=True,
    )


def log_static(rr: Any, recording: Any, scenario: Scenario, scenario_yaml: str, topics: frozenset[str],
               first: Tick) -> None:
    """What does not change over the run, once: scenario, pinhole, target, desired points."""
    log = recording.log
    log("scenario", rr.TextDocument(scenario_yaml, media_type="text/plain"), static=True)
    height, width = np.asarray(first.image).shape[:2]
    if TOPIC_IMAGE in topics or TOPIC_SERVO_STEP in topics:
        focal = 0.5 * height / math.tan(math.radians(scenario.camera.fov_deg) / 2.0)
        log(IMAGE, rr.Pinhole(focal_length=focal, width=width, height=height,
                              camera_xyz=rr.ViewCoordinates.RDF, image_plane_distance=IMAGE_PLANE_M), static=True)
    if TOPIC_IMAGE in topics:
        log(IMAGE, rr.Image.from_fields(format=rr.components.ImageFormat(
            width=width, height=height, color_model="L", channel_datatype="U8")), static=True)
    if TOPIC_SERVO_STEP in topics:
        half = scenario.tracker.template_px / 2.0
        log(f"{IMAGE}/desired", rr.Points2D(np.asarray(first.servo.points_desired), colors=[DESIRED_RGB], radii=2.0),
            static=True)
        log(f"{IMAGE}/tracked", rr.Points2D.from_fields(radii=2.0), static=True)
        log(f"{IMAGE}/templates", rr.Boxes2D.from_fields(half_sizes=[[half, half]]), static=True)
    if TOPIC_TRUTH_STEP in topics or TOPIC_TF in topics:
        t = scenario.target
        h = 0.5 * t.marker_spacing_m
        log("world/target/plate", rr.Boxes3D(half_sizes=[[t.size_m / 2, t.size_m / 2, 0.002]],
                                             colors=[(200, 200, 200)]), static=True)
        log("world/target/markers", rr.Points3D([[-h, -h, 0.0], [h, -h, 0.0], [h, h, 0.0], [-h, h, 0.0]],
                                                radii=t.marker_radius_m, colors=[(20, 20, 20)]), static=True)


def image_buffers(rr: Any, images: np.ndarray) -> Any:
    """(T, H·W) uint8 images as rerun's image-buffer column: one Arrow list array over the
    stacked pixels without copying them (rerun's own conversion of an array copies every
    pixel twice: ~0.3 s of the paper log's 0.67 GB). The same array as rerun's conversion
    (a test compares them)."""
    import pyarrow as pa

    count, size = images.shape
    if count * size >= 2**31:  # past a list array's int32 offsets: rerun's own conversion
        return images
    offsets = pa.array((np.arange(count + 1, dtype=np.int64) * size).astype(np.int32))
    pixels = pa.array(np.ascontiguousarray(images, dtype=np.uint8).reshape(-1))
    return pa.ListArray.from_arrays(offsets, pixels, type=rr.components.ImageBufferBatch._ARROW_DATATYPE)


class ColumnWriter:
    """Gathers ticks and sends each entity's block as one ``send_columns`` call."""

    def __init__(self, rr: Any, recording: Any, topics: frozenset[str]) -> None:
        self.rr, self.recording, self.topics = rr, recording, topics
        self.ticks: list[Tick] = []
        self.t_s: list[float] = []
        #: the images not sent yet, with their ticks' times and steps
        self.images: list[np.ndarray] = []
        self.image_t_s: list[float] = []
        self.image_steps: list[int] = []

    def add(self, tick: Tick, t_s: float) -> None:
        if TOPIC_IMAGE in self.topics:
            self.images.append(np.asarray(tick.image))
            self.image_t_s.append(t_s)
            self.image_steps.append(int(tick.servo.step))
            tick = dataclasses.replace(tick, image=_SENT)  # its pixels go with the image block
            if len(self.images) >= IMAGE_BLOCK_TICKS:
                self._flush_images()
        self.ticks.append(tick)
        self.t_s.append(t_s)
        if len(self.ticks) >= BLOCK_TICKS:
            self.flush()

    def _timelines(self, t_s: list[float], steps: list[int]) -> list[Any]:
        return [self.rr.TimeColumn(SIM_TIMELINE, duration=np.asarray(t_s, float)),
                self.rr.TimeColumn(TICK_TIMELINE, sequence=np.asarray(steps, np.int64))]

    def _flush_images(self) -> None:
        if not self.images:
            return
        images = np.stack(self.images)
        buffers = image_buffers(self.rr, images.reshape(len(images), -1))
        self.rr.send_columns(IMAGE, indexes=self._timelines(self.image_t_s, self.image_steps),
                             columns=self.rr.Image.columns(buffer=buffers), recording=self.recording)
        self.images, self.image_t_s, self.image_steps = [], [], []

    def _send(self, entity: str, columns: Any) -> None:
        self.rr.send_columns(entity, indexes=self._indexes, columns=columns, recording=self.recording)

    def _scalars(self, entity: str, values: np.ndarray) -> None:
        self._send(entity, self.rr.Scalars.columns(scalars=np.asarray(values, float)))

    def _matrices(self, entity: str, stack: np.ndarray) -> None:
        """(T, r, n) matrices as r·n time series (row-major entries) in one entity: rerun's
        tensors do not come in columns, and 2,545 single tensor logs cost seconds."""
        T = len(stack)
        size = int(np.prod(stack.shape[1:]))
        self._send(entity, self.rr.Scalars.columns(scalars=stack.reshape(-1).astype(float)).partition([size] * T))

    def flush(self) -> None:
        if not self.ticks:
            return
        self._flush_images()
        rr, ticks, topics = self.rr, self.ticks, self.topics
        T = len(ticks)
        self._indexes = self._timelines(self.t_s, [int(t.servo.step) for t in ticks])
        if TOPIC_SERVO_STEP in topics:
            steps = [t.servo for t in ticks]
            points = np.stack([np.asarray(s.points, float) for s in steps])  # (T, P, 2)
            P = points.shape[1]
            lost = np.stack([np.asarray(s.tracker_lost, bool) for s in steps]).reshape(-1)
            colours = np.where(lost[:, None], LOST_RGB, TRACKED_RGB).astype(np.uint8)
            flat = points.reshape(-1, 2)
            self._send(f"{IMAGE}/tracked", rr.Points2D.columns(positions=flat, colors=colours).partition([P] * T))
            self._send(f"{IMAGE}/templates", rr.Boxes2D.columns(centers=flat, colors=colours).partition([P] * T))
            affine = np.stack([np.asarray(s.affine, float) for s in steps])
            desired = np.stack([np.asarray(s.affine_desired, float) for s in steps])
            for i, name in enumerate(FEATURE_NAMES):
                self._scalars(f"features/{name}", affine[:, i])
                self._scalars(f"features/desired/{name}", desired[:, i])
            goal = np.stack([np.asarray(s.points_desired, float) for s in steps])
            errors = np.linalg.norm(points - goal, axis=2)
            for i in range(P):
                self._scalars(f"errors/point_{i + 1}", errors[:, i])
            command = np.stack([np.asarray(s.command, float) for s in steps])
            applied = np.stack([np.asarray(s.command_applied, float) for s in steps])
            for j, joint in enumerate(ticks[0].controlled_joints):
                self._scalars(f"command/recorded/{joint}", command[:, j])
                self._scalars(f"command/applied/{joint}", applied[:, j])
            J_a = np.stack([np.asarray(s.J_a_hat, float) for s in steps])
            J_x = np.stack([np.asarray(s.J_x_hat, float) for s in steps])
            self._matrices("jacobian/J_a_hat", J_a)
            self._matrices("jacobian/J_x_hat", J_x)
        if TOPIC_TRUTH_STEP in topics:
            J_a_true = np.stack([np.asarray(t.truth.J_a_true, float) for t in ticks])
            J_x_true = np.stack([np.asarray(t.truth.J_x_true, float) for t in ticks])
            self._matrices("jacobian/J_a_true", J_a_true)
            self._matrices("jacobian/J_x_true", J_x_true)
            if TOPIC_SERVO_STEP in topics:
                self._scalars("jacobian/error/J_a", np.linalg.norm((J_a - J_a_true).reshape(T, -1), axis=1))
                self._scalars("jacobian/error/J_x", np.linalg.norm((J_x - J_x_true).reshape(T, -1), axis=1))
        if TOPIC_TRUTH_STEP in topics or TOPIC_TF in topics:
            for name, poses in (("camera", [t.w_T_c for t in ticks]), ("target", [t.w_T_t for t in ticks])):
                T_w = np.stack([np.asarray(p, float) for p in poses])
                self._send(f"world/{name}", rr.Transform3D.columns(translation=T_w[:, :3, 3], mat3x3=T_w[:, :3, :3]))
        if TOPIC_JOINT_STATES in topics:
            positions = np.stack([np.asarray(t.joints.position_rad, float) for t in ticks])
            for j, name in enumerate(ticks[0].joints.names):
                self._scalars(f"joints/{name}", positions[:, j])
        self.ticks, self.t_s = [], []
