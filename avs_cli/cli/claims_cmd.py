"""``avs claims``: the paper's claim measured (scenarios/claims/claims.yaml) and its results page."""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Annotated

import typer

from avs_cli.cli import app
from avs_cli.cli.common import ExecutorOption, JobsOption, SchedulerOption, check_page, expected_errors, out

COMMAND = "avs claims"


def check_study_findings(path: Path) -> None:
    """The study's findings file that the page quotes, if there is one, is what ``avs study``
    writes (ScenarioError, one line, before any run starts, if not)."""
    import json

    from avs_cli.errors import ScenarioError

    if not path.is_file():
        return
    problem = None
    try:
        data = json.loads(path.read_text())
    except (ValueError, UnicodeDecodeError) as exc:
        problem = f"not valid JSON ({exc.__class__.__name__})"
    else:
        cases = data.get("claim_cases") if isinstance(data, dict) else None
        if not isinstance(data, dict) or not isinstance(data.get("claim_summary"), str) or not isinstance(
                cases, list) or not all(isinstance(c, dict) and isinstance(c.get("outcome"), str)
                                        and isinstance(c.get("sentence"), str) for c in cases):
            problem = "not the study's findings (claim_summary, claim_cases with outcome and sentence)"
    if problem:
        raise ScenarioError(f"{path}: {problem}; regenerate it with `avs study` (or move it away)")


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
    from avs_cli.experiment.executor import make_executor, prestart

    if not reuse:
        prestart(executor, scheduler)  # the workers' import of the simulation goes on meanwhile
    from avs_cli.experiment.claims import make_claims_page  # lazy (see avs_cli.cli)

    def finished(row: dict, counts: object) -> None:
        if not quiet:
            print(f"[{getattr(counts, 'done', '?')}/{getattr(counts, 'total', '?')}] {row['label']}: "
                  f"{row['status']}, {row['verdict']}, {row['wall_s']:.1f} s", flush=True)

    from avs_cli.experiment.claims import STUDY_FINDINGS

    check_study_findings(STUDY_FINDINGS)
    target = out_dir
    if check:
        target = Path("results") / f"claims-check-{dt.datetime.now().strftime('%Y%m%d-%H%M%S')}"
    kind = "dask" if scheduler is not None else executor
    if reuse and not check:
        if not (out_dir / "runs" / "index.json").is_file():
            raise typer.BadParameter(f"--reuse: {out_dir / 'runs'} holds no runs to rebuild the page from; "
                                     f"run `{COMMAND}` without --reuse")
        verdict, page = make_claims_page(sweep, target, None, reuse=True, command=COMMAND)
    else:
        with make_executor(kind, jobs, scheduler) as engine:
            verdict, page = make_claims_page(sweep, target, engine, reuse=False, command=COMMAND,
                                             on_finish=finished)
    out.print(f"the paper's claim: {verdict}")
    out.print(f"page: {page}")
    if check:
        check_page(out_dir / "README.md", page, COMMAND, target)
