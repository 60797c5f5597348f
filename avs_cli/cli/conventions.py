"""What a user of command-line tools expects of ``avs --help``: a complete short line per
command in the command list, and metavars that name a kind of value (``PATH``, ``INT``,
``local|dask``), never a Python type (``<list[Path]>``, ``<int range>``)."""

from __future__ import annotations

from typing import Any, Final

from typer.core import TyperGroup

#: The command list's line per command: one complete sentence, short enough for an
#: 80-column terminal (the long help follows in ``avs COMMAND --help``).
SHORT_HELP: Final[dict[str, str]] = {
    "run": "Run a scenario closed loop in the simulation.",
    "batch": "Run scenarios and sweeps as one batch.",
    "bench": "Benchmark the live loop, stage by stage.",
    "claims": "Measure the paper's claim: eq. (5) vs (14).",
    "compare": "Compare gain sets, closed or open loop.",
    "inspect": "Show what a log holds (--json for scripts).",
    "recover": "Write a complete copy of a killed run's log.",
    "replay": "Replay a log as figures or a rerun recording.",
    "reprocess": "Re-run a log's images with changed gains.",
    "new": "Write a commented scenario to start from.",
    "study": "Run the reviewer's study: baselines, tilts, seeds.",
}
#: Metavars for typer's type labels (what is inside its ``<...>``), by lower-case label.
_TYPE_METAVARS: Final[dict[str, str]] = {
    "str": "TEXT",
    "int": "INT",
    "float": "FLOAT",
    "path": "PATH",
    "file": "FILE",
    "directory": "DIR",
    "dir": "DIR",
    "int range": "INT",
    "float range": "FLOAT",
}


def plain_metavar(label: str) -> str:
    """``<list[Path]>`` → ``PATH``, ``<int range>`` → ``INT``, ``<mcap|sqlite3>`` →
    ``mcap|sqlite3``: the kind of one value, as click and argparse write it."""
    inner = label.strip().removeprefix("<").removesuffix(">")
    if inner.startswith("list[") and inner.endswith("]"):
        inner = inner[len("list[") : -1]
    if "|" in inner:
        return inner
    return _TYPE_METAVARS.get(inner.lower(), inner.upper())


def tidy(commands: dict[str, Any]) -> None:
    """Give every command of the group its short line and every option a plain metavar."""
    for name, command in commands.items():
        if name in SHORT_HELP:
            command.short_help = SHORT_HELP[name]
        for param in command.params:
            display = getattr(param, "display_type", None)
            if display is None or getattr(param, "is_flag", False):
                continue
            label = display(None)
            if param.param_type_name == "option":
                if param.metavar is None:
                    param.metavar = plain_metavar(label)
            else:  # an argument's name is its metavar; its kind follows in the help
                kind = plain_metavar(label).lower()
                many = "..." if label.strip("<>").startswith("list[") else ""
                param.display_type_rich = lambda ctx, _shown=f"<{kind}>{many}": _shown


class ConventionalGroup(TyperGroup):
    """A typer command group whose commands follow :func:`tidy` (set up when typer builds it)."""

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        super().__init__(*args, **kwargs)
        tidy(self.commands)
