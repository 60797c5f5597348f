"""avs reprocess and avs compare as a user meets them."""

import json

import pytest
from testkit import TINY, one_line_error
from typer.testing import CliRunner

from avs_cli.cli import app

runner = CliRunner()
PAPER = "scenarios/hosoda1998.yaml"


@pytest.fixture(autouse=True)
def _at_repo_root(monkeypatch, request):
    monkeypatch.chdir(request.config.rootpath)




def test_reprocess_without_changes_says_open_loop_and_identical(tiny_logs, tmp_path):
    result = runner.invoke(app, ["reprocess", str(tiny_logs("eq14")), "--out", str(tmp_path / "rp")])
    assert result.exit_code == 0, result.output
    assert "open loop" in result.output and "identical to the recording" in result.output
    assert json.loads((tmp_path / "rp" / "diff.json").read_text())["identical"]


def test_reprocess_of_a_file_that_is_not_a_log_is_one_line_and_exit_2(tmp_path):
    bogus = tmp_path / "x.mcap"
    bogus.write_bytes(b"not a log")
    assert "x.mcap" in one_line_error(runner.invoke(app, ["reprocess", str(bogus)]))


def test_reprocess_with_an_override_the_recording_fixes_is_one_line_and_exit_2(tiny_logs):
    line = one_line_error(runner.invoke(app, ["reprocess", str(tiny_logs("eq14")), "--set", "target.distance_m=3"]))
    assert "fixed by the recording" in line


def test_compare_runs_gain_files_in_parallel_and_a_diverging_run_is_a_result(tmp_path):
    (tmp_path / "paper.yaml").write_text("label: paper\ncontroller.K_a: [0.03, 0.03, 0.8, 1.5]\n")
    (tmp_path / "wild.yaml").write_text("label: wild\ncontroller.K_a: [1.0e9, 1.0e9, 1.0e9, 1.0e9]\n"
                                        "controller.rate_limit: 0.0\ncontroller.null_damping: 0.0\n")
    args = ["compare", PAPER, "--gains", str(tmp_path / "paper.yaml"), str(tmp_path / "wild.yaml"),
            "--jobs", "2", "--out", str(tmp_path / "cmp"), "--quiet"]
    for o in TINY:
        args += ["--set", o]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    doc = json.loads((tmp_path / "cmp" / "compare.json").read_text())
    verdicts = {g["label"]: g["verdict"] for g in doc["gain_sets"]}
    assert verdicts["paper"] in ("tracked", "sluggish") and verdicts["wild"] == "diverged"
    names = {p.name for p in (tmp_path / "cmp").iterdir()}
    assert {"compare.md", "compare.csv", "compare.json", "overlay.png"} <= names
    assert (tmp_path / "cmp" / "00-paper" / "log.mcap").exists()


def test_compare_with_a_bad_grid_is_one_line_and_exit_2():
    line = one_line_error(runner.invoke(app, ["compare", PAPER, "--grid", "controller.K_a[0]=0.01,oops,"]))
    assert "--grid" in line


def test_compare_offline_needs_no_scenario_and_says_open_loop(tiny_logs, tmp_path):
    (tmp_path / "a.yaml").write_text("label: slow\ncontroller.K_a: [0.01, 0.01, 0.8, 1.5]\n")
    (tmp_path / "b.yaml").write_text("label: fast\ncontroller.K_a: [0.1, 0.1, 0.8, 1.5]\n")
    args = ["compare", "--offline", str(tiny_logs("eq14")), "--gains", str(tmp_path / "a.yaml"),
            str(tmp_path / "b.yaml"), "--out", str(tmp_path / "off"), "--quiet"]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    doc = json.loads((tmp_path / "off" / "compare.json").read_text())
    assert [g["label"] for g in doc["gain_sets"]] == ["slow", "fast"]
    assert "open loop" in json.dumps(doc).lower()


def test_compare_without_a_scenario_or_a_log_is_one_line_and_exit_2():
    assert "give a SCENARIO" in one_line_error(runner.invoke(app, ["compare", "--grid", "controller.K_a[0]=0.1,0.2"]))


def test_compare_refuses_a_non_empty_out_folder_and_leaves_it_as_it_was(tmp_path):
    out = tmp_path / "cmp"
    out.mkdir()
    (out / "mine.txt").write_text("a user's file")
    result = runner.invoke(app, ["compare", PAPER, "--grid", "controller.K_x=0.001,0.002", "--out", str(out),
                                 "--quiet", *[a for o in TINY for a in ("--set", o)]])
    assert "exists and is not empty" in one_line_error(result) and "--force" in result.output
    assert [p.name for p in out.iterdir()] == ["mine.txt"]
