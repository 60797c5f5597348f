"""The one way the project runs many closed-loop runs: run specs in, outcomes out.

Beyond the agreed interface (additions only, all optional): ``RunSpec.timeout_s`` (a run's
own limit, over ``map``'s), ``RunOutcome.oscillation_reversals``, ``LocalExecutor.pid_of`` and
``worker_pids`` (monitoring, tests), ``DaskExecutor.start``, and ``make_executor`` taking a
scheduler address to mean ``dask``.

``avs compare``, ``avs claims`` and ``avs batch`` describe each run as a :class:`RunSpec` (a
scenario mapping with its overrides applied, plus a folder name) and hand the list to an
:class:`Executor`, which yields one :class:`RunOutcome` per spec as soon as that run ends.
The worker body is :func:`execute`: validate, ``run_scenario``, judge (the verdict rules of
:mod:`avs_cli.experiment.verdicts`). The per-tick trace never leaves the worker; only the
summary, the verdict and a few numbers cross the process boundary, so the client's memory
stays flat however many runs go through (``benchmarks/executor_speed.py`` measures it).

Two implementations:

- :class:`LocalExecutor` (``jobs`` long-lived worker processes on this machine, started with
  the ``forkserver`` method, else ``spawn``: pybullet is not fork-safe). Runs are handed out
  one at a time, so each run has its own worker and its own clock: a run still going after
  ``timeout_s`` has its worker killed (SIGKILL) and replaced (status ``timeout``); a worker
  that dies during a run (a segfault, ``os._exit``, SIGKILL from outside) gives its run status
  ``crashed`` and is replaced; the other runs go on. Workers ignore SIGINT: on Ctrl-C the
  client kills them (within a second) and re-raises ``KeyboardInterrupt``. Runs write
  straight into ``out_root/run_id`` (a folder left by an earlier run of that id is removed
  first), so a killed run leaves its partial folder, whose log ``avs recover`` can repair.
- :class:`DaskExecutor` (the ``dask`` extra: ``pip install 'avs-cli[dask]'``): a
  ``distributed.LocalCluster`` of worker processes (one thread each) or the scheduler at an
  address. Dask workers may not share the client's file system, so a worker runs into its own
  temporary folder, packs the run folder (``summary.json``, ``scenario.yaml``, the log, the
  figures) into an uncompressed tar (the log and PNGs are compressed already) and returns it
  as bytes with the outcome; the client unpacks it into a temporary folder beside
  ``out_root/run_id`` and renames it into place, so a run folder appears whole or not at all.
  The bytes of one run cross the network once; at most one result per worker thread is in
  flight, so the client holds a few run folders at a time, never the batch. A LocalCluster's
  workers are on the client's machine, so they share its file system by construction: there
  a worker runs straight into a hidden folder beside ``out_root/run_id``
  (``.<run id>.dask-<random>``, :func:`run_beside`) and the client renames it into place,
  nothing packed, sent or unpacked (~0.9 MB per short run, ~8 MB per paper run); a folder
  whose run the client gave up (a timeout, Ctrl-C) is removed when the cluster has stopped,
  and one a killed client left behind when a run of its id runs again (``--resume``), as a
  run's own earlier folder is (:func:`clear_leftovers`).
  Where the workers of a cluster elsewhere share storage with the client (an NFS or Lustre
  mount), packing could be skipped the same way; it is not, because the client cannot check
  that a path means the same on a worker.
  A run past ``timeout_s`` has its future cancelled and is reported ``timeout``: Dask cannot
  stop a task that is running, so the worker's task may go on until it ends (its result is
  then discarded), holding that worker's thread meanwhile (a run queued behind it on that
  worker waits, and its clock runs from submission). A worker process that dies is
  restarted by its nanny and the scheduler retries the task on another worker; a run that
  kills workers repeatedly ends as ``KilledWorker`` (status ``crashed``). On Ctrl-C the
  client cancels every future (a LocalCluster is shut down, its processes killed) and
  re-raises. An unreachable scheduler is one :class:`~avs_cli.errors.ExecutorError` line,
  raised on entering the executor, before any run starts (connect timeout
  ``CONNECT_TIMEOUT_S``). The workers need the same ``avs`` installed as the client.

Resources are context managers: constructors start nothing; ``with make_executor(...) as ex``
starts processes (or connects) and ``close()`` stops them.
"""

from __future__ import annotations

import contextlib
import io
import multiprocessing
import os
import re
import shutil
import signal
import sys
import tarfile
import tempfile
import time
import uuid
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from multiprocessing import forkserver
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal, Protocol, Self

from avs_cli.errors import AvsError, ExecutorError

