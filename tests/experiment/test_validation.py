"""Scenario validation in the scenario's own words: every number finite and bounded, unknown
keys first, duplicate keys refused, ``--set`` blamed for what it set, no pydantic type names."""

from __future__ import annotations

import os
import re

import pytest
from testkit import PAPER, ROOT, TINY, one_line_error
from typer.testing import CliRunner

from avs_cli.cli import app
from avs_cli.errors import ScenarioError
from avs_cli.experiment import limits
from avs_cli.experiment.scenario import load_scenario

runner = CliRunner()


def _paper_with(tmp_path, old: str, new: str):
    text = PAPER.read_text()
    assert old in text
    path = tmp_path / "s.yaml"
    path.write_text(text.replace(old, new, 1))
    return path


def test_a_typo_in_a_top_level_key_is_reported_as_that_unknown_key_with_a_suggestion(tmp_path):
    path = _paper_with(tmp_path, "duration_s:", "duraton_s:")
    with pytest.raises(ScenarioError) as error:
        load_scenario(path)
    assert str(error.value) == f"{path}: duraton_s: unknown key (did you mean duration_s?)"


@pytest.mark.parametrize("value", [".nan", ".inf", "-.inf"])
@pytest.mark.parametrize("key", ["duration_s", "controller.J_a0[0][0]", "controller.K_a[2]", "controller.K_x",
                                 "target.motions[0].amount", "camera.noise_std", "target.distance_m",
                                 "arm.start_deg.S2", "estimator.rho_a"])
def test_a_non_finite_number_anywhere_is_refused_naming_the_field(key, value):
    with pytest.raises(ScenarioError, match=rf"^--set {re.escape(key)}: must be a finite number"):
        load_scenario(PAPER, [f"{key}={value}"])


def test_a_non_finite_number_in_the_file_is_blamed_on_the_file_and_the_field(tmp_path):
    path = _paper_with(tmp_path, "K_a: [0.03, 0.03, 0.8, 1.5]", "K_a: [0.03, .nan, 0.8, 1.5]")
    with pytest.raises(ScenarioError, match=rf"^{re.escape(str(path))}: controller\.K_a\[1\]: must be a finite number"):
        load_scenario(path)


@pytest.mark.parametrize("override, words", [
    ("duration_s=3601.0", "duration_s: must be <= 3600"),
    ("period_s=0.0001", "period_s: must be >= 0.001"),
    ("seed=-1", "seed: must be >= 0"),
    ("seed=4294967296", "seed: must be <= 4294967295"),
    ("tracker.search_px=1000", "tracker.search_px: must be <= 100"),
    ("target.distance_m=100.0", "target.distance_m: must be <= 8"),
    ("target.motions[0].amount=1.0e12", "target.motions[0].amount: a translate of 1e+12 m; the limit is 5 m"),
    ("target.motions[2].amount=720.0", "target.motions[2].amount: a rotate of 720 deg; the limit is 180 deg"),
    ("controller.J_a0[1][1]=1.0e12", "controller.J_a0[1][1]: must be <= 1000000000"),
    (f"name={'n' * 101}", "name: must be at most 100 characters, got 101"),
])
def test_a_number_beyond_its_documented_bound_is_refused(override, words):
    with pytest.raises(ScenarioError, match=re.escape(words)):
        load_scenario(PAPER, [override])


def test_a_run_that_would_not_fit_in_time_says_the_tick_estimate_and_the_limit():
    with pytest.raises(ScenarioError, match=r"duration_s / period_s = 3e\+06 ticks; the limit is 1e\+06"):
        load_scenario(PAPER, ["duration_s=3000.0", "period_s=0.001", "expect=[]", "target.motions=[]"])


def test_a_run_that_would_not_fit_on_disk_says_the_estimated_log_size():
    with pytest.raises(ScenarioError, match=r"the log would take about 1\.7 TiB on disk .*the limit is 32\.0 GiB"):
        load_scenario(PAPER, ["duration_s=3600.0", "camera.width_px=4096", "camera.height_px=4096"])


def test_a_search_window_larger_than_the_image_is_refused():
    with pytest.raises(ScenarioError, match=r"tracker\.search_px: template_px \+ 2 x search_px = 221 px does not fit"):
        load_scenario(PAPER, [*TINY, "tracker.search_px=100", "tracker.template_px=21"])


def test_a_ragged_gain_matrix_says_which_field():
    with pytest.raises(ScenarioError, match=r"controller\.K_a: must be 4x4, got 4 rows of lengths \[3, 4\] \(ragged\)"):
        load_scenario(PAPER, ["controller.K_a=[[1,0,0,0],[0,1,0],[0,0,1,0],[0,0,0,1]]"])


