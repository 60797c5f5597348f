"""Start-up: ``avs --help`` (and every ``avs CMD --help``) loads none of the heavy libraries.

The CLI modules import the experiment layer (and through it pybullet, matplotlib, rerun, the
log readers, OpenCV) only inside the command functions that use them, so that ``avs --help``
and a typo cost a fraction of a second (issue 9: ≤ 0.3 s). A command added under
``avs_cli/cli/`` is covered automatically: if this test fails for it, move its
``from avs_cli.experiment... import ...`` (and ``from rich.table import Table``) lines from the
module's top into the body of its command function (see ``run_cmd.py``), and import only
``typer``, ``avs_cli.errors`` and ``avs_cli.cli.common`` at module level.
"""

import subprocess
import sys
from pathlib import Path

import pytest

#: What the CLI must not load before a command runs (top-level package names).
HEAVY = ("matplotlib", "pybullet", "rerun", "rosbags", "mcap", "cv2", "rich")

PROBE = """
import sys
from avs_cli.cli import app
args = {args!r}
try:
    app(args, standalone_mode=False)
except SystemExit:
    pass
heavy = {heavy!r}
loaded = sorted({{m.split('.')[0] for m in sys.modules}} & set(heavy))
print('LOADED', ','.join(loaded))
"""


def _loaded(args: list[str]) -> list[str]:
    done = subprocess.run(
        [sys.executable, "-c", PROBE.format(args=args, heavy=HEAVY)],
        capture_output=True, text=True, timeout=120, check=False,
    )
    assert done.returncode == 0, done.stdout + done.stderr
    line = [x for x in done.stdout.splitlines() if x.startswith("LOADED")][-1]
    names = line.removeprefix("LOADED").strip()
    return names.split(",") if names else []


def _commands() -> list[str]:
    from avs_cli.cli import app

    return sorted(c.name or c.callback.__name__ for c in app.registered_commands)


def test_importing_the_cli_loads_no_heavy_library():
    code = (
        "import sys, avs_cli.cli;"
        f"bad = sorted({{m.split('.')[0] for m in sys.modules}} & set({HEAVY!r}));"
        "print(bad); sys.exit(1 if bad else 0)"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, (
        f"import avs_cli.cli loaded {done.stdout.strip()}: import them inside the command "
        "functions (see this test module's docstring)" + done.stderr
    )


def test_avs_help_loads_no_heavy_library():
    assert _loaded(["--help"]) == []


@pytest.mark.parametrize("command", _commands())
def test_every_command_help_loads_no_heavy_library(command):
    assert _loaded([command, "--help"]) == [], f"avs {command} --help: see this module's docstring"


def test_the_installed_avs_help_runs_in_a_subprocess():
    script = Path(sys.executable).with_name("avs")  # the console script next to this interpreter
    if not script.exists():
        pytest.skip("the avs console script is not installed next to this interpreter")
    done = subprocess.run([str(script), "--help"], capture_output=True, text=True, timeout=120, check=False)
    assert done.returncode == 0, done.stderr
    assert "reprocess" in done.stdout and "replay" in done.stdout


EXITS = """
import atexit, sys, tempfile
from pathlib import Path
held = tempfile.TemporaryDirectory()  # cleaned by its finaliser at exit, as a command's would be
Path(sys.argv[1]).write_text(held.name)
atexit.register(print, "atexit ran", flush=True)
sys.argv[1:] = ["--version"]
from avs_cli.cli import main
main()
"""


def test_the_program_exits_lightly_with_its_output_and_exit_handlers_intact(tmp_path):
    # main() freezes the objects left at its end out of the exit's collections; the output,
    # the atexit handlers and the finalisers they run are the same
    where = tmp_path / "held.txt"
    done = subprocess.run([sys.executable, "-c", EXITS, str(where)], capture_output=True, text=True, timeout=120)
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == [f"avs {__import__('avs_cli').__version__}", "atexit ran"]
    assert not Path(where.read_text()).exists()