if TYPE_CHECKING:
    import numpy as np

Status = Literal["completed", "failed", "timeout", "crashed"]
ExecutorKind = Literal["local", "dask"]
EXECUTOR_KINDS: tuple[str, ...] = ("local", "dask")
_RUN_ID_RE = re.compile(r"^[A-Za-z0-9_.=-]+$")
#: seconds to reach a Dask scheduler before giving up (an unreachable address is one error line)
CONNECT_TIMEOUT_S = 5.0
#: Dask workers of a LocalCluster when none are asked for
DASK_LOCAL_WORKERS = 2
#: Dask configuration of a LocalCluster's scheduler and workers (``benchmarks/executor_speed.py``
#: measured the profiler's cost; a cluster of one's own takes the same keys in its Dask config)
LOCAL_CLUSTER_CONFIG: dict[str, object] = {"distributed.worker.profile.enabled": False,
                                           "distributed.admin.tick.interval": "500ms"}
#: the module every worker has imported before its first run (the simulation, the servo
#: pipeline, and their first-use costs paid: :mod:`avs_cli.experiment.worker_preload`)
WORKER_PRELOAD = "avs_cli.experiment.worker_preload"
#: the first module of the server's preload: the server ends when its client does, mid-import
#: or idle (:mod:`avs_cli.experiment.forkserver_exit`; the server only, never a worker or a client)
SERVER_EXIT = "avs_cli.experiment.forkserver_exit"
#: seconds a worker gets to exit after being asked to, before it is killed
_STOP_GRACE_S = 2.0
#: longest wait for any event, so a Ctrl-C is served promptly however the wait is implemented
_POLL_S = 0.5
#: workers that die one after the other before ever becoming ready mean they cannot start at all
_MAX_START_FAILURES = 3


@dataclass(frozen=True)
class RunSpec:
    """One closed-loop run to execute."""

    run_id: str  # unique within a batch; safe characters [A-Za-z0-9_.=-]; also the run folder name
    scenario: dict  # the raw scenario mapping, overrides already applied (plain YAML data, validated by the client)
    source: str  # where it came from, for messages, e.g. "scenarios/x.yaml [K_a[0]=0.1 seed=3]"
    figures: bool = True  # write affine.png / points.png
    keep_log: bool = True  # False: write no log (big sweeps; the summary is made from the run's trace)
    timeout_s: float | None = None  # this run's own limit, instead of map()'s timeout_s
    series: bool = False  # return the affine features over time with the outcome (avs compare's overlay)


@dataclass(frozen=True)
class AffineSeries:
    """One run's affine features over time, as a figure of several runs draws them (``avs
    compare``'s overlay): ``t_s`` (K,) [s since the first tick], ``affine`` (K, 4) the
    features [d_x px, d_y px, λ, φ] of eq. (12), per tick. ~0.1 MB for the paper's 2545 ticks:
    they come back with the outcome instead of being decoded again from the run's log."""

    t_s: np.ndarray
    affine: np.ndarray


@dataclass(frozen=True)
class RunOutcome:
    """How one run ended.

    ``status``: *completed* = the run returned a summary (even if the loop diverged or lost
    track: that is in the summary and the verdict); *failed* = it raised (e.g. an invalid
    scenario, markers not found); *timeout* = killed (local) or abandoned (Dask) after
    ``timeout_s``; *crashed* = its worker process died. ``verdict`` is ``avs compare``'s
    (``diverged`` unless completed); ``error`` one line; ``wall_s`` the run's wall-clock
    seconds; ``run_dir`` the run's folder on the client (``out_root / run_id``);
    ``oscillation_reversals`` the most sign reversals beyond tolerance of any feature in any
    phase (None unless completed with ticks), which ``compare.json`` reports; ``series`` the
    run's affine features over time when its spec asked for them (``RunSpec.series``).
    """

    run_id: str
    status: Status
    summary: dict | None
    verdict: str
    error: str | None
    wall_s: float
    run_dir: Path | None
    oscillation_reversals: int | None = None
    series: AffineSeries | None = field(default=None, repr=False, compare=False)


def _one_line(error: BaseException) -> str:
    kind = "" if isinstance(error, AvsError) else f"{error.__class__.__name__}: "
    lines = f"{kind}{error}".strip().splitlines()
    return lines[0] if lines else error.__class__.__name__


