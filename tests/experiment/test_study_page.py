"""avs study: the reduced plan, the tables (mean ± std, worst seed), and a real page from a
real two-run batch (local worker processes) with its fingerprint footer."""

import json
from pathlib import Path

import numpy as np
import pytest
from testkit import PAPER, TINY, one_line_error
from typer.testing import CliRunner

from avs_cli.cli import app
from avs_cli.experiment.executor import make_executor
from avs_cli.experiment.fingerprint import read_stamp
from avs_cli.experiment.study import REDUCED_TIME_SCALE, _cell, make_study_page, reduce_plan
from avs_cli.experiment.sweep import plan

ROOT = Path(__file__).resolve().parents[2]


def test_cells_are_mean_std_and_the_worst_seed():
    assert _cell([1.0, 3.0], "max") == "2 ± 1 (3)"
    assert _cell([1.0, 3.0], "min") == "2 ± 1 (1)"
    assert _cell([2.5], "max") == "2.5"
    assert _cell([None, None], "max") == "–"
    assert _cell([1.0, None], "max") == "1 [1 none]"


def test_round_off_prints_as_the_zero_it_is():
    tens = [6.3] * 10
    assert float(np.std(tens)) > 0.0  # the round-off the cell must not print
    assert _cell(tens, "max") == "6.3 ± 0 (6.3)"
    assert _cell([1.68e-16, 1.68e-16], "max") == "0 ± 0 (0)"
    assert _cell([3.2e-5, 3.4e-5], "max") == "3.3e-05 ± 1e-06 (3.4e-05)"  # small, but not round-off


def test_the_reduced_plan_keeps_one_seed_at_low_resolution_on_a_faster_path():
    full = plan([ROOT / "scenarios/study/seventh.yaml"])
    small = reduce_plan(full, lambda t: "seventh")
    assert len(full.runs) == 30 and len(small.runs) == 3
    for a, b in zip([r for r in full.runs if r.seed == 0], small.runs, strict=True):
        assert b.scenario["duration_s"] == pytest.approx(a.scenario["duration_s"] * REDUCED_TIME_SCALE)
        assert b.scenario["camera"]["width_px"] == 160
        m_a, m_b = a.scenario["target"]["motions"][0], b.scenario["target"]["motions"][0]
        assert m_b["start_s"] == pytest.approx(m_a["start_s"] * REDUCED_TIME_SCALE)
        assert a.scenario["camera"]["width_px"] == 512  # the input is not changed


def _tiny_sweep(folder: Path) -> None:
    sets = {o.split("=", 1)[0]: json.loads(json.dumps(__import__("yaml").safe_load(o.split("=", 1)[1])))
            for o in TINY}
    text = {"sweep": "study-central", "base": str(PAPER), "set": sets,
            "variants": [{"label": "eq14", "set": {}}, {"label": "oracle", "set": {"controller.law": "oracle_ibvs",
                                                                                    "controller.K_x": 0.2}}],
            "expect": ["outcome == completed"]}
    (folder / "central.yaml").write_text(json.dumps(text))


def test_a_study_page_from_a_real_batch(tmp_path):
    sweeps = tmp_path / "sweeps"
    sweeps.mkdir()
    _tiny_sweep(sweeps)
    out = tmp_path / "study"
    with make_executor("local", 2, None) as engine:
        page = make_study_page(sweeps, out, engine, only=["central"], root=Path("/"))
    text = page.read_text()
    assert "| eq14 | 1 (1) |" in text and "| oracle | 1 (1) |" in text
    assert "REDUCED" not in text
    assert (out / "central.png").is_file()
    stamp = read_stamp(text)
    assert stamp is not None and any(i.endswith("central.yaml") for i in stamp.inputs)
    # rebuilt from the runs, the page is the same
    again = make_study_page(sweeps, out, None, only=["central"], reuse=True, root=Path("/")).read_text()
    assert again == text


def test_avs_study_refuses_an_unknown_section_and_a_missing_sweep_in_one_line(tmp_path):
    result = CliRunner().invoke(app, ["study", "--only", "nonsense", "--out", str(tmp_path / "o")])
    assert "nonsense" in one_line_error(result)
    result = CliRunner().invoke(app, ["study", "--sweeps", str(tmp_path), "--only", "central", "--reuse",
                                      "--out", str(tmp_path / "o")])
    assert "central.yaml" in one_line_error(result)


def test_avs_study_check_needs_a_committed_page_and_the_whole_study(tmp_path):
    result = CliRunner().invoke(app, ["study", "--check", "--out", str(tmp_path / "none")])
    assert "there is no" in one_line_error(result) and "README.md to compare with" in one_line_error(result)
    for extra in (["--reuse"], ["--only", "central"]):
        result = CliRunner().invoke(app, ["study", "--check", *extra, "--out", str(tmp_path / "o")])
        assert "--check runs the whole study afresh" in one_line_error(result)


def test_avs_study_does_not_replace_a_runs_folder_it_did_not_write(tmp_path):
    sweeps = tmp_path / "sweeps"
    sweeps.mkdir()
    _tiny_sweep(sweeps)
    mine = tmp_path / "study" / "runs" / "central"
    mine.mkdir(parents=True)
    (mine / "notes.txt").write_text("my notes")
    result = CliRunner().invoke(app, ["study", "--sweeps", str(sweeps), "--only", "central", "--jobs", "1",
                                      "--out", str(tmp_path / "study")])
    assert "is not an avs batch folder; not replacing it" in one_line_error(result)
    assert (mine / "notes.txt").read_text() == "my notes"
    assert (sweeps / "central.yaml").is_file()  # and the input is untouched


def test_the_adaptation_figure_plots_j_hat_against_j_at_each_phase_end(tmp_path):
    from avs_cli.experiment.study import adaptation_figure

    def summary(scale):
        return {"phases": [{"name": n, "end_s": t, "J_a_rel_error": 0.8 / scale, "lambda_row_ratio": 460.0 / scale,
                            "gain_eig_end": [0.001 * scale, 1.0]} for n, t in (("rest", 84.0), ("1", 27.0))]}

    groups = [("fixed W", [{}, {}], [summary(1.0), summary(1.1)]), ("rls", [{}], [summary(50.0)])]
    assert adaptation_figure(groups, tmp_path / "a.png")
    assert (tmp_path / "a.png").stat().st_size > 20_000
    assert not adaptation_figure([("none", [{}], [None])], tmp_path / "b.png")


def test_reuse_without_runs_and_a_partial_page_over_the_published_one_are_refused(tmp_path, monkeypatch):
    sweeps = tmp_path / "sweeps"
    sweeps.mkdir()
    _tiny_sweep(sweeps)
    result = CliRunner().invoke(app, ["study", "--sweeps", str(sweeps), "--only", "central", "--reuse",
                                      "--out", str(tmp_path / "o")])
    assert "holds no runs of section central" in one_line_error(result)
    result = CliRunner().invoke(app, ["claims", "--reuse", "--out", str(tmp_path / "c")])
    assert "holds no runs to rebuild the page from" in one_line_error(result)
    monkeypatch.chdir(tmp_path)
    page = tmp_path / "results" / "study" / "README.md"
    page.parent.mkdir(parents=True)
    page.write_text("the whole study")
    for extra in (["--only", "central"], ["--reduced"]):
        result = CliRunner().invoke(app, ["study", "--sweeps", str(sweeps), "--reuse", *extra])
        assert "is the whole study's: give --out DIR" in one_line_error(result)
    assert page.read_text() == "the whole study"
