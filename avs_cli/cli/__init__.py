"""The ``avs`` command line: thin commands that parse arguments and call the experiment layer.

Every expected failure (:class:`~avs_cli.errors.AvsError`) becomes one line on stderr and
exit code 2, never a traceback.
"""

from __future__ import annotations

import sys
from typing import IO, Any

import typer

try:  # newer typer vendors its own click: its usage errors are that click's
    from typer._click.exceptions import NoArgsIsHelpError, UsageError
except ImportError:  # pragma: no cover - older typer uses the click package
    from click.exceptions import NoArgsIsHelpError, UsageError  # type: ignore[no-redef]

from avs_cli import __version__
from avs_cli.cli.conventions import ConventionalGroup
from avs_cli.errors import AvsError


class OneLineUsageError(UsageError):
    """A usage error (missing argument, bad option value, unknown option) shown as the one
    line every other expected failure is, ``avs: error: ...``, exit code 2, instead of
    click's usage text, hint and message on three lines."""

    def show(self, file: IO[Any] | None = None) -> None:
        typer.echo(f"avs: error: {self.format_message()}", file=file or typer.get_text_stream("stderr"))


class AvsGroup(ConventionalGroup):
    """The command group: usage errors of every command become OneLineUsageError; each
    command has a complete short line and plain metavars (:mod:`.conventions`)."""

    def make_context(self, info_name: str | None, args: list[str], parent: Any = None, **extra: Any) -> Any:
        return _one_line(super().make_context, info_name, args, parent=parent, **extra)

    def invoke(self, ctx: Any) -> Any:
        return _one_line(super().invoke, ctx)


def _one_line(call: Any, *args: Any, **kwargs: Any) -> Any:
    try:
        return call(*args, **kwargs)
    except NoArgsIsHelpError:
        raise  # `avs` alone prints the help
    except UsageError as exc:
        if isinstance(exc, OneLineUsageError):
            raise
        name = exc.ctx.command_path if exc.ctx is not None else "avs"
        prefix = "" if name == "avs" else f"{name.removeprefix('avs ')}: "
        message = exc.format_message().replace("Input should be", "must be")
        raise OneLineUsageError(prefix + message, exc.ctx) from None


app = typer.Typer(
    cls=AvsGroup,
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
    add_completion=True,  # avs --install-completion / --show-completion
)


def _version(value: bool) -> None:
    if value:
        typer.echo(f"avs {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: bool = typer.Option(
        False, "--version", callback=_version, is_eager=True, help="Print the version and exit."
    ),
) -> None:
    pass


from avs_cli.cli import (  # noqa: E402,F401  (registers the commands)
    batch_cmd,
    bench_cmd,
    claims_cmd,
    compare_cmd,
    log_cmds,
    new_cmd,
    reprocess_cmd,
    run_cmd,
    study_cmd,
)


def main() -> None:
    from avs_cli.cli.early_workers import start_early

    start_early(sys.argv[1:])  # a many-run command's workers import while typer parses
    try:
        app(standalone_mode=True)
    except AvsError as exc:
        typer.echo(f"avs: error: {exc}", err=True)
        sys.exit(2)
