"""``avs reprocess BAG --image-topic T --joint-topic J --setup setup.yaml``: a bag avs did not write.

A ROS 1 bag, a ROS 2 bag (directory) or a plain ROS 2 MCAP file from a real robot, with a
``sensor_msgs/Image`` topic (mono8, or rgb8/bgr8 converted to grey) and a
``sensor_msgs/JointState`` topic, goes through the same servo step as ``avs reprocess LOG``
(:func:`~avs_cli.core.step.servo_step`), open loop. What the bag cannot say, the setup YAML
does (:class:`ForeignSetup`): the controlled joints, Ĵ(0), gains, tracker and the initial /
desired image points.

The recorded motion: image k is paired with the latest joint state stamped at or before it
(nearest previous, by header stamp; the bag's log time where the header stamp is zero), and
q(k) [joint_unit] are those positions. The estimator (eq. (4)) is fed the joint increment
Δq(k-1) = q(k) - q(k-1) — what really moved the camera between the two views, the role the
recorded applied command plays for an avs log. The controller's commands u(k) are
counterfactual; ``diff.json`` compares them with the robot's next increment
Δq(k) = q(k+1) - q(k) (the last image has none and is left out of the comparison).

Outputs in the output folder: ``reprocess.mcap`` (an avs log: the grey image, the controlled
joints' positions, the re-run's ``/avs/step``; a foreign bag has no ground truth, so the poses
and ``/avs/truth`` are NaN), ``setup.yaml`` (the resolved setup, also the log's
``scenario_yaml`` metadata), ``diff.json`` and ``diff.png``.
"""

from __future__ import annotations

import bisect
import hashlib
import json
from collections.abc import Callable, Iterator, Sequence
from contextlib import nullcontext
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Final

import cv2
import numpy as np
import yaml
from pydantic import Field, ValidationError, model_validator

from avs_cli import __version__
from avs_cli.core.records import ServoStep
from avs_cli.core.step import ServoParams, ServoState, initial_state, servo_step
from avs_cli.errors import LogError, ScenarioError
from avs_cli.experiment import build
from avs_cli.experiment.reprocess import (
    REPROCESS_MODE_KEY,
    REPROCESS_OF_KEY,
    REPROCESS_OVERRIDES_KEY,
)
from avs_cli.experiment.scenario import (
    ControllerModel,
    EstimatorModel,
    FeaturesModel,
    Matrix,
    StrictModel,
    TrackerModel,
    UnitsModel,
    apply_override,
    check_matrix,
    check_servo_shapes,
    format_validation_error,
    gain_matrix,
    load_raw,
)
from avs_cli.logio.mcap_sink import McapSink
from avs_cli.logio.records import JointState, Tick, TruthStep
from avs_cli.logio.safe_io import atomic_path

IMAGE_TYPE: Final = "sensor_msgs/msg/Image"
JOINT_STATE_TYPE: Final = "sensor_msgs/msg/JointState"
#: encoding → OpenCV conversion to grey (None: already grey)
GREY_CONVERSIONS: Final[dict[str, int | None]] = {
    "mono8": None,
    "8UC1": None,
    "rgb8": cv2.COLOR_RGB2GRAY,
    "bgr8": cv2.COLOR_BGR2GRAY,
}
#: The setup's sections a ``--set`` override may change (the rest describes the recording).
SETUP_OVERRIDE_SECTIONS: Final = ("controller", "estimator", "tracker", "features", "points_desired")
OPEN_LOOP_FOREIGN: Final = (
    "open loop over a foreign bag: recorded images, estimator fed the recorded joint "
    "increments q(k) - q(k-1); command and command_applied are counterfactual (never sent)"
)
DEPENDS_ON_FOREIGN: Final = {
    "images only (tracker + feature parameters)": [
        "points", "points_desired", "tracker_scores", "tracker_lost", "affine", "affine_valid",
    ],
    "images + recorded joint increments (estimator parameters)": [
        "J_a_hat", "J_x_hat", "estimator_skipped",
    ],
    "counterfactual (never sent to the robot)": ["command", "command_applied"],
}
_RAD_PER_DEG: Final = np.pi / 180.0


# ---- the setup YAML ------------------------------------------------------------------------


