"""Shared CLI pieces: the error wrapper, progress bars, the summary table.

rich is imported on first use (``out.print``, a progress bar, a table), not at import: ``avs
--help`` must not pay for it (see :mod:`avs_cli.cli`).
"""

from __future__ import annotations

import functools
import sys
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any

import typer

from avs_cli.errors import AvsError, LogWarning

if TYPE_CHECKING:
    from rich.console import Console
    from rich.table import Table


class _LazyConsole:
    """A rich Console made on first use (``console.print(...)``)."""

    def __init__(self, **options: Any) -> None:
        self._options = options
        self._console: Console | None = None

    def __getattr__(self, name: str) -> Any:
        if self._console is None:
            from rich.console import Console

            self._console = Console(**self._options)
        return getattr(self._console, name)


console: Console = _LazyConsole(stderr=True)  # type: ignore[assignment]
out: Console = _LazyConsole()  # type: ignore[assignment]


def _show_log_warning(message: Warning | str, category: type[Warning], *args: Any, **kwargs: Any) -> None:
    """Warnings about a damaged log as one line each on stderr; others as Python prints them."""
    if issubclass(category, LogWarning):
        typer.echo(f"avs: warning: {message}", err=True)
    else:
        _python_showwarning(message, category, *args, **kwargs)


_python_showwarning = warnings.showwarning


def expected_errors(fn: Callable[..., Any]) -> Callable[..., Any]:
    """Turn AvsError into one line on stderr and exit code 2 (also under CliRunner)."""

    @functools.wraps(fn)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("always", LogWarning)
                warnings.showwarning = _show_log_warning
                return fn(*args, **kwargs)
        except AvsError as exc:
            typer.echo(f"avs: error: {exc}", err=True)
            raise typer.Exit(2) from None
        except OSError as exc:  # an output path no check foresaw: still one line, naming it
            from avs_cli.logio.safe_io import output_error  # lazy (see avs_cli.cli)

            typer.echo(f"avs: error: {output_error(exc.filename or '?', exc)}", err=True)
            raise typer.Exit(2) from None

    return wrapper


@contextmanager
def progress_bar(
    label: str, total: int, enabled: bool = True, unit: str = "ticks"
) -> Iterator[Callable[[int, int], None]]:
    if not enabled or not sys.stderr.isatty():
        yield lambda done, total_: None
        return
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeRemainingColumn,
    )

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


def _short_phase(name: str) -> str:
    """'2: translate up 0.2' -> '2 up 0.2' (the table must fit 80 columns)."""
    head, _, rest = name.partition(": ")
    words = rest.split()
    if len(words) >= 3 and words[0] in ("translate", "rotate"):
        return f"{head} {'rot ' if words[0] == 'rotate' else ''}{' '.join(words[1:])}"
    return name


def summary_table(summary: dict) -> Table:
    """Per phase: peak errors, return time, checks (fits an 80-column terminal; the rest is in
    summary.json)."""
    from rich import box
    from rich.markup import escape
    from rich.table import Table

    unit = summary.get("angle_unit", "deg")
    table = Table(
        title=(
            escape(f"{summary.get('scenario', '')}: {summary.get('outcome', '')}\n"
                   f"peaks per phase: d_x, d_y, pts [px], |λ-1|, φ [{unit}]; return time [s]; "
                   "own: the motion's feature moved most")
        ),
        title_justify="left",
        box=box.SIMPLE_HEAD,
        padding=(0, 1),
        pad_edge=False,
    )
    for col in ("phase", "d_x", "d_y", "|λ-1|", "φ", "pts", "ret s", "own", "back"):
        table.add_column(col, justify="left" if col == "phase" else "right", no_wrap=True)
    for p in summary.get("phases", []):
        ret = p.get("return_time_s")
        own = p.get("own_feature_moves_most")
        table.add_row(
            _short_phase(p["name"]),
            f"{p['peak']['d_x']:.2f}",
            f"{p['peak']['d_y']:.2f}",
            f"{p['peak']['lambda']:.4f}",
            f"{p['peak']['phi']:.2f}",
            f"{p['peak_point_error_px']:.2f}",
            "-" if "return_time_s" not in p else ("never" if ret is None else f"{ret:.2f}"),
            "-" if own is None else ("yes" if own else f"no:{p['most_moved_feature'].replace('lambda', 'λ')}"),
            "[green]yes[/]" if p["back"] else "[red]no[/]",
        )
    return table


def summary_footer(summary: dict) -> str:
    """The counts the table leaves out."""
    clipped = sum(p["commands_clipped"] for p in summary.get("phases", []))
    lost = sum(p["tracker_losses"] for p in summary.get("phases", []))
    return f"commands clipped: {clipped} ticks; ticks with a lost template: {lost}"


def _fmt_value(v: object) -> str:
    return f"{v:.4g}" if isinstance(v, float) else str(v).lower() if isinstance(v, bool) else str(v)


def expectation_lines(summary: dict) -> list[str]:
    """One line per expectation (value and margin), then the count; or that there are none."""
    from rich.markup import escape

    records = summary.get("expectations") or []
    if not records:
        return ["expectations: none declared (no pass/fail verdict; add an expect: block)"]
    lines = []
    for r in records:
        margin = "" if r.get("margin") is None else f", margin {r['margin']:.4g}"
        mark = "pass" if r["pass"] else "FAIL"
        lines.append(escape(f"  {mark}  {r['expect']}   (value {_fmt_value(r.get('value'))}{margin})"))
    failed = sum(not r["pass"] for r in records)
    lines.append(
        f"expectations: {len(records) - failed} of {len(records)} hold" + (f", {failed} FAIL" if failed else "")
    )
    return lines


# The options every page-making study command shares (avs claims, avs study): one definition.
JobsOption = Annotated[int | None, typer.Option("--jobs", "-j", min=1, help="Runs at a time [default: the cores].")]
ExecutorOption = Annotated[str, typer.Option("--executor", "-e", metavar="local|dask",
                                             help="Where the runs go (as for avs batch).")]
SchedulerOption = Annotated[str | None, typer.Option(
    "--scheduler", metavar="ADDRESS", help="An existing Dask cluster (implies --executor dask).")]


def check_page(committed: Path, fresh: Path, command: str, scratch: Path) -> None:
    """``--check`` of ``avs claims`` and ``avs study``: exit 1, printing where, if the freshly
    made page ``fresh`` says anything else than the committed ``committed`` (other text, or a
    number off by more than one unit of its last printed digit); else say so and remove the
    scratch folder's runs."""
    import shutil

    from avs_cli.experiment.page_check import page_differences

    old = committed.read_text() if committed.is_file() else ""
    new = fresh.read_text()
    differences = page_differences(old, new)
    if differences:
        for line in differences[:40]:
            out.print(line)
        out.print(f"{committed} differs from what today's code makes: regenerate it with "
                  f"`{command}` and commit it with its figures (fresh copy: {fresh.parent})")
        raise typer.Exit(1)
    out.print(f"{committed} is what today's code makes"
              + ("" if old == new else " (to the last printed digit of every number)"))
    shutil.rmtree(scratch / "runs", ignore_errors=True)
