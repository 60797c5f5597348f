"""Sweep files: expansion into runs, stable ids, validation of everything before any run."""

import textwrap
from pathlib import Path

import pytest
from testkit import PAPER, ROOT

from avs_cli.errors import ScenarioError
from avs_cli.experiment.sweep import load_sweep, plan


def _write(folder: Path, name: str, text: str) -> Path:
    path = folder / name
    path.write_text(textwrap.dedent(text))
    return path


def _sweep(tmp_path: Path, body: str) -> Path:
    return _write(tmp_path, "s.yaml", f"sweep: s\nbase: {PAPER}\n" + textwrap.dedent(body))


def test_runs_are_the_product_of_variants_grid_zip_and_seeds_in_order(tmp_path):
    path = _sweep(tmp_path, """\
        variants:
          - {label: a, set: {controller.law: eq14}}
          - {label: b, set: {controller.law: eq13}}
        grid:
          controller.rate_limit: [0.2, 0.3]
        zip:
          controller.null_damping: [4, 6]
          tolerances.d_px: [2, 3]
        seeds: 2
        """)
    target = load_sweep(path)
    assert len(target.runs) == 2 * 2 * 2 * 2
    first, last = target.runs[0], target.runs[-1]
    assert first.run_id == "0000-hosoda1998-a_rate_limit=0.2_null_damping=4_d_px=2-s0"
    assert first.overrides == ("controller.law=\"eq14\"", "controller.rate_limit=0.2", "controller.null_damping=4",
                               "tolerances.d_px=2", "seed=0")
    assert last.scenario["controller"]["law"] == "eq13" and last.scenario["seed"] == 1
    assert last.scenario["controller"]["null_damping"] == 6 and last.scenario["tolerances"]["d_px"] == 3
    assert len({r.group for r in target.runs}) == 8  # a parameter set = a run without its seed
    assert target.swept == ("controller.rate_limit", "controller.null_damping", "tolerances.d_px")


def test_run_ids_and_spec_hashes_are_stable_while_the_file_is(tmp_path):
    path = _sweep(tmp_path, "grid:\n  controller.rate_limit: [0.2, 0.3]\n")
    a, b = load_sweep(path), load_sweep(path)
    assert [(r.run_id, r.spec_hash) for r in a.runs] == [(r.run_id, r.spec_hash) for r in b.runs]
    assert a.runs[0].spec_hash != a.runs[1].spec_hash


def test_a_sweeps_expectations_join_the_scenarios_own(tmp_path):
    path = _sweep(tmp_path, "expect:\n  - all.tracker_losses == 0\n  - max(all.peak_point_error_px) < 20 px\n")
    target = load_sweep(path)
    texts = [e.text for e in target.runs[0].expectations]
    assert "all.back == true" in texts and "all.tracker_losses == 0" in texts  # the scenario's, then the sweep's
    assert {g: [e.text for e in aggs] for g, aggs in target.aggregates.items()} == {
        target.runs[0].group: ["max(all.peak_point_error_px) < 20 px"]}


def test_a_variants_own_expectations_apply_to_its_parameter_sets_only(tmp_path):
    path = _sweep(tmp_path, """        variants:
          - {label: a, set: {controller.law: eq14},
             expect: ["mean(all.peak_point_error_px) < 9 px", "all.back == true"]}
          - {label: b, set: {controller.law: eq13}}
        grid:
          controller.rate_limit: [0.2, 0.3]
        seeds: 2
        expect:
          - max(all.peak_point_error_px) < 20 px
        """)
    target = load_sweep(path)
    aggs = {g: [e.text for e in a] for g, a in target.aggregates.items()}
    assert len(aggs) == 4
    for run in target.runs:
        texts = [e.text for e in run.expectations]
        if run.label.startswith("a "):
            assert aggs[run.group] == ["max(all.peak_point_error_px) < 20 px", "mean(all.peak_point_error_px) < 9 px"]
            assert texts.count("all.back == true") == 2  # the scenario's and the variant's
        else:
            assert aggs[run.group] == ["max(all.peak_point_error_px) < 20 px"]
            assert texts.count("all.back == true") == 1


