"""``avs reprocess``: a recorded log's images through changed servo parameters, open loop."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from avs_cli.cli import app
from avs_cli.cli.common import console, expected_errors, out, progress_bar
from avs_cli.experiment.reprocess import recorded_scenario, reprocess


@app.command("reprocess")
@expected_errors
def reprocess_command(
    log: Annotated[Path, typer.Argument(help="A log written by avs run (log.mcap).")],
    set_: Annotated[
        list[str] | None,
        typer.Option("--set", "-s", metavar="KEY.PATH=VALUE",
                     help="Override a servo parameter (controller, estimator, tracker, features, "
                          "tolerances), e.g. --set controller.K_a='[0.05,0.05,0.8,1.5]'. Repeatable."),
    ] = None,
    out_dir: Annotated[
        Path | None, typer.Option("--out", "-o", help="Output folder [default: next to LOG, reprocess-<hash>].")
    ] = None,
    no_log: Annotated[bool, typer.Option("--no-log", help="Skip reprocess.mcap (diff.json and diff.png only).")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar and no table.")] = False,
) -> None:
    """Re-run the recorded images through the same servo step with changed parameters, OPEN
    LOOP: the estimator is fed the recorded applied commands; the new commands are
    counterfactual (what these parameters would have commanded at each recorded view).
    Writes reprocess.mcap, scenario.yaml, diff.json and diff.png."""
    overrides = set_ or []
    _, recorded = recorded_scenario(log)
    with progress_bar(f"avs reprocess {log.name}", recorded.n_ticks, enabled=not quiet) as progress:
        result = reprocess(log, overrides, out_dir=out_dir, progress=progress, write_log=not no_log)
    diff = result.diff
    if not quiet:
        out.print(f"open loop re-run of {log.name}: {diff['ticks']} ticks, "
                  f"{'identical to the recording' if diff['identical'] else 'differs from the recording'}")
        for name, f in diff["fields"].items():
            if f["ticks_differing"]:
                largest = f["max_abs_difference"]
                out.print(f"  {name}: {f['ticks_differing']} ticks differ"
                          + ("" if largest is None else f", max |Δ| {largest:.3g}"))
        peak = diff["command_applied"]["whole_run"]["peak"]
        out.print("  counterfactual - recorded applied command, peak per joint "
                  f"({diff['joint_unit']} per tick): " + ", ".join(f"{j} {v:.3g}" for j, v in peak.items()))
        out.print(f"outputs: {result.out_dir}")
    if diff["stopped"]:
        console.print(f"[yellow]{diff['stopped']}[/]")
