"""expect: lines — parsing, names checked against a scenario, values, margins, aggregates."""

import math

import pytest
from hypothesis import given
from hypothesis import strategies as st
from testkit import PAPER

from avs_cli.errors import ScenarioError
from avs_cli.experiment import expect
from avs_cli.experiment.expect import PhaseKeys, evaluate, evaluate_aggregates, metric_value, parse
from avs_cli.experiment.scenario import load_scenario

KEYS = PhaseKeys.of(["rest", "1: translate right 0.25", "2: translate up 0.2", "3: rotate optical 10"])


def _phase(peak_dx=1.0, back=True, ret=0.5, losses=0, own=True):
    return {"peak": {"d_x": peak_dx, "d_y": 0.1, "lambda": 0.001, "phi": 0.01},
            "rms": {"d_x": 0.1, "d_y": 0.1, "lambda": 0.0, "phi": 0.0},
            "final": {"d_x": -0.2, "d_y": 0.0, "lambda": 0.0, "phi": 0.0},
            "peak_point_error_px": 2 * peak_dx, "final_point_error_px": 0.3, "return_time_s": ret,
            "back": back, "commands_clipped": 3, "tracker_losses": losses, "own_feature_moves_most": own}


SUMMARY = {"outcome": "completed", "verdict": "tracked", "commands_clipped": 9, "tracker_lost_any": False,
           "phases": [_phase(0.0), _phase(8.0), _phase(3.0, ret=None), _phase(1.0, back=False, losses=2)]}


def test_phase_keys_are_indices_rest_and_unique_axis_words():
    assert KEYS.by_key == {"0": 0, "rest": 0, "1": 1, "2": 2, "3": 3, "right": 1, "up": 2, "optical": 3}


def test_an_axis_word_used_by_two_motions_is_not_a_key():
    keys = PhaseKeys.of(["rest", "1: translate right 0.1", "2: translate right 0.2"])
    assert "right" not in keys.by_key and keys.by_key["2"] == 2


def test_a_line_parses_into_metric_op_value_and_unit():
    e = parse("phase[right].peak.d_x < 12 px")
    assert (e.metric, e.op, e.value, e.unit, e.aggregate) == ("phase[right].peak.d_x", "<", 12, "px", None)
    assert parse("verdict not in [diverged, lost track]").value == ["diverged", "lost track"]
    assert parse("mean(all.peak_point_error_px) <= 4").aggregate == "mean"


@pytest.mark.parametrize("line, match", [
    ("all.ticks", "expected METRIC OP VALUE"),
    ("median(all.ticks) < 3", "unknown aggregate"),
    ("verdict in tracked", "needs a list"),
    ("all.ticks < fast", "needs a number"),
    ("all.ticks < .inf", "finite"),
])
def test_malformed_lines_are_refused_saying_what_is_wrong(line, match):
    with pytest.raises(ScenarioError, match=match):
        parse(line)


def test_values_come_from_the_summary_by_phase_whole_run_and_last_tick():
    assert metric_value(SUMMARY, "phase[right].peak.d_x", KEYS) == 8.0
    assert metric_value(SUMMARY, "phase[1].points_px", KEYS) == 16.0
    assert metric_value(SUMMARY, "all.peak.d_x", KEYS) == 8.0  # the largest over the phases
    assert metric_value(SUMMARY, "all.tracker_losses", KEYS) == 2  # summed
    assert metric_value(SUMMARY, "all.commands_clipped", KEYS) == 9  # the summary's own total
    assert metric_value(SUMMARY, "all.back", KEYS) is False
    assert metric_value(SUMMARY, "all.return_time_s", KEYS) is None  # one phase never settled
    assert metric_value(SUMMARY, "final.points_px", KEYS) == 0.3
    assert metric_value(SUMMARY, "final.d_x", KEYS) == -0.2
    assert metric_value({"outcome": "diverged at t = 3.00 s"}, "outcome", KEYS) == "diverged"


def test_margins_say_how_far_a_value_is_on_the_passing_side():
    lines = [parse(t) for t in ("phase[right].peak.d_x < 12 px", "phase[up].peak.d_x > 5", "verdict == tracked",
                                "all.return_time_s < 3 s", "all.return_time_s == null")]
    got = evaluate(lines, SUMMARY, KEYS)
    assert [(r["pass"], r["margin"]) for r in got] == [(True, 4.0), (False, -2.0), (True, None), (False, None),
                                                      (True, None)]


def test_a_run_without_a_summary_fails_every_expectation_but_null_checks():
    got = evaluate([parse("all.tracker_losses == 0"), parse("verdict == null")], None, KEYS)
    assert [r["pass"] for r in got] == [False, True]


def test_aggregates_over_seeds_use_every_value_and_a_missing_one_makes_them_unknown():
    summaries = [{**SUMMARY, "phases": [_phase(), _phase(v)]} for v in (1.0, 3.0)]
    got = evaluate_aggregates([parse("mean(phase[1].peak.d_x) < 2.5"), parse("max(phase[1].peak.d_x) < 2.5"),
                               parse("std(phase[1].peak.d_x) == 1.0")], summaries, KEYS)
    assert [(r["pass"], r["value"]) for r in got] == [(True, 2.0), (False, 3.0), (True, 1.0)]
    missing = evaluate_aggregates([parse("max(all.return_time_s) < 10")], [SUMMARY, None], KEYS)
    assert missing[0]["value"] is None and missing[0]["pass"] is False


@given(st.lists(st.floats(-1e6, 1e6), min_size=1, max_size=20))
def test_aggregates_agree_with_their_definitions(values):
    assert expect.aggregate(values, "max") == max(values)
    assert expect.aggregate(values, "min") == min(values)
    mean = expect.aggregate(values, "mean")
    assert min(values) - 1e-6 <= mean <= max(values) + 1e-6
    assert expect.aggregate(values, "std") >= 0.0


def _paper(*lines):
    return load_scenario(PAPER, [f"expect={list(lines)!r}".replace("'", '"')])


def test_the_paper_scenario_declares_its_checks():
    s = load_scenario(PAPER)
    assert "all.back == true" in s.expect and "phase[right].own_feature_moves_most == true" in s.expect


def test_an_unknown_metric_is_refused_listing_the_names_that_exist():
    with pytest.raises(ScenarioError, match=r"unknown metric 'all\.peak_dx'; metrics are: verdict, outcome, "
                                            r"all\.tracker_losses"):
        _paper("all.peak_dx < 3")


def test_a_phase_that_the_scenario_does_not_have_is_refused_listing_its_phases():
    with pytest.raises(ScenarioError, match=r"phase\[left\] is not a phase.*phase\[right\], phase\[up\]"):
        _paper("phase[left].peak.d_x < 3 px")


def test_a_threshold_in_the_wrong_unit_is_refused():
    with pytest.raises(ScenarioError, match=r"phase\[optical\]\.peak\.phi is in deg, the threshold says px"):
        _paper("phase[optical].peak.phi < 1 px")


def test_an_order_comparison_on_a_word_and_an_aggregate_in_a_scenario_are_refused():
    with pytest.raises(ScenarioError, match="compares numbers; verdict is a word"):
        _paper("verdict < 3")
    with pytest.raises(ScenarioError, match="belongs in a sweep file"):
        _paper("max(all.ticks) < 3")


def test_judge_records_keep_non_finite_values_out_of_the_json():
    rec = expect.judge(parse("all.estimate_growth < 100"), math.inf)
    assert rec["value"] is None and rec["pass"] is False