@pytest.mark.parametrize("variant, match", [
    ('{label: a, expect: "mean(all.nope) < 1"}', "a list of expectation lines"),
    ('{label: a, expect: ["mean(all.nope) < 1"]}', "nope"),
    ('{label: a, sets: {}}', "each variant is"),
])
def test_a_bad_variant_expectation_is_refused_before_any_run(tmp_path, variant, match):
    with pytest.raises(ScenarioError, match=match):
        load_sweep(_sweep(tmp_path, f"variants:\n  - {variant}\n"))


@pytest.mark.parametrize("body, match", [
    ("grid:\n  controller.rate_limit: [0.2, -1]\n", r"rate_limit"),
    ("grid:\n  controller.nope: [1]\n", r"nope"),
    ("zip:\n  controller.rate_limit: [0.2, 0.3]\n  controller.null_damping: [1]\n", "same length"),
    ("expect:\n  - all.peak_dx < 3\n", "unknown metric 'all.peak_dx'"),
    ("seeds: 0\n", "a count from 1"),
    ("variants:\n  - {label: a}\n  - {label: a}\n", "labels must be unique"),
    ("grids: {}\n", r"unknown key\(s\) \['grids'\]"),
])
def test_bad_sweeps_are_refused_before_any_run_with_one_line(tmp_path, body, match):
    with pytest.raises(ScenarioError, match=match) as info:
        plan([_sweep(tmp_path, body)])
    assert "\n" not in str(info.value)


def test_a_missing_base_or_target_is_one_line(tmp_path):
    with pytest.raises(ScenarioError, match="no such scenario file"):
        plan([_write(tmp_path, "s.yaml", "sweep: s\nbase: missing.yaml\n")])
    with pytest.raises(ScenarioError, match="no such file or folder"):
        plan([tmp_path / "nothing-here"])


def test_a_folder_means_its_scenarios_and_sweeps_and_skips_other_yaml(tmp_path):
    (tmp_path / "sub").mkdir()
    _write(tmp_path, "gains.yaml", "label: x\ncontroller.K_x: 0.1\n")
    (tmp_path / "one.yaml").write_text(PAPER.read_text())
    _write(tmp_path / "sub", "s.yaml", f"sweep: s\nbase: {PAPER}\nseeds: [3, 4]\n")
    p = plan([tmp_path])
    assert [(t.kind, len(t.runs)) for t in p.targets] == [("scenario", 1), ("sweep", 2)]
    assert p.skipped == (str(tmp_path / "gains.yaml"),)
    assert [r.run_id for r in p.runs] == ["0000-one", "0001-hosoda1998-s3", "0002-hosoda1998-s4"]


def test_the_projects_scenarios_folder_plans_without_error():
    p = plan([ROOT / "scenarios"])
    names = {t.name for t in p.targets}
    assert {"claims", "hosoda1998", "hosoda1998_verbatim"} <= names
    claims = next(t for t in p.targets if t.name == "claims")
    assert len(claims.runs) == 12


def test_exclude_leaves_out_a_folder_or_a_glob_and_refuses_a_pattern_that_names_nothing(tmp_path):
    (tmp_path / "study").mkdir()
    (tmp_path / "one.yaml").write_text(PAPER.read_text())
    (tmp_path / "two.yaml").write_text(PAPER.read_text())
    _write(tmp_path / "study", "s.yaml", f"sweep: s\nbase: {PAPER}\nseeds: [3, 4]\n")
    everything = plan([tmp_path])
    assert len(everything.runs) == 4
    for folder in (f"{tmp_path}/study", f"{tmp_path}/study/"):
        assert [t.name for t in plan([tmp_path], [folder]).targets] == ["one", "two"]
    assert [t.name for t in plan([tmp_path], [f"{tmp_path}/t*.yaml"]).targets] == ["one", "s"]
    # run ids count only the runs that are planned
    assert [r.run_id for r in plan([tmp_path], [f"{tmp_path}/one.yaml"]).runs] == \
        ["0000-hosoda1998-s3", "0001-hosoda1998-s4", "0002-two"]
    with pytest.raises(ScenarioError, match="--exclude .*studdy.*matches none of the 3 files"):
        plan([tmp_path], [f"{tmp_path}/studdy"])
    with pytest.raises(ScenarioError, match="once 3 excluded"):
        plan([tmp_path], [f"{tmp_path}/*"])
