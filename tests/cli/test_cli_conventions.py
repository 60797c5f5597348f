"""What a user of command-line tools expects: complete command lines in `avs --help`, plain
metavars, choices shown, shell completion, `avs inspect --json`, `avs new`, `scenarios/quick.yaml`
and `avs run --duration`."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest
from testkit import PAPER, ROOT, TINY, one_line_error
from typer.testing import CliRunner

from avs_cli.cli import app
from avs_cli.cli.conventions import SHORT_HELP, plain_metavar
from avs_cli.experiment.inspect import JSON_SCHEMA
from avs_cli.experiment.run import run_scenario
from avs_cli.experiment.scenario import load_scenario
from avs_cli.logio.reader import summarize

runner = CliRunner()
WIDE = {"COLUMNS": "100"}
COMMANDS = sorted(SHORT_HELP)
PYTHON_TYPES = re.compile(r"<(list\[|int|float|str|bool|tuple|Path)|range>")


def help_of(*args: str) -> str:
    result = runner.invoke(app, [*args, "--help"], env=WIDE)
    assert result.exit_code == 0, result.output
    return result.output


def test_every_command_lists_a_complete_short_line() -> None:
    listing = help_of().split("Commands:")[1]
    for name in COMMANDS:
        (line,) = [candidate for candidate in listing.splitlines() if candidate.split()[:1] == [name]]
        assert line.split(None, 1)[1] == SHORT_HELP[name]
        assert SHORT_HELP[name].endswith(".") and "..." not in line
        assert len(line) <= 80


def test_no_help_text_shows_a_python_type_as_metavar() -> None:
    for name in COMMANDS:
        shown = PYTHON_TYPES.findall(help_of(name))
        assert not shown, f"avs {name} --help shows {shown}"


@pytest.mark.parametrize(("label", "metavar"), [
    ("<list[Path]>", "PATH"), ("<int range>", "INT"), ("<str>", "TEXT"), ("<float>", "FLOAT"),
    ("<mcap|sqlite3>", "mcap|sqlite3"), ("<list[str]>", "TEXT"),
])
def test_typers_type_labels_become_plain_metavars(label, metavar) -> None:
    assert plain_metavar(label) == metavar


def test_log_format_and_storage_show_their_choices() -> None:
    text = help_of("run")
    assert "--log-format mcap|rosbag2|rosbag1" in text
    assert "--storage mcap|sqlite3" in text


def test_shell_completion_is_offered() -> None:
    text = help_of()
    assert "--install-completion" in text and "--show-completion" in text


def test_the_positional_gain_files_of_compare_are_explained() -> None:
    text = help_of("compare")
    assert "[GAIN_FILE]..." in text.splitlines()[0]
    assert re.search(r"GAIN_FILE <path>\.\.\.\s+More gain files", text)


@pytest.fixture(scope="module")
def tiny_log(tmp_path_factory) -> Path:
    return run_scenario(load_scenario(PAPER, TINY), tmp_path_factory.mktemp("conv") / "run", figures=False).log_path


def test_inspect_json_is_one_object_of_the_documented_schema(tiny_log) -> None:
    result = runner.invoke(app, ["inspect", str(tiny_log), "--json"])
    assert result.exit_code == 0, result.output
    report = json.loads(result.output)
    assert set(report) == {
        "schema", "path", "format", "duration_s", "ticks", "ended", "ended_detail", "scenario", "topics"
    }
    assert report["schema"] == JSON_SCHEMA and report["format"] == "mcap"
    assert report["ended"] == "complete" and report["ticks"] == 61
    assert set(report["scenario"]) == {"name", "parameters"}
    assert report["scenario"]["parameters"]["period_s"] == 0.033
    summary = summarize(tiny_log)
    assert [(t["topic"], t["type"], t["messages"]) for t in report["topics"]] == [
        (t.topic, t.msgtype, t.message_count) for t in summary.topics
    ]
    rates = {t["topic"]: t["rate_hz"] for t in report["topics"]}
    assert rates["/avs/scenario"] is None and abs(rates["/camera/image"] - 1 / 0.033) < 0.01


def test_avs_new_writes_a_scenario_that_loads_and_never_overwrites(tmp_path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, ["new", "first_try"])
    assert result.exit_code == 0, result.output
    path = tmp_path / "first_try.yaml"
    text = path.read_text()
    assert text.count("#") > 20  # commented
    scenario = load_scenario(path)
    assert scenario.name == "first_try" and len(scenario.target.motions) == 1
    assert "not overwriting" in one_line_error(runner.invoke(app, ["new", "first_try"]))
    assert path.read_text() == text
    assert "scenario name" in one_line_error(runner.invoke(app, ["new", ".hidden"]))


def test_quick_yaml_is_a_few_seconds_on_small_images_with_one_motion() -> None:
    quick = load_scenario(ROOT / "scenarios" / "quick.yaml")
    assert quick.duration_s <= 10 and quick.camera.width_px <= 200 and len(quick.target.motions) == 1


def test_run_duration_drops_the_motions_that_end_later_and_says_so(tmp_path) -> None:
    small = [o for o in TINY if not o.startswith(("duration_s", "target.motions"))]
    args = ["run", str(PAPER), "--duration", "1", "-q", "--no-figures", "--out", str(tmp_path / "run")]
    for o in small:
        args += ["--set", o]
    result = runner.invoke(app, args)
    assert result.exit_code in (0, 1), result.output  # 1: the paper's expect: lines need the phases
    (note,) = [line for line in result.output.splitlines() if "--duration" in line]
    assert "dropped 4 motion(s)" in note and "rotate optical (46.0-52.0 s)" in note
    summary = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert summary["ticks"] == round(1 / 0.033)


def test_run_duration_drops_the_expect_block_with_the_motions_it_spoke_of(tmp_path) -> None:
    small = [o for o in TINY if not o.startswith(("duration_s", "target.motions", "expect"))]
    args = ["run", str(PAPER), "--duration", "1", "-q", "--no-figures", "--out", str(tmp_path / "run")]
    for o in small:
        args += ["--set", o]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output  # no expectations left to fail
    (note,) = [line for line in result.output.splitlines() if "--duration" in line]
    assert "and the expect: block (8 lines about the whole path)" in note
    assert json.loads((tmp_path / "run" / "summary.json").read_text())["expectations"] == []


def test_every_command_has_its_complete_short_line() -> None:
    from avs_cli.cli import app as root

    names = {c.name for c in root.registered_commands}
    assert names == set(SHORT_HELP), names ^ set(SHORT_HELP)