def execute(spec: RunSpec, run_dir: Path) -> RunOutcome:
    """The worker body: validate ``spec.scenario`` (``scenario_from_mapping``), ``run_scenario``
    into ``run_dir``, judge the run; never raises (an error is the outcome ``failed``)."""
    # imported here: the client of a Dask cluster needs none of the simulation
    from avs_cli.experiment.run import run_scenario
    from avs_cli.experiment.scenario import scenario_from_mapping
    from avs_cli.experiment.verdicts import FAILED_VERDICT, oscillation, verdict

    start = time.perf_counter()
    try:
        scenario = scenario_from_mapping(spec.scenario, spec.source)
        result = run_scenario(scenario, run_dir, figures=spec.figures, log=spec.keep_log)
        judged = verdict(result.summary, result.trace, scenario, None)
        reversals = oscillation(result.trace, scenario) if len(result.trace.t_s) else None
        series = AffineSeries(result.trace.t_s, result.trace.affine) if spec.series else None
    except Exception as error:  # noqa: BLE001 - a run that raises is a result, not a crash of the batch
        return RunOutcome(spec.run_id, "failed", None, FAILED_VERDICT, _one_line(error),
                          time.perf_counter() - start, run_dir)
    return RunOutcome(spec.run_id, "completed", result.summary, judged, None, time.perf_counter() - start,
                      run_dir, reversals, series)


def _lost(spec: RunSpec, status: Status, error: str, wall_s: float, run_dir: Path | None) -> RunOutcome:
    """The outcome of a run that gave no result (timeout, crashed)."""
    from avs_cli.experiment.verdicts import FAILED_VERDICT

    return RunOutcome(spec.run_id, status, None, FAILED_VERDICT, error, wall_s, run_dir)


def _limit_s(spec: RunSpec, timeout_s: float | None) -> float | None:
    """The run's time limit: its own, else the map's (None: no limit)."""
    return spec.timeout_s if spec.timeout_s is not None else timeout_s


def check_specs(specs: Sequence[RunSpec]) -> None:
    """Run ids are unique and safe folder names (ExecutorError before anything starts)."""
    seen: set[str] = set()
    for spec in specs:
        if not _RUN_ID_RE.match(spec.run_id) or spec.run_id in (".", ".."):
            raise ExecutorError(f"{spec.source}: run id {spec.run_id!r} is not a folder name of [A-Za-z0-9_.=-]")
        if spec.run_id in seen:
            raise ExecutorError(f"{spec.source}: run id {spec.run_id!r} is used twice in one batch")
        seen.add(spec.run_id)


class Executor(Protocol):
    """Runs many specs; see the module docstring for the two implementations."""

    def map(self, specs: Sequence[RunSpec], out_root: Path, *, timeout_s: float | None = None,
            on_start: Callable[[str], None] | None = None) -> Iterator[RunOutcome]:
        """Run every spec; yield each outcome as soon as its run finishes (any order). Memory
        stays bounded (no traces kept). KeyboardInterrupt: stop the workers promptly (kill
        them), re-raise; outcomes already yielded are the caller's."""
        ...

    def close(self) -> None: ...

    def __enter__(self) -> Self: ...

    def __exit__(self, *exc: object) -> None: ...


# ---- local worker processes ---------------------------------------------------------------


def start_method() -> str:
    """``forkserver`` where the platform has it, else ``spawn`` (never fork: pybullet is not fork-safe)."""
    return "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"


