"""``avs inspect``, ``avs recover``, ``avs replay``: a log (MCAP, ROS 2 bag, ROS 1 bag) back."""

from __future__ import annotations

import contextlib
import time
from pathlib import Path
from typing import Annotated

import typer

from avs_cli.cli import app
from avs_cli.cli.common import expected_errors, out
from avs_cli.errors import LogError

LogArgument = Annotated[
    Path, typer.Argument(help="The log: a .mcap file, a ROS 2 bag directory or a ROS 1 .bag.")
]


def _existing(path: Path) -> Path:
    """The log, checked before anything opens it (a FIFO or a device would block the read)."""
    from avs_cli.experiment.inputs import log_path

    return log_path(path)


def _value(value: object) -> str:
    return "-" if value is None else str(value)


@app.command("inspect")
@expected_errors
def inspect(
    log: LogArgument,
    scenario: Annotated[
        bool, typer.Option("--scenario", help="Print only the embedded scenario YAML (re-runnable).")
    ] = False,
    as_json: Annotated[
        bool,
        typer.Option("--json", help="Print the report as one JSON object (schema avs.inspect/1, see docs/outputs.md)."),
    ] = False,
) -> None:
    """What a log holds: format, duration, topics, scenario, how the run ended.

    Topics come with counts and rates, the embedded scenario with its key parameters;
    --json prints the same as one JSON object for scripts (like `mcap info`)."""
    from rich.table import Table

    from avs_cli.experiment.inspect import inspect_log  # lazy (see avs_cli.cli)

    report = inspect_log(_existing(log))
    if scenario:
        typer.echo(report.scenario_yaml, nl=not report.scenario_yaml.endswith("\n"))
        return
    if as_json:
        import json

        from avs_cli.experiment.inspect import report_json

        typer.echo(json.dumps(report_json(report), indent=2))
        return
    out.print(f"[bold]{report.path}[/]: {report.format}, {report.duration_s:.3f} s simulated")
    out.print(f"run ended: [bold]{report.ended}[/] ({report.ended_detail})")
    table = Table(title_justify="left")
    for column in ("topic", "type", "messages", "rate Hz"):
        table.add_column(column, justify="right" if column in ("messages", "rate Hz") else "left")
    for t in report.topics:
        rate = "-" if t.rate_hz is None else f"{t.rate_hz:.2f}"
        table.add_row(t.topic, t.msgtype, str(t.message_count), rate)
    out.print(table)
    params = ", ".join(f"{k} = {_value(v)}" for k, v in report.parameters.items())
    out.print(f"scenario [bold]{report.scenario_name or '?'}[/]: {params}")


@app.command("recover")
@expected_errors
def recover(
    log: LogArgument,
    out_path: Annotated[
        Path, typer.Option("--out", "-o", help="The complete copy to write (.mcap for MCAP, .bag for ROS 1).")
    ],
) -> None:
    """Write a complete copy of a killed run's log: an MCAP with its summary and footer, or a
    ROS 1 bag with its index (what `rosbag reindex` does). Never writes over or into its
    input; a damaged chunk is kept out (and named); a log with no whole tick is refused."""
    from avs_cli.logio.recover import recover_log  # lazy (see avs_cli.cli)

    recovered = recover_log(_existing(log), out_path)
    kept_out = "".join(f"; {d.describe()}, kept out" for d in recovered.damaged)
    typer.echo(f"wrote {out_path}: {recovered.messages} messages, {recovered.ticks} whole ticks{kept_out}")


@app.command("replay")
@expected_errors
def replay(
    log: LogArgument,
    plots: Annotated[Path | None, typer.Option("--plots", help="Write affine.png and points.png into DIR.")] = None,
    rrd: Annotated[Path | None, typer.Option("--rrd", help="Write a rerun recording (.rrd).")] = None,
    spawn: Annotated[bool, typer.Option("--spawn", help="Open the rerun viewer.")] = False,
    serve: Annotated[
        bool, typer.Option("--serve", help="Serve the recording to a browser viewer on localhost until Ctrl-C.")
    ] = False,
    web_port: Annotated[int, typer.Option("--web-port", help="With --serve: the web viewer's port.")] = 9090,
    host: Annotated[
        str,
        typer.Option(
            "--host", help="With --serve: the address to listen on (not loopback: reachable from the network)."
        ),
    ] = "127.0.0.1",
    force: Annotated[bool, typer.Option("--force", help="Replace an existing non-empty --plots folder.")] = False,
    grpc_port: Annotated[int, typer.Option("--grpc-port", help="With --serve: the recording's gRPC port.")] = 9876,
    start: Annotated[float | None, typer.Option("--start", help="Start [s from the first tick].")] = None,
    end: Annotated[float | None, typer.Option("--end", help="End [s from the first tick].")] = None,
    topics: Annotated[
        list[str] | None, typer.Option("--topics", help="Topics to replay (repeatable) [default: all].")
    ] = None,
) -> None:
    """Replay a log as figures (--plots) or a rerun recording (--rrd, --spawn, --serve), on its
    simulated time."""
    from avs_cli.experiment.replay import (  # lazy (see avs_cli.cli)
        RerunServer,
        Selection,
        is_loopback,
        replay_plots,
        replay_rerun,
    )

    _existing(log)
    if plots is None and rrd is None and not spawn and not serve:
        raise LogError("nothing to do: give --plots DIR, --rrd FILE, --spawn or --serve")
    selection = Selection.of(start, end, topics)
    if plots is not None:
        written = replay_plots(log, plots, selection, force=force)
        out.print("wrote " + ", ".join(str(p) for p in written))
    if rrd is not None or spawn or serve:
        if serve and not is_loopback(host):
            typer.echo(f"avs: warning: serving on {host}: anyone who can reach this machine can watch", err=True)
        with contextlib.ExitStack() as stack:
            server = stack.enter_context(RerunServer(host, grpc_port, web_port)) if serve else None
            if server is not None:
                typer.echo(f"serving: open {server.viewer_url} (Ctrl-C to stop)")
            count = replay_rerun(log, rrd, selection, spawn=spawn, server=server)
            logged = f"logged {count} ticks to rerun" + (f": {rrd}" if rrd is not None else "")
            if server is None:
                typer.echo(logged)
            else:
                try:  # entered before the line that says the recording is whole: a Ctrl-C right after it is a stop
                    typer.echo(logged)
                    while True:
                        time.sleep(1.0)
                except KeyboardInterrupt:
                    typer.echo("stopped serving")