class ForeignSetup(StrictModel):
    """What a foreign bag cannot say. ``joints``: the controlled joints, in the column order
    of Ĵ and u (names in the JointState messages); ``units.joint``: unit of u and of Ĵ(0)'s
    columns (JointState positions are radians, converted once when read); ``initial_points``
    (P, 2) [px]: where the templates are cut in the first image (None: detect the
    ``tracker.n_markers`` dark markers); ``points_desired`` (P, 2) [px]: x_d (None: the first
    view, i.e. keep the view unchanged)."""

    joints: list[str] = Field(min_length=1)
    units: UnitsModel = Field(default_factory=UnitsModel)
    initial_points: Matrix | None = None
    points_desired: Matrix | None = None
    tracker: TrackerModel = Field(default_factory=TrackerModel)
    features: FeaturesModel = Field(default_factory=FeaturesModel)
    estimator: EstimatorModel = Field(default_factory=EstimatorModel)
    controller: ControllerModel

    @property
    def n_points(self) -> int:
        return len(self.initial_points) if self.initial_points is not None else self.tracker.n_markers

    @model_validator(mode="after")
    def _shapes(self) -> ForeignSetup:
        if len(set(self.joints)) != len(self.joints):
            raise ValueError(f"joints: names must be unique, got {self.joints}")
        n, P = len(self.joints), self.n_points
        m = 2 * P
        if self.initial_points is not None:
            check_matrix("initial_points", self.initial_points, (P, 2))
            if P < 3:
                raise ValueError(f"initial_points: the affine fit needs at least 3 points, got {P}")
        if self.points_desired is not None:
            check_matrix("points_desired", self.points_desired, (P, 2))
        check_servo_shapes(self.controller, self.estimator, n, m)
        return self

    def servo_params(self) -> ServoParams:
        m = 2 * self.n_points
        return build.servo_params_from(
            self.controller, self.estimator, self.tracker, self.features, self.units,
            gain_matrix("controller.K_a", self.controller.K_a, 4),
            gain_matrix("controller.K_x", self.controller.K_x, m),
            initial_points=None if self.initial_points is None else np.asarray(self.initial_points, float),
            points_desired=None if self.points_desired is None else np.asarray(self.points_desired, float),
        )


def load_setup(path: Path, overrides: Sequence[str] = ()) -> ForeignSetup:
    """The setup YAML with ``--set`` overrides, validated; one ScenarioError line on bad input."""
    raw = load_raw(Path(path), "setup")
    for assignment in overrides:
        section = assignment.strip().split("=", 1)[0].split(".", 1)[0].split("[", 1)[0]
        if section not in SETUP_OVERRIDE_SECTIONS:
            raise ScenarioError(
                f"--set {assignment!r}: {section} describes the recording; over a foreign bag only "
                f"{', '.join(SETUP_OVERRIDE_SECTIONS)} can change"
            )
        apply_override(raw, assignment)
    try:
        return ForeignSetup.model_validate(raw)
    except ValidationError as error:
        raise ScenarioError(format_validation_error(f"{path}", error, overrides, ForeignSetup)) from None


# ---- reading the bag -----------------------------------------------------------------------


@dataclass(frozen=True, eq=False)
class Frame:
    """One image of the bag with the joint state paired to it: ``stamp_ns`` the image's stamp,
    ``image`` (H, W) uint8 grey, ``q`` (n,) controlled joint positions [joint_unit],
    ``q_rad`` (n,) the same in radians."""

    stamp_ns: int
    image: np.ndarray
    q: np.ndarray
    q_rad: np.ndarray


def _stamp_ns(message: Any, log_time_ns: int) -> int:
    stamp = getattr(getattr(message, "header", None), "stamp", None)
    if stamp is None:
        return int(log_time_ns)
    ns = int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    return ns if ns > 0 else int(log_time_ns)


def grey_image(message: Any, where: str) -> np.ndarray:
    """A sensor_msgs/Image as an (H, W) uint8 grey image (mono8, rgb8 or bgr8)."""
    encoding = str(message.encoding)
    if encoding not in GREY_CONVERSIONS:
        raise LogError(f"{where}: image encoding {encoding!r} is not supported (use {', '.join(GREY_CONVERSIONS)})")
    height, width, step = int(message.height), int(message.width), int(message.step)
    channels = 1 if GREY_CONVERSIONS[encoding] is None else 3
    data = np.asarray(message.data, dtype=np.uint8)
    if height <= 0 or width <= 0 or step < width * channels or data.size < height * step:
        raise LogError(f"{where}: a {width}x{height} {encoding} image with step {step} cannot hold "
                       f"{data.size} bytes")
    rows = data[: height * step].reshape(height, step)[:, : width * channels]
    if channels == 1:
        return np.ascontiguousarray(rows)
    return cv2.cvtColor(np.ascontiguousarray(rows.reshape(height, width, 3)), GREY_CONVERSIONS[encoding])


