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
    """The ``avs`` program: the command, then the process's exit (typer ends it with sys.exit)."""
    from avs_cli.cli.early_workers import start_early

    start_early(sys.argv[1:])  # a many-run command's workers import while typer parses
    try:
        app(standalone_mode=True)
    except AvsError as exc:
        typer.echo(f"avs: error: {exc}", err=True)
        sys.exit(2)
    finally:
        _exit_lightly()


def _exit_lightly() -> None:
    """Spare the exit its walks over every object the imports made.

    At exit the interpreter collects its garbage over all of memory, and a command that ran
    the simulation holds ~100,000 objects of pybullet, matplotlib and pydantic: 0.1-0.2 s
    after the work is done (measured 24 Dec, 0.87-0.92 s against 0.68-0.70 s for a process
    that imports what ``avs run`` does and exits). The young garbage is collected now (its
    finalisers run), the rest is frozen out of the exit's collections (``gc.freeze``); atexit
    handlers, flushes and the modules' teardown run as before. Nothing of ours waits for a
    collection: every file is written through a ``with`` block and renamed into place.
    """
    import gc

    gc.collect(1)
    gc.freeze()
