"""``avs replay``: a log (any format) back as figures or as a rerun recording.

Selection as in ``ros2 bag play``: ``start_s``/``end_s`` are seconds from the log's first
tick (inclusive), ``topics`` the topics to show (the others are passed over). Figures come
from the same :class:`~avs_cli.experiment.trace.Trace` and plotting code as ``avs run``;
they need ``/avs/step`` and ``/truth/step``.

The rerun recording is on the simulated-time timeline ``sim_time`` (seconds from the first
tick) and the sequence timeline ``tick``. Entities:

=============================  ================================================  ==============
entity                         what                                              from topic
=============================  ================================================  ==============
``camera/image``               the grey image the servo saw                      /camera/image
``camera/image/tracked``       tracked points (red where lost)                   /avs/step
``camera/image/templates``     template boxes around the tracked points          /avs/step
``camera/image/desired``       desired points                                    /avs/step
``features/{d_x,..}``          d_x, d_y, λ, φ and ``features/desired/...``       /avs/step
``errors/point_i``             ‖x_i − x_id‖ [px]                                 /avs/step
``command/{recorded,applied}`` u(k) per joint [joint_unit per tick]              /avs/step
``jacobian/...``               Ĵ_a, Ĵ_x, J_a, J_x as tensors; ‖Ĵ − J‖ over time  /truth/step
``world/{camera,target}``      camera and target poses (exact, from truth)       /truth/step
``joints/<name>``              joint positions [rad]                             /joint_states
=============================  ================================================  ==============
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Final

import numpy as np

from avs_cli.errors import AvsError, LogError
from avs_cli.experiment.plots import affine_figure, points_figure
from avs_cli.experiment.scenario import Scenario, scenario_from_yaml
from avs_cli.experiment.trace import TraceBuilder
from avs_cli.logio.convert import (
    TOPIC_IMAGE,
    TOPIC_JOINT_STATES,
    TOPIC_SERVO_STEP,
    TOPIC_TF,
    TOPIC_TRUTH_STEP,
    TOPICS,
)
from avs_cli.logio.reader import read_scenario_yaml, read_ticks, summarize
from avs_cli.logio.records import Tick

_NS_PER_S: Final = 1_000_000_000
#: Timeline names of the rerun recording.
SIM_TIMELINE: Final = "sim_time"
TICK_TIMELINE: Final = "tick"
FEATURE_NAMES: Final = ("d_x", "d_y", "lambda", "phi")
#: Colours [RGB] of the drawn points.
TRACKED_RGB: Final = (40, 200, 40)
LOST_RGB: Final = (230, 30, 30)
DESIRED_RGB: Final = (40, 120, 255)


@dataclass(frozen=True)
class Selection:
    """Which part of a log to replay: [start_s, end_s] from the first tick, and topics."""

    start_s: float | None = None
    end_s: float | None = None
    topics: frozenset[str] = frozenset(TOPICS)

    @classmethod
    def of(
        cls, start_s: float | None, end_s: float | None, topics: Iterable[str] | None
    ) -> Selection:
        chosen = frozenset(topics) if topics else frozenset(TOPICS)
        unknown = sorted(chosen - set(TOPICS))
        if unknown:
            raise LogError(
                f"unknown topic(s) {', '.join(unknown)}; an avs log has {', '.join(TOPICS)}"
            )
        if start_s is not None and end_s is not None and end_s < start_s:
            raise LogError(f"--end {end_s} s is before --start {start_s} s")
        return cls(start_s, end_s, chosen)


def _embedded_scenario(path: Path) -> Scenario:
    try:
        return scenario_from_yaml(read_scenario_yaml(path), f"{path} (embedded scenario)")
    except AvsError as error:
        raise LogError(str(error)) from error


def _checked_start_ns(path: Path) -> int | None:
    """The log's first stamp [ns]; LogError unless it is an avs log with messages."""
    summary = summarize(path)
    if summary.truncated and summary.message_count == 0:
        raise LogError(f"{path} is truncated before its first complete chunk: it holds no messages")
    if not {t.topic for t in summary.topics} & set(TOPICS):
        raise LogError(f"{path} holds none of the avs topics ({', '.join(TOPICS)}): not an avs log")
    return summary.start_ns


def selected_ticks(path: Path, selection: Selection) -> Iterator[Tick]:
    """The log's ticks within the selected time range."""
    start = _checked_start_ns(path)
    if start is None:
        return
    for tick in read_ticks(path):
        t_s = (tick.stamp_ns - start) / _NS_PER_S
        if selection.start_s is not None and t_s < selection.start_s:
            continue
        if selection.end_s is not None and t_s > selection.end_s:
            break
        yield tick


def replay_plots(path: str | Path, out_dir: str | Path, selection: Selection = Selection()) -> list[Path]:
    """Write affine.png and points.png for the selected part of the log; their paths."""
    path, out_dir = Path(path), Path(out_dir)
    needed = {TOPIC_SERVO_STEP, TOPIC_TRUTH_STEP}
    if not needed <= selection.topics:
        raise LogError(f"the figures need the topics {', '.join(sorted(needed))}")
    _checked_start_ns(path)
    scenario = _embedded_scenario(path)
    builder = TraceBuilder()
    for tick in selected_ticks(path, selection):
        builder.add(tick)
    if not len(builder):
        raise LogError(f"{path}: no ticks in the selected range: nothing to plot")
    trace = builder.build()
    out_dir.mkdir(parents=True, exist_ok=True)
    return [
        affine_figure(trace, scenario, out_dir / "affine.png"),
        points_figure(trace, scenario, out_dir / "points.png"),
    ]


