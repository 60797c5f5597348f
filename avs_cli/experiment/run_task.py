"""One run as a task of the executor seam: what to run, how it ended, and the body every
worker runs (:mod:`avs_cli.experiment.executor` hands them out).

:class:`RunSpec` is a scenario mapping with its overrides applied and a folder name;
:func:`execute` validates it, runs it (``run_scenario``) and judges it (the verdict rules of
:mod:`avs_cli.experiment.verdicts`) into a :class:`RunOutcome`. The per-tick trace never leaves
the worker: only the summary, the verdict and a few numbers (and the affine features over
time, when asked) cross the process boundary. :func:`clear_leftovers` removes what a killed
client left of a run beside its folder, before that run runs again.
"""

from __future__ import annotations

import os
import re
import shutil
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from avs_cli.errors import AvsError, ExecutorError

if TYPE_CHECKING:
    import numpy as np

Status = Literal["completed", "failed", "timeout", "crashed"]
_RUN_ID_RE = re.compile(r"^[A-Za-z0-9_.=-]+$")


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


def one_line(error: BaseException) -> str:
    """An exception as one line: its class and its first line (our own errors: the line alone)."""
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
        return RunOutcome(spec.run_id, "failed", None, FAILED_VERDICT, one_line(error),
                          time.perf_counter() - start, run_dir)
    return RunOutcome(spec.run_id, "completed", result.summary, judged, None, time.perf_counter() - start,
                      run_dir, reversals, series)


def lost_outcome(spec: RunSpec, status: Status, error: str, wall_s: float, run_dir: Path | None) -> RunOutcome:
    """The outcome of a run that gave no result (timeout, crashed)."""
    from avs_cli.experiment.verdicts import FAILED_VERDICT

    return RunOutcome(spec.run_id, status, None, FAILED_VERDICT, error, wall_s, run_dir)


def run_limit_s(spec: RunSpec, timeout_s: float | None) -> float | None:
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


#: the hidden folders a run passes through beside its own, ``.<run id>.<kind>-<random>``:
#: written by a LocalCluster's worker (``dask``, ``dask_workers.run_beside``), unpacked from a
#: shipped run (``part``, ``dask_workers.unpack_into``), an earlier folder on its way out (``old``)
PASSING_KINDS = ("dask", "part", "old")
_PASSING_RE = re.compile(rf"^\.(?P<run_id>.+)\.(?:{'|'.join(PASSING_KINDS)})-[a-z0-9_]+$")


def passing_prefix(run_id: str, kind: str) -> str:
    """The name of a hidden folder of ``kind`` (:data:`PASSING_KINDS`) that run ``run_id``
    passes through, up to its random part: what :func:`clear_leftovers` knows it by."""
    if kind not in PASSING_KINDS:
        raise ValueError(f"unknown kind of passing folder {kind!r}")
    return f".{run_id}.{kind}-"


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