def _open_reader(bag: Path):
    # Imported here: only foreign bags need the high-level reader and the stock typestores.
    from rosbags.highlevel import AnyReader
    from rosbags.typesys import Stores, get_typestore

    if not bag.exists():
        raise LogError(f"{bag}: no such bag")
    # A ROS 1 bag carries its message definitions; a ROS 2 bag may not (sqlite3 storage).
    return AnyReader([bag], default_typestore=get_typestore(Stores.ROS2_HUMBLE))


def _connections(reader: Any, bag: Path, topic: str, msgtype: str, option: str) -> list:
    found = [c for c in reader.connections if c.topic == topic]
    if not found:
        topics = ", ".join(sorted({c.topic for c in reader.connections})) or "none"
        raise LogError(f"{bag}: no topic {topic!r} ({option}); the bag has: {topics}")
    wrong = {c.msgtype for c in found} - {msgtype}
    if wrong:
        raise LogError(f"{bag}: topic {topic} has type {sorted(wrong)[0]}, expected {msgtype}")
    return found


def read_frames(
    bag: Path, image_topic: str, joint_topic: str, setup: ForeignSetup, skipped: list[int] | None = None
) -> Iterator[Frame]:
    """The bag's images (grey) with the controlled joints' positions paired to each.

    Joint states are read first (they are small) and sorted by stamp; images are then streamed
    in the bag's order. Images before the first joint state have no q and are skipped (their
    count is appended to ``skipped`` when given). Errors (a missing topic, a wrong type or
    encoding, a missing joint name, an unreadable bag) raise LogError with one line.
    """
    from rosbags.highlevel import AnyReaderError
    from rosbags.rosbag1 import ReaderError as Reader1Error
    from rosbags.rosbag2 import ReaderError as Reader2Error

    per_unit = _RAD_PER_DEG if setup.units.joint == "deg" else 1.0
    try:
        with _open_reader(bag) as reader:
            image_conns = _connections(reader, bag, image_topic, IMAGE_TYPE, "--image-topic")
            joint_conns = _connections(reader, bag, joint_topic, JOINT_STATE_TYPE, "--joint-topic")
            joint_stamps: list[int] = []
            joint_rad: list[np.ndarray] = []
            for connection, log_time, raw in reader.messages(connections=joint_conns):
                message = reader.deserialize(raw, connection.msgtype)
                names = list(message.name)
                missing = [j for j in setup.joints if j not in names]
                if missing:
                    raise LogError(f"{bag}: {joint_topic} has no joint {missing[0]!r} (it has {names})")
                position = np.asarray(message.position, float)
                if position.size != len(names):
                    raise LogError(f"{bag}: {joint_topic} holds {position.size} positions for {len(names)} names")
                joint_stamps.append(_stamp_ns(message, log_time))
                joint_rad.append(position[[names.index(j) for j in setup.joints]])
            if not joint_stamps:
                raise LogError(f"{bag}: topic {joint_topic} holds no message")
            order = np.argsort(joint_stamps, kind="stable")
            joint_stamps = [joint_stamps[i] for i in order]
            joint_rad = [joint_rad[i] for i in order]
            shape: tuple[int, ...] | None = None
            n_skipped = 0
            for connection, log_time, raw in reader.messages(connections=image_conns):
                message = reader.deserialize(raw, connection.msgtype)
                stamp = _stamp_ns(message, log_time)
                image = grey_image(message, f"{bag}: {image_topic}")
                if shape is None:
                    shape = image.shape
                elif image.shape != shape:
                    raise LogError(f"{bag}: {image_topic} changes size from {shape} to {image.shape} at {stamp} ns")
                i = bisect.bisect_right(joint_stamps, stamp) - 1
                if i < 0:
                    n_skipped += 1
                    continue
                q_rad = joint_rad[i]
                yield Frame(stamp, image, q_rad / per_unit, q_rad)
            if skipped is not None:
                skipped.append(n_skipped)
    except (AnyReaderError, Reader1Error, Reader2Error, OSError) as error:
        raise LogError(f"{bag}: cannot read the bag ({error.__class__.__name__}: {error})".splitlines()[0]) from None


# ---- the re-run ----------------------------------------------------------------------------


