"""``avs study``: the study of issue 12 (the sweeps in scenarios/study/) and its results page."""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Annotated

import typer

from avs_cli.cli import app
from avs_cli.cli.common import ExecutorOption, JobsOption, SchedulerOption, check_page, expected_errors, out

COMMAND = "avs study"
#: where the whole study's page is published
PUBLISHED = Path("results/study")


@app.command("study")
@expected_errors
def study_command(
    study_dir: Annotated[Path, typer.Option("--sweeps", help="The folder of the study's sweep files.")] = Path(
        "scenarios/study"),
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="Where the page goes (the runs under runs/).")] = Path(
        "results/study"),
    reduced: Annotated[bool, typer.Option(
        "--reduced", help="Fewer seeds, 160x160 images, every time halved; the page says so.")] = False,
    only: Annotated[list[str] | None, typer.Option(
        "--only", help="Run only these sections (central, baselines, nullspace, adaptation, statistics, "
                       "seventh); repeatable.")] = None,
    jobs: JobsOption = None,
    executor: ExecutorOption = "local",
    scheduler: SchedulerOption = None,
    reuse: Annotated[bool, typer.Option("--reuse", help="Rebuild the page from OUT/runs/ without re-running.")] = False,
    check: Annotated[bool, typer.Option(
        "--check", help="Run the study into a scratch folder under results/ and exit 1 if its page says anything "
                        "else than OUT/README.md: other text, or a number off by more than one unit of its last "
                        "printed digit (what CI's experiments workflow runs).")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No per-run lines.")] = False,
) -> None:
    """The study of issue 12: central case, fair baselines, the null-space task, adaptation,
    statistics and the seventh joint, each a sweep in scenarios/study/; writes OUT/README.md
    with tables (mean ± std, worst seed), figures and the fingerprint. Run it from the
    repository root."""
    from avs_cli.experiment.executor import make_executor, prestart  # lazy (see avs_cli.cli)

    if not reuse:
        prestart(executor, scheduler)  # the workers' import of the simulation goes on meanwhile
    from avs_cli.experiment.study import SECTIONS, make_study_page

    known = [s for s, _, _ in SECTIONS]
    for name in only or []:
        if name not in known:
            raise typer.BadParameter(f"--only {name}: the sections are {', '.join(known)}")

    def finished(row: dict, counts: object) -> None:
        if not quiet:
            print(f"[{getattr(counts, 'done', '?')}/{getattr(counts, 'total', '?')}] {row['target']} {row['label']} "
                  f"s{row['seed']}: {row['status']}, {row['wall_s']:.1f} s", flush=True)

    kind = "dask" if scheduler is not None else executor
    target = out_dir
    published = (out_dir / "README.md").is_file() and out_dir.resolve() == PUBLISHED.resolve()
    if (only or reduced) and not check and published:
        # the published page is the whole study's: a partial or reduced page does not replace it
        raise typer.BadParameter(f"{'--only' if only else '--reduced'} makes a page of part of the study; "
                                 f"{out_dir / 'README.md'} is the whole study's: give --out DIR")
    if check:
        if reuse or only:
            raise typer.BadParameter("--check runs the whole study afresh: leave out --reuse and --only")
        if not (out_dir / "README.md").is_file():
            raise typer.BadParameter(f"--check: there is no {out_dir / 'README.md'} to compare with; "
                                     f"make it with `{COMMAND}`")
        target = Path("results") / f"study-check-{dt.datetime.now().strftime('%Y%m%d-%H%M%S')}"
    if reuse:
        from avs_cli.experiment.study import RUNS_DIR

        for stem in only or known:
            if (study_dir / f"{stem}.yaml").is_file() and not (out_dir / RUNS_DIR / stem / "index.json").is_file():
                raise typer.BadParameter(f"--reuse: {out_dir / RUNS_DIR / stem} holds no runs of section {stem}; "
                                         f"run `{COMMAND}` without --reuse (or --only the sections that have runs)")
        page = make_study_page(study_dir, target, None, reduced, reuse=True, command=COMMAND, only=only or ())
    else:
        with make_executor(kind, jobs, scheduler) as engine:
            page = make_study_page(study_dir, target, engine, reduced, command=COMMAND, only=only or (),
                                   on_finish=finished)
    out.print(f"page: {page}")
    if check:
        check_page(out_dir / "README.md", page, COMMAND, target)
