"""The workers' server's head start (``avs_cli.cli.early_workers``): which command lines start
it before typer parses them, and that one started there is the one the command then uses.

The end-to-end behaviour of such commands (a batch through ``main()``, its Ctrl-C, its kill,
its lock) is covered where those are tested (``test_cli_kill_and_lock.py`` runs ``main()``).
"""

import subprocess
import sys
from pathlib import Path

import pytest

from avs_cli.cli.early_workers import MANY_RUN_COMMANDS, guess_executor


@pytest.mark.parametrize(("args", "expected"), [
    (["batch", "scenarios/"], "local"),
    (["batch", "sweep.yaml", "-j", "2", "-q"], "local"),
    (["batch", "sweep.yaml", "--executor", "dask"], "dask"),
    (["batch", "sweep.yaml", "-e", "dask"], "dask"),
    (["batch", "sweep.yaml", "--executor=dask"], "dask"),
    (["batch", "sweep.yaml", "-edask"], "dask"),
    (["batch", "sweep.yaml", "--executor", "local"], "local"),
    (["batch", "sweep.yaml", "--executor", "nonsense"], "local"),  # the command itself refuses it
    (["compare", "s.yaml", "--grid", "controller.rate_limit=0.1,0.2"], "local"),
    (["compare", "s.yaml", "--executor", "dask"], "dask"),
    (["claims", "--jobs", "2"], "local"),
    (["study", "--check"], "local"),
    # nothing on local workers: no server
    (["batch", "sweep.yaml", "--dry-run"], None),
    (["batch", "--help"], None),
    (["batch", "sweep.yaml", "--scheduler", "tcp://head:8786"], None),
    (["batch", "sweep.yaml", "--scheduler=tcp://head:8786"], None),
    (["compare", "--offline", "log.mcap", "--gains", "a.yaml", "b.yaml"], None),
    (["claims", "--reuse"], None),
    (["study", "--reuse", "-o", "copy"], None),
    (["run", "scenarios/quick.yaml"], None),
    (["reprocess", "log.mcap"], None),
    (["--version"], None),
    ([], None),
])
def test_which_command_lines_start_the_workers_early(args, expected):
    assert guess_executor(args) == expected


def test_the_options_scanned_are_the_commands_own():
    # the scan repeats option names the commands declare: a renamed option must fail here,
    # not silently start a server in vain (or none)
    import typer.main

    from avs_cli.cli import app
    from avs_cli.cli.early_workers import NO_WORKERS

    commands = typer.main.get_command(app).commands
    declared = {name: {o for p in commands[name].params for o in getattr(p, "opts", [])}
                for name in MANY_RUN_COMMANDS}
    for option in NO_WORKERS - {"--help"}:
        assert any(option in opts for opts in declared.values()), option
    for name, opts in declared.items():
        assert {"--executor", "--scheduler"} <= opts, name
        assert "-e" in opts or name == "compare", name  # compare has no short form


def test_the_commands_are_those_that_prestart_their_workers():
    # each of them also calls executor.prestart, or hands its runs to make_executor, itself
    cli = Path(__file__).resolve().parents[2] / "avs_cli" / "cli"
    for command in MANY_RUN_COMMANDS:
        source = (cli / f"{command}_cmd.py").read_text()
        assert "make_executor" in source, command


CHILDREN = """
import os, sys
from avs_cli.cli.early_workers import start_early
start_early(sys.argv[1:])
with open(f"/proc/{os.getpid()}/task/{os.getpid()}/children") as f:
    print(len(f.read().split()))
"""


@pytest.mark.skipif(not Path("/proc/self/task").exists(), reason="reads the child processes from /proc")
@pytest.mark.parametrize(("args", "starts"), [(["batch", "x.yaml"], True), (["batch", "x.yaml", "--dry-run"], False),
                                               (["run", "x.yaml"], False)])
def test_a_head_start_starts_the_server_or_nothing(args, starts):
    # the server, and multiprocessing's resource tracker beside it; or no process at all
    done = subprocess.run([sys.executable, "-c", CHILDREN, *args], capture_output=True, text=True,
                          timeout=120, check=True)
    assert (int(done.stdout.strip()) > 0) == starts, done.stderr


def test_a_bad_command_line_after_a_head_start_is_still_one_line_and_exit_2(tmp_path):
    done = subprocess.run([sys.executable, "-c", "from avs_cli.cli import main; main()", "batch", "nope.yaml"],
                          capture_output=True, text=True, timeout=120, cwd=tmp_path)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines() == ["avs: error: nope.yaml: no such file or folder"]
