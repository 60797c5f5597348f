"""The local engine of the executor seam: long-lived worker processes on this machine, and
the server they fork from.

Workers start with the ``forkserver`` method (else ``spawn``: pybullet is not fork-safe)
from one server that has imported the simulation (:func:`worker_context`,
:mod:`avs_cli.experiment.worker_preload`); :class:`LocalExecutor` hands runs out one at a
time, so each run has its own worker and its own clock (timeouts, crashes and Ctrl-C in the
:mod:`avs_cli.experiment.executor` docstring); :func:`side_by_side` computes work after the
runs (a batch's figures) in processes forked from the same server.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import shutil
import signal
import sys
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from multiprocessing import forkserver
from multiprocessing.connection import Connection, wait
from pathlib import Path
from typing import Any, Self

from avs_cli.errors import ExecutorError
from avs_cli.experiment.run_task import (
    RunOutcome,
    RunSpec,
    check_specs,
    clear_leftovers,
    execute,
    lost_outcome,
    run_limit_s,
)

#: the module every worker has imported before its first run (the simulation, the servo
#: pipeline, and their first-use costs paid: :mod:`avs_cli.experiment.worker_preload`)
WORKER_PRELOAD = "avs_cli.experiment.worker_preload"
#: the first module of the server's preload: the server ends when its client does, mid-import
#: or idle (:mod:`avs_cli.experiment.forkserver_exit`; the server only, never a worker or a client)
SERVER_EXIT = "avs_cli.experiment.forkserver_exit"
#: seconds a worker gets to exit after being asked to, before it is killed
_STOP_GRACE_S = 2.0
#: longest wait for any event, so a Ctrl-C is served promptly however the wait is implemented
POLL_S = 0.5
#: workers that die one after the other before ever becoming ready mean they cannot start at all
_MAX_START_FAILURES = 3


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


def check_no_shadow() -> None:
    """ExecutorError if the working folder holds an ``avs_cli`` package other than the one
    running. The workers' server is a ``python -c``, whose module path starts with the
    working folder, and it imports its preload before anything can set that path: there it
    would import the other package, and the runs would be made by other code than the one the
    command records as theirs (in a checkout of another version, say)."""
    shadow = Path.cwd() / "avs_cli" / "__init__.py"
    ours = Path(__file__).resolve().parents[1] / "__init__.py"
    if shadow.is_file() and shadow.resolve() != ours:
        raise ExecutorError(f"{Path.cwd()} holds another avs_cli package ({shadow.parent}), which the worker "
                            f"processes would import instead of the one running ({ours.parent}); run avs from "
                            "another folder")


def worker_context(*preload: str, start: bool = False) -> Any:
    """The multiprocessing context workers start from (:func:`start_method`).

    With ``forkserver``, the server imports the simulation (and ``preload``) once, before it
    forks its first worker: each worker starts with it imported, in milliseconds, where a
    fresh interpreter takes ~1.3 s to import pybullet, OpenCV and matplotlib, and the workers
    share those pages. Only the server's first start reads the list; ``start`` starts it now
    (it imports in its own process while the caller goes on), else the first worker does.
    The list starts with :data:`SERVER_EXIT`: the server ends when its client does.
    ExecutorError if the working folder holds another ``avs_cli`` (:func:`check_no_shadow`).
    """
    method = start_method()
    context = multiprocessing.get_context(method)
    if method == "forkserver":
        check_no_shadow()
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
                    w.task = _Task(spec, run_dir, time.perf_counter(), run_limit_s(spec, timeout_s))
                    w.conn.send((spec, str(run_dir)))
                    if on_start is not None:
                        on_start(spec.run_id)

        try:
            while pending or any(w.task for w in self._workers):
                hand_out()
                now = time.perf_counter()
                deadlines = [w.task.started + w.task.limit_s for w in self._workers
                             if w.task is not None and w.task.limit_s is not None]
                wait_s = min([POLL_S, *(max(0.0, d - now) for d in deadlines)])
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
                            outcome = lost_outcome(w.task.spec, "crashed", f"the worker process died ({how})",
                                                   time.perf_counter() - w.task.started, w.task.run_dir)
                        elif not w.ready:
                            start_failures += 1
                            if start_failures >= _MAX_START_FAILURES:
                                raise ExecutorError(f"worker processes die before they are ready ({how})")
                        w.kill()
                        self._workers[i] = _Worker(self._context, threads_per_worker(self.jobs))
                    elif w.task is not None and w.task.limit_s is not None \
                            and time.perf_counter() - w.task.started > w.task.limit_s:
                        outcome = lost_outcome(w.task.spec, "timeout",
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
