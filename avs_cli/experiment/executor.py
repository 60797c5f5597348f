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

This module is the seam (:class:`Executor`, :func:`make_executor`, :func:`prestart`); the two
engines live in :mod:`avs_cli.experiment.local_workers` and
:mod:`avs_cli.experiment.dask_workers`, one run's spec, outcome and body in
:mod:`avs_cli.experiment.run_task` (all importable from here too).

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

from collections.abc import Callable, Iterator, Sequence
from pathlib import Path
from typing import Literal, Protocol, Self

from avs_cli.errors import ExecutorError
from avs_cli.experiment.dask_workers import (
    CONNECT_TIMEOUT_S,
    DASK_LOCAL_WORKERS,
    DaskExecutor,
    import_distributed,
    run_beside,
    run_packed,
    unpack_into,
)
from avs_cli.experiment.local_workers import (
    SERVER_EXIT,
    WORKER_PRELOAD,
    LocalExecutor,
    main_script_hidden,
    side_by_side,
    start_method,
    threads_per_worker,
    worker_context,
)
from avs_cli.experiment.run_task import (
    AffineSeries,
    RunOutcome,
    RunSpec,
    Status,
    check_specs,
    clear_leftovers,
    execute,
)

__all__ = [
    "CONNECT_TIMEOUT_S", "DASK_LOCAL_WORKERS", "EXECUTOR_KINDS", "SERVER_EXIT", "WORKER_PRELOAD",
    "AffineSeries", "DaskExecutor", "Executor", "ExecutorKind", "LocalExecutor", "RunOutcome", "RunSpec",
    "Status", "check_specs", "clear_leftovers", "execute", "main_script_hidden", "make_executor", "prestart",
    "run_beside", "run_packed", "side_by_side", "start_method", "threads_per_worker", "unpack_into",
    "worker_context",
]

ExecutorKind = Literal["local", "dask"]
EXECUTOR_KINDS: tuple[str, ...] = ("local", "dask")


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
        import_distributed()
        return DaskExecutor(scheduler, n_workers=jobs or DASK_LOCAL_WORKERS)
    raise ExecutorError(f"unknown executor {kind!r}: choose one of {', '.join(EXECUTOR_KINDS)}")
