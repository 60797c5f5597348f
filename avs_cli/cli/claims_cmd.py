"""``avs claims``: the paper's claim measured (scenarios/claims/claims.yaml) and its results page."""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Annotated

import typer

from avs_cli.cli import app
from avs_cli.cli.common import ExecutorOption, JobsOption, SchedulerOption, check_page, expected_errors, out

COMMAND = "avs claims"


@app.command("claims")
@expected_errors
def claims_command(
    sweep: Annotated[Path, typer.Option("--sweep", help="The study's sweep file.")] = Path(
        "scenarios/claims/claims.yaml"),
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="Where the page goes (the runs under runs/).")] = Path(
        "results/claims"),
    jobs: JobsOption = None,
    executor: ExecutorOption = "local",
    scheduler: SchedulerOption = None,
    reuse: Annotated[bool, typer.Option("--reuse", help="Rebuild the page from OUT/runs/ without re-running.")] = False,
    check: Annotated[bool, typer.Option(
        "--check", help="Regenerate the study into a scratch folder under results/ and exit 1 if its page "
                        "says anything else than OUT/README.md: other text, or a number off by more than one unit "
                        "of its last printed digit (what CI's experiments workflow runs).")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No per-run lines.")] = False,
) -> None:
    """The paper's claim, measured: points only (eq. 5) against affine + points (eq. 14).

    Runs the study's sweep closed loop on the paper's target path and writes OUT/README.md
    with the table, figures, a plain verdict on the claim and the fingerprint of the code and
    inputs that made it. Run it from the repository root."""
    from avs_cli.experiment.claims import make_claims_page  # lazy (see avs_cli.cli)
    from avs_cli.experiment.executor import make_executor

    def finished(row: dict, counts: object) -> None:
        if not quiet:
            print(f"[{getattr(counts, 'done', '?')}/{getattr(counts, 'total', '?')}] {row['label']}: "
                  f"{row['status']}, {row['verdict']}, {row['wall_s']:.1f} s", flush=True)

    target = out_dir
    if check:
        target = Path("results") / f"claims-check-{dt.datetime.now().strftime('%Y%m%d-%H%M%S')}"
    kind = "dask" if scheduler is not None else executor
    if reuse and not check:
        verdict, page = make_claims_page(sweep, target, None, reuse=True, command=COMMAND)
    else:
        with make_executor(kind, jobs, scheduler) as engine:
            verdict, page = make_claims_page(sweep, target, engine, reuse=False, command=COMMAND,
                                             on_finish=finished)
    out.print(f"the paper's claim: {verdict}")
    out.print(f"page: {page}")
    if check:
        check_page(out_dir / "README.md", page, COMMAND, target)