def threads_per_worker(workers: int) -> int:
    """OpenCV threads for each of ``workers`` processes on this machine: its share of the cores.

    OpenCV runs some filters on every core and its idle threads spin for a while after each
    parallel operation: two workers with two threads each on two cores take CPU from each
    other (``benchmarks/executor_speed.py``: 8 runs on ``--jobs 2`` took 9.9 s with OpenCV's
    default and 8.6 s with one thread each). Per-pixel results do not depend on the count.
    """
    return max(1, (os.cpu_count() or 1) // max(1, workers))


def worker_context(*preload: str, start: bool = False) -> Any:
    """The multiprocessing context workers start from (:func:`start_method`).

    With ``forkserver``, the server imports the simulation (and ``preload``) once, before it
    forks its first worker: each worker starts with it imported, in milliseconds, where a
    fresh interpreter takes ~1.3 s to import pybullet, OpenCV and matplotlib, and the workers
    share those pages. Only the server's first start reads the list; ``start`` starts it now
    (it imports in its own process while the caller goes on), else the first worker does.
    The list starts with :data:`SERVER_EXIT`: the server ends when its client does.
    """
    method = start_method()
    context = multiprocessing.get_context(method)
    if method == "forkserver":
        context.set_forkserver_preload([SERVER_EXIT, WORKER_PRELOAD, *preload])
        if start:
            forkserver.ensure_running()
    return context


@contextlib.contextmanager
def main_script_hidden(hide: bool = True) -> Iterator[None]:
    """Processes started inside do not run the caller's main script again.

    A ``forkserver`` (or ``spawn``) child re-runs the script its parent was started as
    (``__main__``'s file, as ``__mp_main__``), so that functions defined there unpickle. Ours
    run this package's functions only (:func:`_worker_main`, :func:`run_packed`, a module's
    function in :func:`side_by_side`), and for ``avs`` that script imports the whole command
    line (typer, rich, every command): 0.02-0.04 s in each worker, each LocalCluster worker
    and each figure process, before it can take its first task (measured 24 Dec on a batch
    of 8 short runs: a worker took its first task 0.05 s after the server's preload with the
    script run again, 0.025 s without). So ``__main__``'s ``__file__`` is hidden while they
    start; a main module run as ``python -m`` is left alone (its children skip it anyway),
    and so is everything with ``hide`` False.
    """
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if not hide or main is None or path is None or getattr(main, "__spec__", None) is not None:
        yield
        return
    del main.__file__
    try:
        yield
    finally:
        main.__file__ = path


def _worker_main(conn: Connection, cv_threads: int) -> None:
    """A local worker: import the simulation once, say ready, then run tasks until told to stop."""
    # Ctrl-C is the client's to handle (it kills us): out of the terminal's process group, and
    # ignored should it come anyway
    os.setpgrp()
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    import importlib

    import cv2

    importlib.import_module(WORKER_PRELOAD)  # imported already where forked from the server

    cv2.setNumThreads(cv_threads)

    conn.send(("ready", os.getpid()))
    while True:
        try:
            task = conn.recv()
        except (EOFError, OSError):
            return
        if task is None:
            return
        spec, run_dir = task
        conn.send(("done", execute(spec, Path(run_dir))))


def _death(exitcode: int | None) -> str:
    if exitcode is not None and exitcode < 0:
        try:
            return f"killed by {signal.Signals(-exitcode).name}"
        except ValueError:
            return f"killed by signal {-exitcode}"
    return f"exit code {exitcode}"


@dataclass
class _Task:
    spec: RunSpec
    run_dir: Path
    started: float
    limit_s: float | None


class _Worker:
    """One worker process and the client's end of its pipe."""

    def __init__(self, context: Any, cv_threads: int) -> None:
        self.conn, child = context.Pipe()
        self.process = context.Process(target=_worker_main, args=(child, cv_threads), daemon=True,
                                       name="avs-worker")
        with main_script_hidden():
            self.process.start()
        child.close()
        self.ready = False
        self.task: _Task | None = None

    def kill(self) -> None:
        if self.process.is_alive():
            self.process.kill()
        self.process.join(_STOP_GRACE_S)
        self.conn.close()

    def stop(self) -> None:
        with contextlib.suppress(OSError, ValueError):
            self.conn.send(None)
        self.process.join(_STOP_GRACE_S)
        self.kill()


class LocalExecutor:
    """``jobs`` long-lived worker processes on this machine [default: the cores]."""

    def __init__(self, jobs: int | None = None) -> None:
        if jobs is not None and jobs < 1:
            raise ExecutorError(f"jobs must be at least 1, got {jobs}")
        self.jobs = jobs or os.cpu_count() or 1
        self._context = worker_context()
        self._workers: list[_Worker] = []
        self._generation = 0  # which map() owns the workers: an abandoned one must not kill a later one's

    def __enter__(self) -> Self:
        return self

    def __exit__(self, exc_type: type[BaseException] | None, *exc: object) -> None:
        if exc_type is None:
            self.close()
        else:  # e.g. Ctrl-C while the caller handled an outcome: no grace for runs still going
            self._kill_all()

    def close(self) -> None:
        """Stop every worker: idle ones are asked to exit, busy ones (a map left unfinished) killed."""
        workers, self._workers = self._workers, []
        for w in workers:
            if w.task is not None:
                w.kill()
            else:
                with contextlib.suppress(OSError, ValueError):
                    w.conn.send(None)
        for w in workers:
            if w.task is None:
                w.stop()

    def worker_pids(self) -> list[int]:
        """The pids of the worker processes alive now (for monitoring and tests)."""
        return [w.process.pid for w in self._workers if w.process.is_alive() and w.process.pid]

    def pid_of(self, run_id: str) -> int | None:
        """The pid of the worker running ``run_id`` now, or None."""
        for w in self._workers:
            if w.task is not None and w.task.spec.run_id == run_id:
                return w.process.pid
        return None

    def _kill_all(self) -> None:
        workers, self._workers = self._workers, []
        for w in workers:  # SIGKILL to all first, then reap: all die within the same moment
            with contextlib.suppress(OSError):
                if w.process.is_alive():
                    w.process.kill()
        for w in workers:
            w.kill()

    def map(self, specs: Sequence[RunSpec], out_root: Path, *, timeout_s: float | None = None,
            on_start: Callable[[str], None] | None = None) -> Iterator[RunOutcome]:
        """Run every spec in the worker processes; yield outcomes as runs end (any order)."""
        check_specs(specs)
        return self._map(list(specs), Path(out_root), timeout_s, on_start)

    def _map(self, specs: list[RunSpec], out_root: Path, timeout_s: float | None,
             on_start: Callable[[str], None] | None) -> Iterator[RunOutcome]:
        if not specs:
            return
        out_root.mkdir(parents=True, exist_ok=True)
        clear_leftovers(out_root, (s.run_id for s in specs))
        pending = deque(specs)
        self._generation += 1
        generation = self._generation
        self._workers = [w for w in self._workers if w.process.is_alive() and w.task is None]
        while len(self._workers) < min(self.jobs, len(specs)):
            self._workers.append(_Worker(self._context, threads_per_worker(self.jobs)))
        start_failures = 0
        finished = False

        def hand_out() -> None:
            for w in self._workers:
                if w.ready and w.task is None and pending:
                    spec = pending.popleft()
                    run_dir = out_root / spec.run_id
                    if run_dir.exists():
                        shutil.rmtree(run_dir)
                    w.task = _Task(spec, run_dir, time.perf_counter(), _limit_s(spec, timeout_s))
                    w.conn.send((spec, str(run_dir)))
                    if on_start is not None:
                        on_start(spec.run_id)

        try:
            while pending or any(w.task for w in self._workers):
                hand_out()
                now = time.perf_counter()
                deadlines = [w.task.started + w.task.limit_s for w in self._workers
                             if w.task is not None and w.task.limit_s is not None]
                wait_s = min([_POLL_S, *(max(0.0, d - now) for d in deadlines)])
                events = set(wait([w.conn for w in self._workers] + [w.process.sentinel for w in self._workers],
                                  timeout=wait_s))
                ended: list[RunOutcome] = []
                for i, w in enumerate(list(self._workers)):
                    outcome: RunOutcome | None = None
                    dead = False
                    if w.conn in events:
                        try:
                            message = w.conn.recv()
                        except (EOFError, OSError):
                            dead = True
                        else:
                            if message[0] == "ready":
                                w.ready, start_failures = True, 0
                            else:
                                outcome, w.task = message[1], None
                    elif w.process.sentinel in events:
                        dead = True
                    if dead:
                        w.process.join(_STOP_GRACE_S)
                        how = _death(w.process.exitcode)
                        if w.task is not None:
                            outcome = _lost(w.task.spec, "crashed", f"the worker process died ({how})",
                                            time.perf_counter() - w.task.started, w.task.run_dir)
                        elif not w.ready:
                            start_failures += 1
                            if start_failures >= _MAX_START_FAILURES:
                                raise ExecutorError(f"worker processes die before they are ready ({how})")
                        w.kill()
                        self._workers[i] = _Worker(self._context, threads_per_worker(self.jobs))
                    elif w.task is not None and w.task.limit_s is not None \
                            and time.perf_counter() - w.task.started > w.task.limit_s:
                        outcome = _lost(w.task.spec, "timeout",
                                        f"no result within {w.task.limit_s:g} s: its worker was killed",
                                        time.perf_counter() - w.task.started, w.task.run_dir)
                        w.kill()
                        self._workers[i] = _Worker(self._context, threads_per_worker(self.jobs))
                    if outcome is not None:
                        ended.append(outcome)
                hand_out()  # the freed workers start their next runs while the caller handles these
                yield from ended
            finished = True
        finally:
            if not finished and generation == self._generation:  # Ctrl-C, an error, or the caller stopped early
                self._kill_all()


# ---- Dask -------------------------------------------------------------------------------


def _pack(folder: Path) -> bytes:
    """The run folder as an uncompressed tar (its log and figures are compressed already)."""
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w") as tar:
        if folder.exists():
            tar.add(folder, arcname=".")
    return buffer.getvalue()


#: a hidden folder a run passes through beside its own, ``.<run id>.<kind>-<random>``: written
#: by a LocalCluster's worker (``dask``, :func:`run_beside`), unpacked from a shipped run
#: (``part``, :func:`unpack_into`), an earlier folder on its way out (``old``)
_PASSING_RE = re.compile(r"^\.(?P<run_id>.+)\.(?:dask|part|old)-[a-z0-9_]+$")


def clear_leftovers(out_root: Path, run_ids: Iterable[str], keep: Iterable[Path] = ()) -> list[Path]:
    """Remove the hidden folders in ``out_root`` that runs of ``run_ids`` passed through and a
    killed client left behind (a Dask run's partial folder, a half-unpacked one), as a run's
    own earlier folder is removed before it runs again; the removed paths. Left alone: a folder
    a live process still writes (an orphaned task holds its lock: the next run of that id
    removes it), the folders in ``keep`` (this client's own, in flight) and everything else."""
    from avs_cli.logio.safe_io import is_held  # not on the workers' early start

    wanted, kept = set(run_ids), set(keep)
    try:
        names = os.listdir(out_root)
    except FileNotFoundError:
        return []
    removed = []
    for name in sorted(names):
        found = _PASSING_RE.match(name)
        path = out_root / name
        if (found is None or found["run_id"] not in wanted or path in kept or path.is_symlink()
                or not path.is_dir() or is_held(path)):
            continue
        shutil.rmtree(path, ignore_errors=True)
        removed.append(path)
    return removed


def _move_into_place(part: Path, run_dir: Path) -> None:
    """Rename the folder ``part`` to ``run_dir`` (replacing an earlier folder of that name;
    an empty folder where the run left none, as an empty pack unpacks)."""
    if not part.exists():
        part.mkdir(parents=True)
    if run_dir.exists():
        old = run_dir.with_name(f".{run_dir.name}.old-{uuid.uuid4().hex[:8]}")
        run_dir.rename(old)
        shutil.rmtree(old)
    part.rename(run_dir)


def unpack_into(data: bytes, run_dir: Path) -> None:
    """Write a packed run folder to ``run_dir`` atomically: unpack into a temporary folder
    beside it, then rename it into place (replacing an earlier folder of that name)."""
    run_dir.parent.mkdir(parents=True, exist_ok=True)
    part = Path(tempfile.mkdtemp(prefix=f".{run_dir.name}.part-", dir=run_dir.parent))
    umask = os.umask(0)
    os.umask(umask)
    part.chmod(0o777 & ~umask)  # mkdtemp makes it private; the run folder is not
    try:
        with tarfile.open(fileobj=io.BytesIO(data), mode="r") as tar:
            if hasattr(tarfile, "data_filter"):
                tar.extractall(part, filter="data")
            else:  # Python < 3.11.4 has no extraction filters
                tar.extractall(part)  # the tar was made by our own worker
        _move_into_place(part, run_dir)
    except BaseException:
        shutil.rmtree(part, ignore_errors=True)
        raise


def run_packed(spec: RunSpec) -> tuple[RunOutcome, bytes]:
    """The Dask task: :func:`execute` into a temporary folder of the worker, the folder packed."""
    with tempfile.TemporaryDirectory(prefix="avs-run-") as tmp:
        outcome = execute(spec, Path(tmp) / spec.run_id)
        return replace(outcome, run_dir=None), _pack(Path(tmp) / spec.run_id)


def run_beside(spec: RunSpec, part_dir: str) -> tuple[RunOutcome, bytes]:
    """The Dask task on a LocalCluster, whose workers share the client's file system:
    :func:`execute` straight into ``part_dir`` (a hidden folder beside the run's own, which
    the client renames into place: :func:`_move_into_place`); no bytes come back. A task run
    again after its worker died starts from an empty folder (that worker is gone)."""
    shutil.rmtree(part_dir, ignore_errors=True)
    outcome = execute(spec, Path(part_dir))
    return replace(outcome, run_dir=None), b""


def _import_distributed() -> Any:
    try:
        import distributed
    except ImportError:
        raise ExecutorError("the Dask executor needs the dask extra: pip install 'avs-cli[dask]'") from None
    return distributed


class DaskExecutor:
    """Runs on Dask: a LocalCluster of ``n_workers`` processes (``address`` None) or the
    scheduler at ``address`` (e.g. ``tcp://10.0.0.5:8786``)."""

    def __init__(self, address: str | None = None, n_workers: int = DASK_LOCAL_WORKERS) -> None:
        if n_workers < 1:
            raise ExecutorError(f"n_workers must be at least 1, got {n_workers}")
        self.address = address
        self.n_workers = n_workers
        self._cluster: Any = None
        self._client: Any = None
        #: the hidden folders our LocalCluster's runs write into, until renamed into place
        self._parts: set[Path] = set()

    def __enter__(self) -> Self:
        self.start()
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def start(self) -> None:
        """Start the LocalCluster or connect to the scheduler (ExecutorError if unreachable)."""
        if self._client is not None:
            return
        if self.address is None:
            # the nannies' workers fork from the one server, with the simulation and Dask
            # imported; started now, it imports them on one core while this client imports
            # Dask on the other (about 0.4 s of the cluster's start)
            worker_context("distributed", start=True)
        distributed = _import_distributed()
        import logging

        if self.address is None:
            import dask

            # a run is one long pure-Python task: Dask's statistical profiler (every 10 ms) and
            # its 20 ms event-loop health tick take the GIL from it for nothing we read; the
            # workers inherit this configuration from their nannies. The nannies start their
            # workers as local workers start (forkserver where there is one: a fork of a server
            # that has imported Dask already, instead of a fresh interpreter importing it again)
            config = {**LOCAL_CLUSTER_CONFIG, "distributed.worker.multiprocessing-method": start_method()}
            # main_script_hidden: the workers start while the cluster does (a restart later runs the script)
            with dask.config.set(config), main_script_hidden():
                self._cluster = distributed.LocalCluster(
                    n_workers=self.n_workers, threads_per_worker=1, processes=True, dashboard_address=None,
                    # loopback only (scheduler, workers, nanny); no dashboard: the scheduler's small
                    # HTTP server on a free loopback port, not 8787 on every interface
                    host="127.0.0.1", scheduler_kwargs={"dashboard_address": "127.0.0.1:0"},
                    # the simulation imported before the first run (already, where the worker
                    # forked from the server above), as a local worker has it before it is ready
                    preload=[WORKER_PRELOAD], silence_logs=logging.ERROR,
                    # each worker's share of the cores for OpenCV (see threads_per_worker)
                    env={"OPENCV_FOR_THREADS_NUM": str(threads_per_worker(self.n_workers))})
            self._client = distributed.Client(self._cluster)
            return
        try:
            self._client = distributed.Client(self.address, timeout=CONNECT_TIMEOUT_S)
        except (OSError, TimeoutError, ValueError) as exc:
            raise ExecutorError(f"cannot reach the Dask scheduler at {self.address} within "
                                f"{CONNECT_TIMEOUT_S:g} s ({exc.__class__.__name__})") from None

    def close(self) -> None:
        client, cluster, self._client, self._cluster = self._client, self._cluster, None, None
        if client is not None:
            with contextlib.suppress(Exception):
                client.close()
        if cluster is not None:
            with contextlib.suppress(Exception):
                cluster.close()
        # the folders of runs given up (a timeout, Ctrl-C): their tasks have stopped with the cluster
        for part in self._parts:
            shutil.rmtree(part, ignore_errors=True)
        self._parts.clear()

    def _slots(self) -> int:
        return max(1, sum(self._client.nthreads().values()))

    def map(self, specs: Sequence[RunSpec], out_root: Path, *, timeout_s: float | None = None,
            on_start: Callable[[str], None] | None = None) -> Iterator[RunOutcome]:
        """Run every spec on the cluster; yield outcomes as runs end, their folders in
        ``out_root`` (unpacked, or renamed into place on a LocalCluster)."""
        check_specs(specs)
        self.start()
        return self._map(list(specs), Path(out_root), timeout_s, on_start)

    def _map(self, specs: list[RunSpec], out_root: Path, timeout_s: float | None,
             on_start: Callable[[str], None] | None) -> Iterator[RunOutcome]:
        distributed = _import_distributed()
        if not specs:
            return
        out_root.mkdir(parents=True, exist_ok=True)
        clear_leftovers(out_root, (s.run_id for s in specs), keep=self._parts)
        pending = deque(specs)
        inflight: dict[Any, tuple[RunSpec, float]] = {}
        parts: dict[Any, Path] = {}  # our LocalCluster's: each future's folder beside its run's
        finished = False

        def submit() -> list[str]:
            """Fill the free slots; the run ids started."""
            slots = self._slots()
            started = []
            while pending and len(inflight) < slots:
                spec = pending.popleft()
                key = f"avs-run-{spec.run_id}-{uuid.uuid4().hex}"
                if self._cluster is not None:
                    part = out_root / f".{spec.run_id}.dask-{uuid.uuid4().hex[:12]}"
                    self._parts.add(part)
                    future = self._client.submit(run_beside, spec, str(part), key=key, pure=False)
                    parts[future] = part
                else:
                    future = self._client.submit(run_packed, spec, key=key, pure=False)
                inflight[future] = (spec, time.perf_counter())
                started.append(spec.run_id)
            return started

        def report(started: list[str]) -> None:
            if on_start is not None:
                for run_id in started:
                    on_start(run_id)

        try:
            while pending or inflight:
                report(submit())
                now = time.perf_counter()
                deadlines = [t + limit for spec, t in inflight.values()
                             if (limit := _limit_s(spec, timeout_s)) is not None]
                wait_s = min([_POLL_S, *(max(0.0, d - now) for d in deadlines)])
                try:
                    done, _ = distributed.wait(list(inflight), timeout=wait_s, return_when="FIRST_COMPLETED")
                except TimeoutError:
                    done = set()
                finished_now = [(future, *inflight.pop(future)) for future in list(inflight) if future in done]
                # the freed workers get their next runs before this client unpacks the finished
                # ones (a round trip less of idle worker per run); those runs are reported
                # started after the finished ones are kept (a Ctrl-C there loses nothing)
                started_now = submit()
                for future, spec, started in finished_now:
                    yield self._collect(future, spec, out_root / spec.run_id, started, parts.pop(future, None))
                report(started_now)
                for future in list(inflight):
                    spec, started = inflight[future]
                    if (limit := _limit_s(spec, timeout_s)) is not None and time.perf_counter() - started > limit:
                        del inflight[future]
                        future.cancel()
                        yield _lost(spec, "timeout", f"no result within {limit:g} s: its task was cancelled",
                                    time.perf_counter() - started, None)
            finished = True
        finally:
            if not finished:
                for future in inflight:
                    future.cancel()
                if self._cluster is not None:  # our own processes: kill them now rather than let them run on
                    self.close()

    def _collect(self, future: Any, spec: RunSpec, run_dir: Path, started: float, part: Path | None) -> RunOutcome:
        """The finished run's outcome, its folder put in place (``part``: the folder it ran
        into beside ``run_dir``, on a LocalCluster; else its bytes unpacked)."""
        try:
            outcome, data = future.result()
        except Exception as error:  # noqa: BLE001 - a worker that died (KilledWorker) or a lost task
            return _lost(spec, "crashed", f"the Dask task failed ({_one_line(error)})",
                         time.perf_counter() - started, None)
        if part is None:
            unpack_into(data, run_dir)
        else:
            _move_into_place(part, run_dir)
            self._parts.discard(part)
        return replace(outcome, run_dir=run_dir)


def side_by_side(fn: Callable[..., Any], calls: Sequence[tuple], processes: int | None = None) -> list[Any]:
    """``[fn(*args) for args in calls]``, computed in up to ``processes`` [default: the cores]
    processes forked from the workers' server (:func:`worker_context`), which has the
    simulation and matplotlib imported: for work after the runs, such as a batch's figures.
    Where there is no such server (``spawn``), in this process, one after another. ``fn``
    must be importable by name (a module's function); its exceptions come back as raised."""
    if not calls:
        return []
    if start_method() != "forkserver":
        return [fn(*args) for args in calls]
    from concurrent.futures import ProcessPoolExecutor

    count = min(len(calls), processes or os.cpu_count() or 1)
    # Ctrl-C is the caller's to handle, as for the workers: the pool's processes ignore it
    with main_script_hidden(fn.__module__ != "__main__"), ProcessPoolExecutor(
            count, mp_context=worker_context(), initializer=signal.signal,
            initargs=(signal.SIGINT, signal.SIG_IGN)) as pool:
        return list(pool.map(fn, *zip(*calls, strict=True)))


def prestart(kind: str, scheduler: str | None = None) -> None:
    """What a many-run command can do before it plans. Start the workers' server now
    (:func:`worker_context`) for local workers or a LocalCluster's: its import of the
    simulation (~1.5 s; and of Dask for a LocalCluster) then overlaps the command's own start
    (its imports, the plan's validation) instead of following it. Nothing starts for an
    existing cluster (``scheduler``). Then take the code's hash that the batch records
    (``fingerprint.code_hash``, ~0.25 s, kept for the process) while that server imports,
    rather than while the workers, ready, wait for their first run."""
    if scheduler is None and kind == "local":
        worker_context(start=True)
    elif scheduler is None and kind == "dask":
        worker_context("distributed", start=True)
    from avs_cli.experiment.fingerprint import code_hash

    code_hash()


def make_executor(kind: ExecutorKind, jobs: int | None, scheduler: str | None) -> Executor:
    """The executor the command line asks for: ``local`` with ``jobs`` processes, or ``dask``
    at ``scheduler`` (None: a LocalCluster of ``jobs`` workers [default 2]). A scheduler
    address implies ``dask``."""
    if scheduler is not None:
        kind = "dask"
    if kind == "local":
        return LocalExecutor(jobs)
    if kind == "dask":
        _import_distributed()
        return DaskExecutor(scheduler, n_workers=jobs or DASK_LOCAL_WORKERS)
    raise ExecutorError(f"unknown executor {kind!r}: choose one of {', '.join(EXECUTOR_KINDS)}")
