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

import contextlib
import os
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Iterable, Iterator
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
from avs_cli.logio.safe_io import atomic_path, check_apart, create_run_folder, refuse_existing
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


def replay_plots(
    path: str | Path, out_dir: str | Path, selection: Selection = Selection(), force: bool = False
) -> list[Path]:
    """Write affine.png and points.png for the selected part of the log into ``out_dir``, a
    new or empty folder (``force``: replaced when done); their paths."""
    path, out_dir = Path(path), Path(out_dir)
    check_apart(out_dir, [path], "--plots")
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
    with create_run_folder(out_dir, force) as folder:
        for name, figure in (("affine.png", affine_figure), ("points.png", points_figure)):
            with atomic_path(folder.work / name) as temp:
                figure(trace, scenario, temp)
    return [out_dir / "affine.png", out_dir / "points.png"]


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
    server: RerunServer | None = None,
) -> int:
    """Log the selected part of the log to rerun: into ``rrd`` (written as a temp file renamed
    into place; it must not exist), a spawned viewer, and/or a running :class:`RerunServer`
    (which keeps the recording for late viewers until it is stopped).

    Returns the number of ticks logged.
    """
    rr = _import_rerun()
    path = Path(path)
    _checked_start_ns(path)
    scenario = _embedded_scenario(path)
    half_template = scenario.tracker.template_px / 2.0
    if rrd is not None:
        check_apart(rrd, [path], "--rrd")
        refuse_existing(rrd, "--rrd")
    recording = rr.RecordingStream(application_id="avs", recording_id=path.stem)
    with contextlib.ExitStack() as stack:
        sinks = []
        if rrd is not None:
            temp = stack.enter_context(atomic_path(rrd))
            sinks.append(rr.FileSink(str(temp)))
        if server is not None:
            sinks.append(rr.GrpcSink(server.url))
        if sinks:
            recording.set_sinks(*sinks)
        if spawn:
            recording.spawn()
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
        recording.disconnect()  # the .rrd is complete; the server keeps what it was sent
    return count


#: Addresses that only this machine reaches.
LOOPBACK_HOSTS: Final = ("127.0.0.1", "localhost", "::1")
#: How long a rerun server may take to listen [s].
SERVER_START_TIMEOUT_S: Final = 30.0


class RerunServer:
    """A rerun gRPC server and web viewer in their own process, bound to ``host``.

    rerun's in-process ``serve_grpc``/``serve_web_viewer`` (0.41) listen on every interface
    and the gRPC server goes away with its recording stream, so the viewer found nothing once
    logging ended; the ``rerun`` CLI takes ``--bind``, buffers what it is sent for late
    viewers, and serves until it is stopped. A context manager: leaving it stops the process.
    """

    def __init__(self, host: str, grpc_port: int, web_port: int) -> None:
        self.host = host
        self.grpc_port = grpc_port
        self.web_port = web_port
        self._process: subprocess.Popen[bytes] | None = None

    @property
    def url(self) -> str:
        """The gRPC URL the SDK and the web viewer connect to."""
        return f"rerun+http://{_url_host(self.host)}:{self.grpc_port}/proxy"

    @property
    def viewer_url(self) -> str:
        return f"http://{_url_host(self.host)}:{self.web_port}/?url={self.url}"

    def __enter__(self) -> RerunServer:
        _import_rerun()
        command = [
            sys.executable, "-m", "rerun_cli", "--serve-web", "--bind", self.host,
            "--port", str(self.grpc_port), "--web-viewer-port", str(self.web_port),
        ]
        env = dict(os.environ, RERUN_ANALYTICS="0")
        self._process = subprocess.Popen(
            command, stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
            env=env, start_new_session=True,  # Ctrl-C goes to us; we stop the server
        )
        deadline = time.monotonic() + SERVER_START_TIMEOUT_S
        while not all(_listening(self.host, port) for port in (self.grpc_port, self.web_port)):
            if self._process.poll() is not None:
                reason = (self._process.stderr.read() if self._process.stderr else b"").decode(errors="replace")
                last = reason.strip().splitlines()[-1] if reason.strip() else f"exit code {self._process.returncode}"
                raise LogError(
                    f"the rerun server on {self.host} ports {self.grpc_port}/{self.web_port} did not start: {last}"
                )
            if time.monotonic() > deadline:
                self.__exit__(None, None, None)
                raise LogError(f"the rerun server did not listen on {self.host} within {SERVER_START_TIMEOUT_S:.0f} s")
            time.sleep(0.1)
        return self

    def __exit__(self, *exc: object) -> None:
        process, self._process = self._process, None
        if process is None or process.poll() is not None:
            return
        # the rerun_cli module runs the server binary as its child: stop the whole session
        with contextlib.suppress(ProcessLookupError):
            os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(timeout=10)
        except subprocess.TimeoutExpired:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(process.pid, signal.SIGKILL)
            process.wait()


def is_loopback(host: str) -> bool:
    return host in LOOPBACK_HOSTS or host.startswith("127.")


def _url_host(host: str) -> str:
    if host in ("0.0.0.0", "::"):
        return "127.0.0.1"  # this machine reaches a server on every interface on loopback
    return f"[{host}]" if ":" in host else host


def _listening(host: str, port: int) -> bool:
    try:
        with socket.create_connection((_url_host(host).strip("[]"), port), timeout=0.5):
            return True
    except OSError:
        return False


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