@dataclass(frozen=True)
class ForeignResult:
    out_dir: Path
    log_path: Path | None
    diff: dict
    steps: tuple[ServoStep, ...] = field(repr=False)
    t_s: np.ndarray = field(repr=False)
    #: (K, n) joint positions paired with each image [joint_unit]
    q: np.ndarray = field(repr=False)


def default_out_dir(bag: Path, overrides: Sequence[str]) -> Path:
    """``<bag folder>/reprocess-<bag name>-<8 hex of the overrides>``."""
    digest = hashlib.sha1("\n".join(overrides).encode()).hexdigest()[:8] if overrides else "unchanged"
    return bag.parent / f"reprocess-{bag.stem}-{digest}"


def _no_truth(params: ServoParams, n_points: int, k: int) -> TruthStep:
    n = params.n_joints
    return TruthStep(step=k, points_true=np.full((n_points, 2), np.nan),
                     J_a_true=np.full((4, n), np.nan), J_x_true=np.full((2 * n_points, n), np.nan))


def _block(d: np.ndarray, joints: Sequence[str]) -> dict:
    if not len(d):
        return {"rms": {j: None for j in joints}, "peak": {j: None for j in joints}}
    return {
        "rms": {j: float(v) for j, v in zip(joints, np.sqrt(np.mean(d**2, axis=0)))},
        "peak": {j: float(v) for j, v in zip(joints, np.max(np.abs(d), axis=0))},
    }


def reprocess_foreign(
    bag: Path,
    image_topic: str,
    joint_topic: str,
    setup_path: Path,
    overrides: Sequence[str] = (),
    out_dir: Path | None = None,
    progress: Callable[[int, int], None] | None = None,
    write_log: bool = True,
    figure: bool = True,
) -> ForeignResult:
    """Re-run a foreign bag's images through ``servo_step`` with the setup's parameters."""
    bag = Path(bag)
    setup = load_setup(setup_path, overrides)
    params = setup.servo_params()
    joints = tuple(setup.joints)
    out_dir = Path(out_dir) if out_dir is not None else default_out_dir(bag, overrides)
    setup_yaml = yaml.safe_dump(setup.model_dump(mode="json", by_alias=True), sort_keys=False,
                                default_flow_style=None, width=100)
    frames = read_frames(bag, image_topic, joint_topic, setup, skipped := [])
    first = next(frames, None)
    if first is None:
        raise LogError(f"{bag}: {image_topic} holds no image at or after the first joint state on {joint_topic}")
    state: ServoState = initial_state(first.image, params)  # bad points/dimensions fail before any output
    out_dir.mkdir(parents=True, exist_ok=True)
    (out_dir / "setup.yaml").write_text(setup_yaml)
    log_path = out_dir / "reprocess.mcap" if write_log else None
    metadata = {
        "scenario_yaml": setup_yaml,
        "avs_version": __version__,
        "scenario_name": f"foreign-{bag.stem}",
        REPROCESS_OF_KEY: bag.name,
        REPROCESS_MODE_KEY: OPEN_LOOP_FOREIGN,
        REPROCESS_OVERRIDES_KEY: json.dumps(list(overrides)),
        "foreign_topics": json.dumps({"image": image_topic, "joints": joint_topic}),
    }
    steps: list[ServoStep] = []
    stamps: list[int] = []
    q: list[np.ndarray] = []
    stopped: str | None = None
    P = setup.n_points
    sink = McapSink(log_path, metadata) if log_path is not None else None
    with sink if sink is not None else nullcontext():
        for k, frame in enumerate(_chain(first, frames)):
            increment = frame.q - q[-1] if q else None
            try:
                state, step = servo_step(state, frame.image, params, increment)
            except (np.linalg.LinAlgError, FloatingPointError, ValueError) as error:
                stopped = f"the re-run stopped at image {k}: {error.__class__.__name__}: {error}"
                break
            steps.append(step)
            stamps.append(frame.stamp_ns)
            q.append(frame.q)
            if sink is not None:
                sink.write(Tick(
                    stamp_ns=frame.stamp_ns,
                    image=frame.image,
                    joints=JointState(names=joints, position_rad=frame.q_rad,
                                      velocity_rad_s=np.full(len(joints), np.nan)),
                    w_T_c=np.full((4, 4), np.nan),
                    w_T_t=np.full((4, 4), np.nan),
                    servo=step,
                    truth=_no_truth(params, P, k),
                    controlled_joints=joints,
                    joint_unit=setup.units.joint,
                    angle_unit=setup.units.angle,
                ))
            if progress is not None:
                progress(k + 1, 0)
    t_s = (np.asarray(stamps) - stamps[0]) * 1e-9
    q_arr = np.asarray(q)
    diff = build_foreign_diff(bag, image_topic, joint_topic, setup, overrides, steps, q_arr,
                              skipped[0] if skipped else 0, stopped)
    (out_dir / "diff.json").write_text(json.dumps(diff, indent=2) + "\n")
    if figure and len(steps) > 1:
        increments_figure(
            t_s[:-1], np.diff(q_arr, axis=0), np.asarray([s.command_applied for s in steps[:-1]]), joints,
            setup.units.joint, out_dir / "diff.png",
            title=f"{bag.name}: recorded joint increments vs counterfactual commands (open loop)",
        )
    return ForeignResult(out_dir, log_path, diff, tuple(steps), t_s, q_arr)


