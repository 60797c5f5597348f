"""The CLI as a user meets it: help, a short run, and one-line errors with exit code 2."""

import json
import subprocess
import sys

import pytest
from testkit import one_line_error
from typer.testing import CliRunner

from avs_cli.cli import app

runner = CliRunner()
PAPER = "scenarios/hosoda1998.yaml"


@pytest.fixture(autouse=True)
def _at_repo_root(monkeypatch, request):
    monkeypatch.chdir(request.config.rootpath)




def test_help_lists_the_commands():
    result = runner.invoke(app, ["--help"])
    assert result.exit_code == 0
    assert "run" in result.output and "bench" in result.output


def test_run_help_explains_the_set_option():
    result = runner.invoke(app, ["run", "--help"])
    assert result.exit_code == 0
    assert "--set" in result.output and "--out" in result.output


def test_a_short_run_writes_its_outputs_and_prints_the_summary(tmp_path, short_overrides):
    args = ["run", PAPER, "--out", str(tmp_path / "r")]
    for o in short_overrides:
        args += ["--set", o]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    assert "expectations: none declared" in result.output  # the short scenario declares none
    summary = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert summary["outcome"] == "completed"


def test_a_missing_scenario_is_one_line_and_exit_2():
    line = one_line_error(runner.invoke(app, ["run", "nope.yaml"]))
    assert "nope.yaml: no such scenario file" in line


def test_a_bad_override_is_one_line_and_exit_2():
    line = one_line_error(runner.invoke(app, ["run", PAPER, "--set", "controller.K_a=[1,2]"]))
    assert "controller.K_a" in line


def test_an_unknown_field_in_an_override_is_one_line_and_exit_2():
    line = one_line_error(runner.invoke(app, ["run", PAPER, "--set", "controler.K_a=[1,2,3,4]"]))
    assert "controler: unknown key" in line


def test_the_installed_console_script_reports_errors_without_a_traceback():
    done = subprocess.run(
        [sys.executable, "-c", "from avs_cli.cli import main; main()", "run", "missing.yaml"],
        capture_output=True, text=True,
    )
    assert done.returncode == 2
    assert done.stderr.strip().count("\n") == 0 and "Traceback" not in done.stderr


def test_bench_reports_every_stage_on_a_short_low_resolution_run(tmp_path, short_overrides):
    args = ["bench", PAPER, "--duration", "1.0", "--json", str(tmp_path / "b.json")]
    for o in short_overrides:
        if not o.startswith(("duration_s", "target.motions")):
            args += ["--set", o]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    figures = json.loads((tmp_path / "b.json").read_text())
    assert set(figures["median_ms"]) >= {"render", "physics", "servo", "truth", "logging", "tracker"}
    assert figures["ticks"] == round(1.0 / 0.033)


def test_a_failing_expectation_exits_1_with_its_value_and_a_holding_one_exits_0(tmp_path, short_overrides):
    args = ["run", PAPER, "-q"]
    for o in short_overrides:
        args += ["--set", o]
    fail = runner.invoke(app, [*args, "--out", str(tmp_path / "a"), "--set", 'expect=["all.ticks < 10"]'])
    assert fail.exit_code == 1, fail.output
    summary = json.loads((tmp_path / "a" / "summary.json").read_text())
    assert summary["expectations_pass"] is False
    assert summary["expectations"][0]["value"] == summary["ticks"] and summary["expectations"][0]["margin"] < 0
    ok = runner.invoke(app, [*args, "--out", str(tmp_path / "b"), "--set", 'expect=["all.ticks > 10"]'])
    assert ok.exit_code == 0, ok.output
