"""The Dask engine of the executor seam (the ``dask`` extra): a LocalCluster of worker
processes, or a running cluster joined by its scheduler's address.

A worker of a cluster elsewhere runs into its own temporary folder and ships the run folder
back packed (:func:`run_packed`, :func:`unpack_into`); a LocalCluster's workers share the
client's file system, so they run straight into a hidden folder beside the run's own place
(:func:`run_beside`) that the client renames in. Timeouts, crashes and Ctrl-C: the
:mod:`avs_cli.experiment.executor` docstring.
"""

from __future__ import annotations

import contextlib
import io
import os
import shutil
import tarfile
import tempfile
import time
import uuid
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import replace
from pathlib import Path
from typing import Any, Self

from avs_cli.errors import ExecutorError
from avs_cli.experiment.local_workers import (
    POLL_S,
    WORKER_PRELOAD,
    main_script_hidden,
    start_method,
    threads_per_worker,
    worker_context,
)
from avs_cli.experiment.run_task import (
    RunOutcome,
    RunSpec,
    check_specs,
    clear_leftovers,
    execute,
    lost_outcome,
    one_line,
    passing_prefix,
    run_limit_s,
)

#: seconds to reach a Dask scheduler before giving up (an unreachable address is one error line)
CONNECT_TIMEOUT_S = 5.0
#: Dask workers of a LocalCluster when none are asked for
DASK_LOCAL_WORKERS = 2
#: Dask configuration of a LocalCluster's scheduler and workers (``benchmarks/executor_speed.py``
#: measured the profiler's cost; a cluster of one's own takes the same keys in its Dask config)
LOCAL_CLUSTER_CONFIG: dict[str, object] = {"distributed.worker.profile.enabled": False,
                                           "distributed.admin.tick.interval": "500ms"}


def _pack(folder: Path) -> bytes:
    """The run folder as an uncompressed tar (its log and figures are compressed already)."""
    buffer = io.BytesIO()
    with tarfile.open(fileobj=buffer, mode="w") as tar:
        if folder.exists():
            tar.add(folder, arcname=".")
    return buffer.getvalue()


def _move_into_place(part: Path, run_dir: Path) -> None:
    """Rename the folder ``part`` to ``run_dir`` (replacing an earlier folder of that name;
    an empty folder where the run left none, as an empty pack unpacks)."""
    if not part.exists():
        part.mkdir(parents=True)
    if run_dir.exists():
        old = run_dir.with_name(passing_prefix(run_dir.name, "old") + uuid.uuid4().hex[:8])
        run_dir.rename(old)
        shutil.rmtree(old)
    part.rename(run_dir)


def unpack_into(data: bytes, run_dir: Path) -> None:
    """Write a packed run folder to ``run_dir`` atomically: unpack into a temporary folder
    beside it, then rename it into place (replacing an earlier folder of that name)."""
    run_dir.parent.mkdir(parents=True, exist_ok=True)
    part = Path(tempfile.mkdtemp(prefix=passing_prefix(run_dir.name, "part"), dir=run_dir.parent))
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


def import_distributed() -> Any:
    """The ``distributed`` module, or one line saying how to install the dask extra."""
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
        distributed = import_distributed()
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
        distributed = import_distributed()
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
                    part = out_root / (passing_prefix(spec.run_id, "dask") + uuid.uuid4().hex[:12])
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
                             if (limit := run_limit_s(spec, timeout_s)) is not None]
                wait_s = min([POLL_S, *(max(0.0, d - now) for d in deadlines)])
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
                    if (limit := run_limit_s(spec, timeout_s)) is not None and time.perf_counter() - started > limit:
                        del inflight[future]
                        future.cancel()
                        yield lost_outcome(spec, "timeout", f"no result within {limit:g} s: its task was cancelled",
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
            return lost_outcome(spec, "crashed", f"the Dask task failed ({one_line(error)})",
                                time.perf_counter() - started, None)
        if part is None:
            unpack_into(data, run_dir)
        else:
            _move_into_place(part, run_dir)
            self._parts.discard(part)
        return replace(outcome, run_dir=run_dir)
