"""``avs batch``: scenarios and sweep files as one batch, locally or on a Dask cluster."""

from __future__ import annotations

import datetime as dt
import sys
from pathlib import Path
from typing import Annotated

import typer

from avs_cli.cli import app
from avs_cli.cli.common import console, expected_errors


def _say(text: str) -> None:
    """A plain line on stdout: no markup, no wrapping (lists are read by scripts too)."""
    typer.echo(text)


def _fmt_eta(seconds: float | None) -> str:
    if seconds is None:
        return "--:--"
    seconds = int(seconds)
    return f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}" if seconds >= 3600 else \
        f"{seconds // 60}:{seconds % 60:02d}"


@app.command("batch")
@expected_errors
def batch_command(
    targets: Annotated[list[Path], typer.Argument(
        help="Scenario files, sweep files, or folders (every *.yaml under them that is a scenario or a sweep).",
        show_default=False)],
    out_dir: Annotated[Path | None, typer.Option(
        "--out", "-o",
        help="Batch folder [default: results/batch-<time>]. Must be new or empty, unless --resume.")] = None,
    jobs: Annotated[int | None, typer.Option(
        "--jobs", "-j", min=1, help="Runs at a time: local worker processes, or the LocalCluster's workers "
                                    "[default: the cores; 2 for dask].")] = None,
    executor: Annotated[str, typer.Option(
        "--executor", "-e", metavar="local|dask",
        help="local: worker processes on this machine; dask: a Dask LocalCluster, or the cluster at "
             "--scheduler (pip install -e '.[dask]').")] = "local",
    scheduler: Annotated[str | None, typer.Option(
        "--scheduler", metavar="ADDRESS",
        help="Join an existing Dask cluster, e.g. tcp://head:8786 (implies --executor dask).")] = None,
    resume: Annotated[bool, typer.Option(
        "--resume",
        help="Continue the batch in --out: skip runs that completed with the same scenario, code and "
             "library versions; run the rest, each from an empty folder.")] = False,
    timeout: Annotated[float | None, typer.Option(
        "--timeout", min=0.1,
        help="Seconds one run may take; a run past it is stopped and recorded as timeout.")] = None,
    junit: Annotated[Path | None, typer.Option(
        "--junit", help="Write JUnit XML: one test case per run and per expectation (for CI).")] = None,
    no_figures: Annotated[bool, typer.Option(
        "--no-figures", help="No per-run figures and no sweep figures.")] = False,
    no_logs: Annotated[bool, typer.Option(
        "--no-logs", help="Write no run logs (big sweeps; the summaries, made from each run's trace, "
             "are the same, and a run saves ~0.5 ms per tick, ~3 ms with camera noise).")] = False,
    exclude: Annotated[list[str] | None, typer.Option(
        "--exclude", "-x", metavar="PATTERN",
        help="Leave out files whose path matches this glob (e.g. 'scenarios/study/*'), or a folder; "
             "repeatable.")] = None,
    dry_run: Annotated[bool, typer.Option(
        "--dry-run", help="Validate and list the runs; run nothing.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress and no per-run lines.")] = False,
) -> None:
    """Run scenarios and sweeps as one batch, with their expect: blocks as tests.

    Everything is validated before any run starts. Writes index.json, index.csv, index.md,
    runs.jsonl (appended as runs finish: a killed batch keeps them), figures/ and runs/<run id>/.
    Exit code: 0 when every run completed and every expectation holds, 1 otherwise, 2 on bad
    input, 130 when interrupted (finished runs are kept; --resume continues).
    """
    from avs_cli.experiment.executor import make_executor, prestart

    if not dry_run:
        prestart(executor, scheduler)  # the workers' import of the simulation goes on while we plan
    from avs_cli.experiment.batch import check_folder, run_batch  # lazy: the executor pulls the simulation
    from avs_cli.experiment.sweep import plan as make_plan

    plan = make_plan(targets, exclude or ())
    runs = plan.runs
    if dry_run:
        for t in plan.targets:
            _say(f"{t.kind} {t.name} ({t.path}): {len(t.runs)} run(s)")
            for r in t.runs:
                _say(f"  {r.run_id}  {' '.join(r.overrides) or '(as written)'}")
        if plan.skipped:
            _say(f"skipped (neither a scenario nor a sweep): {', '.join(plan.skipped)}")
        return
    kind = "dask" if scheduler is not None else executor
    if out_dir is None:
        out_dir = Path("results") / f"batch-{dt.datetime.now().strftime('%Y%m%d-%H%M%S')}"
    check_folder(out_dir, resume)
    if junit is not None:
        _check_junit(junit)
    command = "avs batch " + " ".join(sys.argv[2:]) if len(sys.argv) > 2 else "avs batch"
    tty = sys.stderr.isatty() and not quiet
    with make_executor(kind, jobs, scheduler) as engine:  # an unreachable scheduler fails here, before any run
        if not quiet:
            console.print(f"avs batch: {len(runs)} run(s) from {len(plan.targets)} file(s) on {kind} -> {out_dir}")
        result = _run_with_progress(run_batch, plan, out_dir, engine, command, resume, timeout, junit,
                                    not no_figures, not no_logs, tty, quiet)
    t = result.index["totals"]
    if not quiet:
        _say(f"{t['finished_runs']} of {t['planned_runs']} runs finished, {t['failed_runs']} did not complete; "
                  f"{t['expectations'] - t['failed_expectations']} of {t['expectations']} expectations hold   "
                  f"index: {out_dir / 'index.md'}")
        for r in result.rows:
            for e in r["expectations"]:
                if not e["pass"]:
                    _say(f"  FAIL {r['run_id']}: {e['expect']} (value {e['value']})")
        for a in result.index["aggregates"]:
            for e in a["expectations"]:
                if not e["pass"]:
                    _say(f"  FAIL {a['group']}: {e['expect']} (value {e['value']} over {e['runs']} runs)")
    if result.interrupted:
        console.print(f"interrupted: {t['finished_runs']} of {t['planned_runs']} runs kept in {out_dir}; "
                      f"continue with: avs batch ... --resume --out {out_dir}")
        raise typer.Exit(130)
    if result.failed:
        raise typer.Exit(1)


#: the start of every JUnit file avs batch writes: one that starts otherwise is not ours
JUNIT_HEAD = '<testsuites name="avs batch">'


def _check_junit(path: Path) -> None:
    """--junit may replace a JUnit file an earlier avs batch wrote, nothing else."""
    from avs_cli.errors import OutputError

    if path.is_symlink() or (path.exists() and not path.is_file()):
        raise OutputError(f"--junit {path}: not a regular file; choose another path")
    if path.exists():
        try:
            head = path.read_text(errors="replace")[:200]
        except OSError as error:
            raise OutputError(f"--junit {path}: cannot read it ({error.strerror})") from None
        if JUNIT_HEAD not in head:
            raise OutputError(f"--junit {path} exists and is not a JUnit file avs batch wrote; "
                              "choose another path or remove it")


def _run_with_progress(run_batch, plan, out_dir, engine, command, resume, timeout, junit, figures, logs,
                       tty, quiet):
    """A progress bar on a terminal (done / running / failed, ETA); else one line per finished run."""
    if not tty:
        def finished(row, counts):
            if not quiet:
                exp = row["expectations"]
                bad = sum(not e["pass"] for e in exp)
                print(f"[{counts.done}/{counts.total}] {row['run_id']}: {row['status']}, {row['verdict']}, "
                      f"expectations {len(exp) - bad}/{len(exp)}, {row['wall_s']:.1f} s", flush=True)

        return run_batch(plan, out_dir, engine, command=command, resume=resume, timeout_s=timeout,
                         figures=figures, keep_logs=logs, junit=junit, on_finish=finished)
    from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn

    with Progress(TextColumn("[bold]avs batch"), BarColumn(), MofNCompleteColumn(), TextColumn("{task.fields[state]}"),
                  console=console, transient=True) as progress:
        task = progress.add_task("batch", total=len(plan.runs), state="")

        def update(counts):
            progress.update(task, completed=counts.done, state=(
                f"running {counts.running}  failed {counts.failed}  ETA {_fmt_eta(counts.eta_s())}"))

        return run_batch(plan, out_dir, engine, command=command, resume=resume, timeout_s=timeout,
                         figures=figures, keep_logs=logs, junit=junit,
                         on_start=lambda run_id, counts: update(counts),
                         on_finish=lambda row, counts: update(counts))
