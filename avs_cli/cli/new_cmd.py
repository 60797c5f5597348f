"""``avs new``: a commented scenario to start from."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from avs_cli.cli import app
from avs_cli.cli.common import expected_errors


@app.command("new")
@expected_errors
def new(
    name: Annotated[str, typer.Argument(help="Scenario name (letters, digits, _.-); also the file name.")],
    out_path: Annotated[
        Path | None, typer.Option("--out", "-o", help="Where to write it [default: NAME.yaml here].")
    ] = None,
) -> None:
    """Write a commented scenario to start from: the paper's gains on small images, one
    move right, every field explained. Never overwrites a file; then `avs run NAME.yaml`."""
    from avs_cli.experiment.starter import new_scenario

    path = new_scenario(name, out_path)
    typer.echo(f"wrote {path}: edit it, then `avs run {path}`")