def _import_rerun():  # noqa: ANN202 - the module
    try:
        import rerun
    except ImportError:
        raise LogError("rerun recordings need rerun-sdk (a dependency of avs): pip install rerun-sdk") from None
    return rerun


def replay_rerun(
    path: str | Path,
    rrd: Path | None = None,
    selection: Selection = Selection(),
    spawn: bool = False,
    serve_ports: tuple[int, int] | None = None,
    on_serve: Callable[[str], None] | None = None,
) -> int:
    """Log the selected part of the log to rerun: into ``rrd``, a spawned viewer, and/or
    served to a browser viewer on localhost (``serve_ports`` = (gRPC port, web viewer port);
    ``on_serve`` gets the recording's URL; the caller keeps the process alive to serve).

    Returns the number of ticks logged.
    """
    rr = _import_rerun()
    path = Path(path)
    _checked_start_ns(path)
    scenario = _embedded_scenario(path)
    half_template = scenario.tracker.template_px / 2.0
    recording = rr.RecordingStream(application_id="avs", recording_id=path.stem)
    if spawn:
        recording.spawn()
    if serve_ports is not None:
        grpc_port, web_port = serve_ports
        url = recording.serve_grpc(grpc_port=grpc_port)
        rr.serve_web_viewer(web_port=web_port, open_browser=False, connect_to=url)
        if on_serve is not None:
            on_serve(url)
    if rrd is not None:
        recording.save(str(rrd))
    topics = selection.topics
    first_ns: int | None = None
    count = 0
    for tick in selected_ticks(path, selection):
        first_ns = tick.stamp_ns if first_ns is None else first_ns
        recording.set_time(SIM_TIMELINE, duration=(tick.stamp_ns - first_ns) / _NS_PER_S)
        recording.set_time(TICK_TIMELINE, sequence=int(tick.servo.step))
        _log_tick(rr, recording, tick, topics, half_template)
        count += 1
    recording.flush()
    if serve_ports is None:
        recording.disconnect()
    return count


def _log_tick(rr, recording, tick: Tick, topics: frozenset[str], half_template: float) -> None:  # noqa: ANN001
    s, truth = tick.servo, tick.truth
    log = recording.log
    if TOPIC_IMAGE in topics:
        log("camera/image", rr.Image(np.asarray(tick.image)))
    if TOPIC_SERVO_STEP in topics:
        lost = np.asarray(s.tracker_lost, bool)
        colours = np.where(lost[:, None], LOST_RGB, TRACKED_RGB).astype(np.uint8)
        log("camera/image/tracked", rr.Points2D(s.points, colors=colours, radii=2.0))
        log(
            "camera/image/templates",
            rr.Boxes2D(centers=s.points, half_sizes=np.full_like(s.points, half_template), colors=colours),
        )
        log("camera/image/desired", rr.Points2D(s.points_desired, colors=[DESIRED_RGB], radii=2.0))
        for name, value, desired in zip(FEATURE_NAMES, s.affine, s.affine_desired, strict=True):
            log(f"features/{name}", rr.Scalars(float(value)))
            log(f"features/desired/{name}", rr.Scalars(float(desired)))
        errors = np.linalg.norm(np.asarray(s.points) - np.asarray(s.points_desired), axis=1)
        for i, error in enumerate(errors):
            log(f"errors/point_{i + 1}", rr.Scalars(float(error)))
        for j, joint in enumerate(tick.controlled_joints):
            log(f"command/recorded/{joint}", rr.Scalars(float(s.command[j])))
            log(f"command/applied/{joint}", rr.Scalars(float(s.command_applied[j])))
        log("jacobian/J_a_hat", rr.Tensor(np.asarray(s.J_a_hat)))
        log("jacobian/J_x_hat", rr.Tensor(np.asarray(s.J_x_hat)))
    if TOPIC_TRUTH_STEP in topics:
        log("jacobian/J_a_true", rr.Tensor(np.asarray(truth.J_a_true)))
        log("jacobian/J_x_true", rr.Tensor(np.asarray(truth.J_x_true)))
        if TOPIC_SERVO_STEP in topics:
            log("jacobian/error/J_a", rr.Scalars(float(np.linalg.norm(s.J_a_hat - truth.J_a_true))))
            log("jacobian/error/J_x", rr.Scalars(float(np.linalg.norm(s.J_x_hat - truth.J_x_true))))
    if TOPIC_TRUTH_STEP in topics or TOPIC_TF in topics:
        for name, w_T_x in (("camera", tick.w_T_c), ("target", tick.w_T_t)):
            T = np.asarray(w_T_x)
            log(f"world/{name}", rr.Transform3D(translation=T[:3, 3], mat3x3=T[:3, :3]))
    if TOPIC_JOINT_STATES in topics:
        for name, position in zip(tick.joints.names, tick.joints.position_rad, strict=True):
            log(f"joints/{name}", rr.Scalars(float(position)))
