"""The workers' server started first thing, for the commands that run many closed-loop runs.

``avs batch``, ``avs compare``, ``avs claims`` and ``avs study`` hand their runs to worker
processes that fork from one server (:func:`avs_cli.experiment.executor.worker_context`),
which imports the simulation before its first fork (~1.3 s). Each command starts that server
itself (``prestart``) once typer has parsed its options, 0.45-0.6 s into the command:
parsing builds typer's pydantic adapters and imports the command's own modules. Started here
instead, before any of that (``main`` calls :func:`start_early` with ``sys.argv[1:]``), the
server's import runs on the other core during it, and the first run starts that much sooner
(measured in the README, Speed: executors).

This is a head start only. The command line is read here by a simple scan, and a wrong guess
costs nothing but a server started in vain (it exits with this process) or one started
without Dask preloaded (the LocalCluster's workers then import Dask themselves): the command's
own ``prestart`` still decides, on the options as typer parsed them. No server starts for a
command that runs nothing on local workers: ``--help``, ``--dry-run``, ``--reuse``,
``--offline`` (a re-run in this process) or an existing cluster (``--scheduler``).
"""

from __future__ import annotations

from collections.abc import Sequence

#: the commands whose runs go to worker processes (each calls ``executor.prestart`` too)
MANY_RUN_COMMANDS = frozenset({"batch", "compare", "claims", "study"})
#: options after which such a command starts no local worker
NO_WORKERS = frozenset({"--help", "--dry-run", "--reuse", "--offline", "--scheduler"})


def guess_executor(args: Sequence[str]) -> str | None:
    """``local`` or ``dask``, the executor ``args`` (the command line after ``avs``) would run
    on local workers, or None when it would start none (see the module docstring)."""
    command = next((a for a in args if not a.startswith("-")), None)
    if command not in MANY_RUN_COMMANDS:
        return None
    rest = list(args[args.index(command) + 1:])
    if any(a.split("=", 1)[0] in NO_WORKERS for a in rest):
        return None
    kind = "local"
    for i, arg in enumerate(rest):
        if arg in ("--executor", "-e") and i + 1 < len(rest):
            kind = rest[i + 1]
        elif arg.startswith("--executor="):
            kind = arg.split("=", 1)[1]
        elif arg.startswith("-e") and len(arg) > 2 and not arg.startswith("--"):
            kind = arg[2:]
    return kind if kind in ("local", "dask") else "local"


def start_early(args: Sequence[str]) -> None:
    """Start the workers' server now if ``args`` asks for runs on local workers (a Dask
    LocalCluster's included: its server preloads Dask too); else do nothing."""
    kind = guess_executor(args)
    if kind is None:
        return
    from avs_cli.errors import ExecutorError
    from avs_cli.experiment.local_workers import worker_context  # multiprocessing only: ~0.03 s

    try:
        if kind == "dask":
            worker_context("distributed", start=True)
        else:
            worker_context(start=True)
    except ExecutorError:
        pass  # no head start: the command itself says why, in one line, when it asks for workers
