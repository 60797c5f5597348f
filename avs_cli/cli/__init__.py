"""The ``avs`` command line: thin commands that parse arguments and call the experiment layer.

Every expected failure (:class:`~avs_cli.errors.AvsError`) becomes one line on stderr and
exit code 2, never a traceback.
"""

from __future__ import annotations

import sys

import typer

from avs_cli import __version__
from avs_cli.errors import AvsError

app = typer.Typer(
    name="avs",
    help=(
        "Adaptive, uncalibrated visual servoing with affine image features "
        "(Hosoda, Ishida & Asada): run scenarios closed loop in a pybullet eye-in-hand "
        "simulation, log every tick (MCAP, ROS 2 bag, ROS 1 bag), inspect and replay logs, "
        "re-run recorded images with changed gains, compare gain sets, benchmark."
    ),
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    rich_markup_mode=None,  # help texts use [units] and [defaults] literally
    add_completion=False,
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"avs {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(False, "--version", callback=_version, is_eager=True, help="Print the version and exit."),
) -> None:
    pass


from avs_cli.cli import batch_cmd, bench_cmd, claims_cmd, compare_cmd, log_cmds, reprocess_cmd, run_cmd  # noqa: E402,F401  (registers the commands)


def main() -> None:
    try:
        app(standalone_mode=True)
    except AvsError as exc:
        typer.echo(f"avs: error: {exc}", err=True)
        sys.exit(2)
