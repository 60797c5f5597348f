"""``avs run``: one scenario, closed loop, in the simulation."""

from __future__ import annotations

import datetime as dt
import signal
from pathlib import Path
from typing import Annotated

import typer

from avs_cli.cli import app
from avs_cli.cli.common import (
    console,
    expectation_lines,
    expected_errors,
    out,
    progress_bar,
    summary_footer,
    summary_table,
)


@app.command("run")
@expected_errors
def run(
    scenario: Annotated[Path, typer.Argument(help="Scenario YAML, e.g. scenarios/hosoda1998.yaml.")],
    set_: Annotated[
        list[str] | None,
        typer.Option("--set", "-s", metavar="KEY.PATH=VALUE",
                     help="Override a scenario field (YAML value), e.g. --set controller.K_a='[0.05,0.05,0.8,1.5]'. "
                          "Repeatable."),
    ] = None,
    out_dir: Annotated[
        Path | None, typer.Option("--out", "-o", help="Output folder [default: results/<scenario name>/<run id>].")
    ] = None,
    no_figures: Annotated[bool, typer.Option("--no-figures", help="Skip affine.png and points.png.")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar and no table.")] = False,
    force: Annotated[
        bool,
        typer.Option("--force", help="Replace an existing non-empty --out folder (atomically, when the run ends)."),
    ] = False,
    log_format: Annotated[
        str | None,
        typer.Option("--log-format", metavar="mcap|rosbag2|rosbag1",
                     help="Log format (scenario field log.format) [default: the scenario's, mcap]."),
    ] = None,
    storage: Annotated[
        str | None,
        typer.Option("--storage", metavar="mcap|sqlite3",
                     help="ROS 2 bag storage (scenario field log.storage) [default: mcap]."),
    ] = None,
    duration: Annotated[
        float | None,
        typer.Option("--duration", metavar="S", min=0.0,
                     help="Run only S seconds of simulated time; target motions that end later are "
                          "dropped (one line says which)."),
    ] = None,
) -> None:
    """Run a scenario closed loop: pybullet eye-in-hand simulation through the whole tracker ->
    features -> estimator -> controller pipeline. Writes the log (log.mcap, log_rosbag2/ or
    log.bag), summary.json, scenario.yaml
    (fully resolved), affine.png and points.png.

    Exit code: 0 when every expectation of the scenario's expect: block holds (or it has
    none), 1 when one fails, 2 on bad input; Ctrl-C (SIGINT) or SIGTERM stop the run after
    the current tick, finish its log and summary, and exit 130 / 143."""
    # lazy: pybullet, matplotlib (see avs_cli.cli)
    from avs_cli.experiment.run import run_scenario
    from avs_cli.experiment.scenario import load_scenario

    # The format is part of the scenario (and so embedded in the log): pass it as overrides.
    overrides = list(set_ or [])
    overrides += [f"log.format={log_format}"] if log_format is not None else []
    overrides += [f"log.storage={storage}"] if storage is not None else []
    if duration is None:
        s = load_scenario(scenario, overrides)
    else:
        from avs_cli.experiment.starter import shortened

        s, dropped = shortened(scenario, overrides, duration)
        if dropped:
            typer.echo(f"avs: --duration {duration:g}: dropped {len(dropped)} motion(s) that end later: "
                       + ", ".join(dropped), err=True)
    if out_dir is None:
        run_id = dt.datetime.now().strftime("%Y%m%d-%H%M%S") + f"-seed{s.seed}"
        out_dir = Path("results") / s.name / run_id
        for n in range(2, 100):  # two runs started in the same second get their own folders
            if not out_dir.exists():
                break
            out_dir = Path("results") / s.name / f"{run_id}-{n}"
    with progress_bar(f"avs run {s.name}", s.n_ticks, enabled=not quiet) as progress:
        result = run_scenario(s, out_dir, progress=progress, figures=not no_figures, force=force)
    if result.stopped_by is not None:
        ticks = len(result.trace.t_s)
        typer.echo(
            f"avs: {signal.Signals(result.stopped_by).name}: {result.summary.get('outcome')}; "
            f"{result.log_path} is finished and holds {ticks} whole ticks; summary.json written",
            err=True,
        )
        raise typer.Exit(128 + result.stopped_by)
    if not quiet:
        out.print(summary_table(result.summary))
        out.print(summary_footer(result.summary))
        for line in expectation_lines(result.summary):
            out.print(line)
        out.print(f"verdict: {result.summary.get('verdict')}    outputs: {out_dir}")
    if result.summary.get("first_tracker_loss_s") is not None:
        console.print(f"[yellow]the tracker lost a template at t = {result.summary['first_tracker_loss_s']:.2f} s[/]")
    if not result.summary.get("outcome", "").startswith("completed"):
        console.print(f"[yellow]run ended early: {result.summary.get('outcome')}[/]")
    if result.summary.get("expectations_pass") is False:
        raise typer.Exit(1)
