"""Shared CLI pieces: the error wrapper, progress bars, the summary table."""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from contextlib import contextmanager
from typing import Any, Iterator

import typer
from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn
from rich.table import Table

from avs_cli.errors import AvsError

console = Console(stderr=True)
out = Console()


def expected_errors(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Turn AvsError into one line on stderr and exit code 2 (also under CliRunner)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return fn(*args, **kwargs)
        except AvsError as exc:
            typer.echo(f"avs: error: {exc}", err=True)
            raise typer.Exit(2) from None

    return wrapper


@contextmanager
def progress_bar(label: str, total: int, enabled: bool = True, unit: str = "ticks") -> Iterator[Callable[[int, int], None]]:
    if not enabled or not sys.stderr.isatty():
        yield lambda done, total_: None
        return
    with Progress(
        TextColumn("[bold]{task.description}"),
        BarColumn(),
        MofNCompleteColumn(),
        TextColumn(unit),
        TimeRemainingColumn(),
        console=console,
        transient=True,
    ) as progress:
        task = progress.add_task(label, total=total)
        yield lambda done, total_: progress.update(task, completed=done)


def summary_table(summary: dict) -> Table:
    unit = summary.get("angle_unit", "deg")
    table = Table(title=f"{summary.get('scenario', '')}: {summary.get('outcome', '')}", title_justify="left")
    for col in ("phase", "peak |d_x| px", "peak |d_y| px", "peak |λ-1|", f"peak |φ| {unit}",
                "peak point px", "return s", "own moves most", "clipped", "lost", "back"):
        table.add_column(col, justify="right" if col != "phase" else "left")
    for p in summary.get("phases", []):
        ret = p.get("return_time_s")
        own = p.get("own_feature_moves_most")
        table.add_row(
            p["name"],
            f"{p['peak']['d_x']:.2f}",
            f"{p['peak']['d_y']:.2f}",
            f"{p['peak']['lambda']:.4f}",
            f"{p['peak']['phi']:.3f}",
            f"{p['peak_point_error_px']:.2f}",
            "-" if "return_time_s" not in p else ("never" if ret is None else f"{ret:.2f}"),
            "-" if own is None else ("yes" if own else f"no ({p['most_moved_feature']})"),
            str(p["commands_clipped"]),
            str(p["tracker_losses"]),
            "[green]yes[/]" if p["back"] else "[red]no[/]",
        )
    return table