def _chain(first: Frame, rest: Iterator[Frame]) -> Iterator[Frame]:
    yield first
    yield from rest


def build_foreign_diff(
    bag: Path,
    image_topic: str,
    joint_topic: str,
    setup: ForeignSetup,
    overrides: Sequence[str],
    steps: Sequence[ServoStep],
    q: np.ndarray,
    images_skipped: int,
    stopped: str | None,
) -> dict:
    """diff.json of a foreign re-run: counterfactual commands vs the robot's next increments."""
    joints = list(setup.joints)
    n = len(joints)
    motion = np.diff(q, axis=0) if len(q) > 1 else np.zeros((0, n))
    K = len(motion)
    command = np.asarray([s.command for s in steps[:K]]).reshape(K, n)
    applied = np.asarray([s.command_applied for s in steps[:K]]).reshape(K, n)
    all_commands = np.asarray([s.command for s in steps]).reshape(len(steps), n)
    finite = bool(np.all(np.isfinite(all_commands)))
    return {
        "bag": bag.name,
        "mode": OPEN_LOOP_FOREIGN,
        "image_topic": image_topic,
        "joint_topic": joint_topic,
        "overrides": list(overrides),
        "ticks": len(steps),
        "ticks_compared": K,
        "images_skipped_before_first_joint_state": images_skipped,
        "stopped": stopped,
        "depends_on": DEPENDS_ON_FOREIGN,
        "joint_unit": setup.units.joint,
        "joints": joints,
        "ticks_rate_limited": int(np.sum(np.any(all_commands != np.asarray(
            [s.command_applied for s in steps]).reshape(len(steps), n), axis=1))),
        "ticks_tracker_lost": int(sum(bool(np.any(s.tracker_lost)) for s in steps)),
        "ticks_estimator_skipped": int(sum(s.estimator_skipped for s in steps)),
        "peak_command": float(np.max(np.abs(all_commands))) if finite and len(steps) else None,
        "recorded_motion": _block(motion, joints),
        "command": _block(command - motion, joints),
        "command_applied": _block(applied - motion, joints),
        "rules": (
            "recorded_motion: the robot's joint increments q(k+1) - q(k) between consecutive "
            "images (q paired to each image by nearest previous joint state), RMS and peak per "
            "joint; command / command_applied: counterfactual u(k) minus that increment, RMS and "
            "peak per joint over the ticks that have a next image [joint_unit per tick]"
        ),
    }


def increments_figure(t_s: np.ndarray, recorded: np.ndarray, counterfactual: np.ndarray,
                      joints: Sequence[str], joint_unit: str, path: Path, title: str) -> Path:
    """Per joint: the robot's recorded increments and the counterfactual applied commands (K, n)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = recorded.shape[1]
    fig, axes = plt.subplots(n, 1, figsize=(9, 1.5 * n + 1.2), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        ax.plot(t_s, recorded[:, j], lw=1.2, color="k", label="recorded q(k+1) - q(k)")
        ax.plot(t_s, counterfactual[:, j], lw=1.0, color="C3", ls="--", label="counterfactual u_applied(k)")
        ax.set_ylabel(f"{joints[j]} [{joint_unit}]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7, loc="upper right", ncol=2)
    axes[-1, 0].set_xlabel("time [s] from the first image")
    fig.suptitle(title)
    fig.tight_layout()
    with atomic_path(path) as temp:  # a reader never sees half a PNG
        fig.savefig(temp, dpi=110)
    plt.close(fig)
    return path
