"""``avs compare``: one scenario under several gain sets, closed loop (or open loop over a log)."""

from __future__ import annotations

import datetime as dt
from pathlib import Path
from typing import Annotated

import typer

from avs_cli.cli import app
from avs_cli.cli.common import expected_errors, out, progress_bar
from avs_cli.errors import ScenarioError


@app.command("compare")
@expected_errors
def compare_command(
    scenario: Annotated[
        Path | None,
        typer.Argument(help="Scenario YAML (closed loop). With --offline the log's own scenario is used."),
    ] = None,
    gains: Annotated[
        list[Path] | None,
        typer.Option("--gains", "-g", help="Gain file(s): YAML mapping of key paths to values, optional label. "
                                           "Repeat the option or list several files after it."),
    ] = None,
    grid: Annotated[
        list[str] | None,
        typer.Option("--grid", metavar="KEY.PATH=V1,V2,...",
                     help="A grid axis, e.g. 'controller.K_a[0]=0.01,0.03,0.1'; several --grid multiply."),
    ] = None,
    set_: Annotated[
        list[str] | None,
        typer.Option("--set", "-s", metavar="KEY.PATH=VALUE", help="Override applied to every gain set (closed loop)."),
    ] = None,
    jobs: Annotated[int | None, typer.Option("--jobs", "-j", min=1, help="Worker processes [default: the cores; "
                                                                          "Dask LocalCluster: 2].")] = None,
    executor: Annotated[
        str, typer.Option("--executor", metavar="local|dask",
                          help="Where the closed-loop runs go: local worker processes or Dask (the dask extra).")
    ] = "local",
    scheduler: Annotated[
        str | None, typer.Option("--scheduler", metavar="ADDRESS",
                                 help="Join this Dask scheduler, e.g. tcp://host:8786 (implies --executor dask) "
                                      "[default: a LocalCluster of --jobs workers].")
    ] = None,
    offline: Annotated[
        Path | None, typer.Option("--offline", help="Compare OPEN LOOP by re-running this log's recorded images.")
    ] = None,
    out_dir: Annotated[
        Path | None, typer.Option("--out", "-o", help="Output folder [default: results/<scenario>/compare-<time>].")
    ] = None,
    force: Annotated[bool, typer.Option(
        "--force", help="Replace an existing non-empty --out folder (atomically, when the comparison ends).")] = False,
    quiet: Annotated[bool, typer.Option("--quiet", "-q", help="No progress bar and no table.")] = False,
    extra: Annotated[
        list[Path] | None,
        typer.Argument(
            metavar="GAIN_FILE",
            help="More gain files: the ones after --gains A.yaml (so `--gains A.yaml B.yaml` works).",
            show_default=False,
        ),
    ] = None,
) -> None:
    """Compare gain sets: closed-loop runs of the same scenario and seed in parallel worker
    processes (local, or on Dask with --executor dask), or (--offline LOG) open-loop re-runs
    of one log. Writes compare.md, compare.csv, compare.json, overlay.png and (closed loop)
    each run's folder with its log."""
    from avs_cli.experiment.compare import (  # lazy (see avs_cli.cli)
        compare_closed_loop,
        compare_offline,
        gain_sets_from,
        validate,
    )
    from avs_cli.experiment.executor import make_executor

    # `--gains a.yaml b.yaml` puts b.yaml among the positional arguments: they are gain files too.
    positional = [*(extra or [])]
    if offline is not None and scenario is not None:
        positional.insert(0, scenario)  # no scenario offline: `--gains a.yaml b.yaml` put b.yaml here
        scenario = None
    if offline is None and scenario is None:
        raise ScenarioError("give a SCENARIO to compare closed loop, or --offline LOG to compare open loop")
    sets = gain_sets_from([*(gains or []), *positional], grid or [])
    stamp = dt.datetime.now().strftime("%Y%m%d-%H%M%S")
    if offline is not None:
        from avs_cli.experiment.inputs import log_path

        log_path(offline)  # before anything opens it (a FIFO or a device would block the read)
        if out_dir is None:
            out_dir = offline.parent / f"compare-offline-{stamp}"
        with progress_bar("avs compare --offline (open loop)", 0, enabled=not quiet) as progress:
            rows = compare_offline(offline, sets, out_dir, progress=progress, force=force)
    else:
        scenarios = validate(scenario, set_ or [], sets)
        if out_dir is None:
            out_dir = Path("results") / scenarios[0].name / f"compare-{stamp}"
        with make_executor(executor, jobs, scheduler) as runner, progress_bar(
                f"avs compare {scenarios[0].name}", len(sets), enabled=not quiet, unit="runs") as progress:
            rows = compare_closed_loop(scenario, sets, out_dir, base=set_ or [], progress=progress, executor=runner,
                                       force=force)
    if not quiet:
        from rich.table import Table

        mode = "OPEN LOOP" if offline is not None else "closed loop"
        table = Table(title=f"avs compare ({mode})", title_justify="left")
        for col in ("gain set", "verdict", "clipped", "lost", "error"):
            table.add_column(col)
        for r in rows:
            s = r.summary or {}
            lost = sum(p["tracker_losses"] for p in s.get("phases", [])) if s else "-"
            table.add_row(r.label, r.verdict, str(s.get("commands_clipped", "-")), str(lost), r.error or "")
        out.print(table)
        out.print(f"outputs: {out_dir}")
