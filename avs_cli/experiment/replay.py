"""``avs replay``: a log (any format) back as figures or as a rerun recording.

Selection as in ``ros2 bag play``: ``start_s``/``end_s`` are seconds from the log's first
tick (inclusive), ``topics`` the topics to show (the others are passed over). Figures come
from the same :class:`~avs_cli.experiment.trace.Trace` and plotting code as ``avs run``;
they need ``/avs/step`` and ``/truth/step``.

The rerun recording is on the simulated-time timeline ``sim_time`` (seconds from the first
tick) and the sequence timeline ``tick``, sent as columns with the static things logged once
and a blueprint (entities and layout: :mod:`~avs_cli.experiment.rerun_columns`). Every sink
(``--rrd`` file, ``--serve`` server, ``--spawn`` viewer) gets the same recording
(``set_sinks``); ``--spawn`` without a display fails at once.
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

from avs_cli.errors import AvsError, LogError
from avs_cli.experiment import rerun_columns
from avs_cli.experiment.scenario import Scenario, scenario_from_yaml
from avs_cli.experiment.trace import TraceBuilder
from avs_cli.logio.convert import (
    TOPIC_SERVO_STEP,
    TOPIC_TRUTH_STEP,
    TOPICS,
)
from avs_cli.logio.reader import read_scenario_yaml, read_ticks, summarize
from avs_cli.logio.records import Tick
from avs_cli.logio.safe_io import atomic_path, check_apart, create_run_folder, refuse_existing

_NS_PER_S: Final = 1_000_000_000
# the recording's timelines, entity names and colours are rerun_columns' (one definition)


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
        from avs_cli.experiment.plots import affine_figure, points_figure  # matplotlib: only to draw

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
    extra_sinks: Iterable[object] = (),
) -> int:
    """Log the selected part of the log to rerun: into ``rrd`` (written as a temp file renamed
    into place; it must not exist), a spawned viewer, and/or a running :class:`RerunServer`
    (which keeps the recording for late viewers until it is stopped).

    Returns the number of ticks logged.
    """
    if spawn:
        check_display()
    rr = _import_rerun()
    path = Path(path)
    _checked_start_ns(path)
    scenario_yaml = read_scenario_yaml(path)
    scenario = _embedded_scenario(path)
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
        if spawn:  # a viewer of its own, fed by the same recording as every other sink
            rr.spawn(port=SPAWN_PORT, connect=False)
            sinks.append(rr.GrpcSink(f"rerun+http://127.0.0.1:{SPAWN_PORT}/proxy"))
        sinks.extend(extra_sinks)  # e.g. a second rr.FileSink: every sink gets the same recording
        if sinks:
            recording.set_sinks(*sinks, default_blueprint=rerun_columns.blueprint(rr))
        topics = selection.topics
        first_ns: int | None = None
        count = 0
        writer = rerun_columns.ColumnWriter(rr, recording, topics)
        for tick in selected_ticks(path, selection):
            if first_ns is None:
                first_ns = tick.stamp_ns
                rerun_columns.log_static(rr, recording, scenario, scenario_yaml, topics, tick)
            writer.add(tick, (tick.stamp_ns - first_ns) / _NS_PER_S)
            count += 1
        writer.flush()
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


#: The gRPC port of a viewer ``--spawn`` starts.
SPAWN_PORT: Final = 9877


def check_display(environ: dict[str, str] | None = None) -> None:
    """``--spawn`` opens a window: refuse at once (one line) where there is no display, rather
    than letting the viewer fail and the replay wait on it."""
    env = os.environ if environ is None else environ
    if not (env.get("DISPLAY") or env.get("WAYLAND_DISPLAY")):
        raise LogError("--spawn needs a display (neither DISPLAY nor WAYLAND_DISPLAY is set): "
                       "write a recording with --rrd FILE, or serve it to a browser with --serve")
