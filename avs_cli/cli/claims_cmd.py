"""``avs claims``: the paper's claim measured (scenarios/claims/) and its results page."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from avs_cli.cli import app
from avs_cli.cli.common import expected_errors, out, progress_bar
from avs_cli.errors import ScenarioError

COMMAND = "avs claims"


@app.command("claims")
@expected_errors
def claims_command(
    spec: Annotated[Path, typer.Option("--spec", help="The study: a folder with gains/*.yaml.")] = Path("scenarios/claims"),
    scenario: Annotated[Path, typer.Option("--scenario", help="The scenario every gain set runs.")] = Path(
        "scenarios/hosoda1998.yaml"),
    out_dir: Annotated[Path, typer.Option("--out", "-o", help="Where the page goes (runs under runs/).")] = Path(
        "results/claims"),
    jobs: Annotated[int | None, typer.Option("--jobs", "-j", min=1, help="Worker processes [default: the cores].")] = None,
    reuse: Annotated[bool, typer.Option("--reuse", help="Rebuild the page from runs/compare.json without re-running.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar.")] = False,
) -> None:
    """Run points only (eq. 5) against affine + points (eq. 14) over the study's gains, closed
    loop on the paper's target path, and write OUT/README.md with the table, figures and a
    plain verdict on the paper's claim."""
    from avs_cli.experiment.claims import make_claims_page  # lazy (see avs_cli.cli)

    gain_files = sorted((spec / "gains").glob("*.yaml"))
    if not gain_files:
        raise ScenarioError(f"{spec}: no gain files under gains/")
    with progress_bar("avs claims", len(gain_files), enabled=not quiet, unit="runs") as progress:
        verdict, page = make_claims_page(scenario, gain_files, out_dir, jobs=jobs, reuse=reuse,
                                         command=COMMAND, progress=progress)
    out.print(f"the paper's claim: {verdict}")
    out.print(f"page: {page}")
