"""The study's findings are read from its runs by stated rules (known answers on made-up runs)."""

import pytest

from avs_cli.experiment.claims import overall_verdict
from avs_cli.experiment.study_findings import (
    SAME,
    Stat,
    claim_cases,
    claim_summary,
    find,
    findings_json,
    findings_section,
    reading,
    stat,
)


def group(label, peaks, completed=True, **extra):
    rows = [{"outcome": "completed" if completed else "diverged at t = 1 s"} for _ in peaks]
    sums = [{"peak_point_error_px": p, **extra} for p in peaks]
    return (label, rows, sums)


def test_a_stat_is_mean_population_std_and_the_worst_seed():
    s = stat(group("a", [1.0, 3.0, None, float("nan")]), "all.peak_point_error_px")
    assert (s.mean, s.std, s.worst, s.n, s.runs, s.completed) == (2.0, 1.0, 3.0, 2, 4, 4)
    assert stat(group("a", [None]), "all.peak_point_error_px") is None
    assert stat(group("a", [6.3] * 10), "all.peak_point_error_px").std == 0.0  # round-off is 0


@pytest.mark.parametrize(("a", "b", "expected"), [
    ((1.0, 0.1), (2.0, 0.1), "lower"),
    ((2.0, 0.1), (1.0, 0.1), "higher"),
    ((1.0, 0.6), (2.0, 0.5), "same"),  # 1.6 > 1.5: the spreads overlap
])
def test_two_sets_differ_only_beyond_the_sum_of_their_spreads(a, b, expected):
    assert reading(Stat(a[0], a[1], 0, 10, 10, 10), Stat(b[0], b[1], 0, 10, 10, 10)) == expected


def test_labels_are_found_with_their_grid_suffixes_exactly():
    groups = [group("eq14 scheduled equal-init", [1.0]), group("eq14 scheduled", [2.0]),
              group("eq5 K_x=0.03 rate_limit=0.25 null_damping=5.0", [3.0])]
    assert find(groups, "eq14 scheduled")[0] == "eq14 scheduled"
    assert find(groups, "eq5 K_x=0.03", "rate_limit=0.25", "null_damping=5.0") is groups[2]
    assert find(groups, "eq5 K_x=0.03") is None


def test_the_claims_cases_say_better_worse_or_no_difference_and_a_diverged_run_is_worse():
    sections = {
        "central": [group("eq5 K_x=0.03", [10.0, 10.2]), group("eq14 scheduled", [6.0, 6.2])],
        "baselines": [group("eq5 K_x=0.03 rate_limit=0.25 null_damping=5.0", [10.0, 11.0]),
                      group("eq14 paper gains rate_limit=0.25 null_damping=5.0", [10.2, 10.8]),
                      group("eq5 K_x=0.03 rate_limit=0.0 null_damping=0.0", [10.0, 10.0]),
                      group("eq14 paper gains rate_limit=0.0 null_damping=0.0", [5.0, 5.0], completed=False)],
    }
    cases = claim_cases(sections)
    assert [c.section for c in cases] == ["central", "baselines", "baselines"]
    assert cases[0].outcome == "eq14 tracks better"
    assert cases[1].outcome == SAME
    assert cases[2].outcome.startswith("eq14 tracks worse (2 of its runs did not complete)")
    assert claim_summary(cases) == ("eq. (14) tracks better in 1 of the 3 cases the study compares "
                                    "(Tilts (the central case), the paper's scheduled gains), not in the others")
    data = findings_json(sections)
    assert len(data["claim_cases"]) == 3 and "6.1 ± 0.1 px (worst 6.2)" in data["claim_cases"][0]["sentence"]
    assert data["claim_summary"] in findings_section(data)


def test_the_claims_page_verdict_joins_the_sweeps_with_the_studys_cases():
    better = {"claim_cases": [{"outcome": "eq14 tracks better"}] * 2}
    mixed = {"claim_cases": [{"outcome": "eq14 tracks better"}, {"outcome": SAME}]}
    none = {"claim_cases": [{"outcome": "eq14 tracks worse"}]}
    assert overall_verdict("supported", None) == "supported"
    assert overall_verdict("supported", better) == "supported"
    assert overall_verdict("supported", mixed) == "partly supported"
    assert overall_verdict("not supported", none) == "not supported"
    assert overall_verdict("not supported", mixed) == "partly supported"
    assert overall_verdict("partly supported", better) == "partly supported"


@pytest.mark.parametrize(("text", "says"), [
    ("{not json", "not valid JSON"),
    ('{"claim_summary": "x", "claim_cases": [{"outcome": 1}]}', "not the study's findings"),
    ("[]", "not the study's findings"),
])
def test_avs_claims_refuses_a_damaged_findings_file_in_one_line(tmp_path, monkeypatch, text, says):
    from testkit import one_line_error
    from typer.testing import CliRunner

    from avs_cli.cli import app

    monkeypatch.chdir(tmp_path)
    findings = tmp_path / "results" / "study" / "findings.json"
    findings.parent.mkdir(parents=True)
    findings.write_text(text)
    result = CliRunner().invoke(app, ["claims", "--reuse"])
    assert result.exit_code == 2
    line = one_line_error(result)
    assert says in line and "regenerate it with `avs study`" in line
    assert findings.read_text() == text  # the input is untouched
    assert not (tmp_path / "results" / "claims").exists()