@pytest.mark.parametrize("override, words", [
    ("controller.K_a=abc", "must be a number, a list of 4 numbers or a 4x4 matrix"),
    ("target.motions[0].axis=diagonal", "must be one of right, left, up, down, away, toward, optical, or a vector"),
    ("target.motions[0].kind=spin", "must be one of translate, rotate, got 'spin'"),
    ("tracker.subpixel=maybe", "must be true or false"),
    ("camera.width_px=wide", "must be a whole number"),
])
def test_type_errors_are_sentences_without_pydantic_type_names(override, words):
    with pytest.raises(ScenarioError) as error:
        load_scenario(PAPER, [override])
    message = str(error.value)
    assert words in message
    assert not re.search(r"list\[|literal\[|constrained-|tuple\[|Input should", message), message


def test_a_duplicate_key_is_refused_with_its_line(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(PAPER.read_text() + "seed: 7\n")
    with pytest.raises(ScenarioError, match=r"duplicate key 'seed' at line \d+ \(first at line \d+\)"):
        load_scenario(path)


def test_nesting_deeper_than_the_limit_is_refused_before_the_parser_recurses(tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(PAPER.read_text() + "extra: " + "[" * 100_000 + "]" * 100_000 + "\n")
    with pytest.raises(ScenarioError, match=rf"nested deeper than {limits.MAX_NESTING_DEPTH} levels"):
        load_scenario(path)


def test_an_alias_bomb_is_refused_by_its_size(tmp_path):
    bomb = "a: &a [1,1,1,1,1,1,1,1,1,1]\n" + "".join(
        f"{c}: &{c} [{', '.join(['*' + p] * 10)}]\n" for p, c in zip("abcdefg", "bcdefgh", strict=True))
    path = tmp_path / "s.yaml"
    path.write_text(bomb)
    with pytest.raises(ScenarioError, match=r"more than 100000 values"):
        load_scenario(path)


def test_a_set_error_is_blamed_on_the_set_not_on_the_scenario_file():
    line = one_line_error(runner.invoke(app, ["run", str(PAPER), "--set", "duration_s=.nan"]))
    assert line.startswith("avs: error: --set duration_s: must be a finite number")
    assert str(PAPER) not in line


def test_a_missing_gain_file_says_gain_file():
    line = one_line_error(runner.invoke(app, ["compare", str(PAPER), "--gains", "missing.yaml"]))
    assert line == "avs: error: missing.yaml: no such gain file"


@pytest.mark.parametrize("argv", [["run"], ["run", "x.yaml", "--bogus"], ["inspect"], ["compare", "--jobs", "0", "x"],
                                  ["no-such-command"]])
def test_a_usage_error_is_one_line_and_exit_2(argv):
    line = one_line_error(runner.invoke(app, argv))
    assert line.startswith("avs: error: ") and "Usage:" not in line and "Try '" not in line


@pytest.mark.parametrize("argv", [["run", "{p}"], ["inspect", "{p}"], ["reprocess", "{p}"],
                                  ["recover", "{p}", "--out", "{d}/o.mcap"], ["replay", "{p}", "--plots", "{d}/p"]])
def test_a_fifo_given_as_an_input_is_refused_before_it_is_opened(tmp_path, argv):
    fifo = tmp_path / ("s.yaml" if argv[0] == "run" else "x.mcap")
    os.mkfifo(fifo)
    args = [a.replace("{p}", str(fifo)).replace("{d}", str(tmp_path)) for a in argv]
    line = one_line_error(runner.invoke(app, args))
    assert "must be a regular file" in line and "FIFO" in line


def test_every_limit_is_listed_in_the_readme():
    readme = (ROOT / "README.md").read_text()
    names = [n for n in dir(limits) if n.isupper() and n != "LOG_BYTES_PER_TICK_EXTRA"]
    missing = [n for n in names if n not in readme]
    assert not missing, f"README's scenario reference does not list {missing}"


def test_a_bad_reprocess_set_is_blamed_on_that_set(tiny_logs, tmp_path):
    line = one_line_error(runner.invoke(app, ["reprocess", str(tiny_logs("eq14")), "--set", "controller.K_a[0]=.nan",
                                              "--no-log", "--quiet", "--out", str(tmp_path / "rp")]))
    assert line.startswith("avs: error: --set controller.K_a[0]: must be a finite number")
