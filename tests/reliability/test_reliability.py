"""The reliability corpus: every hostile case obeys the CLI's rule (see corpus.py).

The default suite runs seed 0 at scale 1 (a few hundred cases, most in-process); the marked
slow test runs a bigger sweep of the same generator (``pytest -m slow``), as does
``benchmarks/reliability_sweep.py``, which prints the counts per category.
"""

from __future__ import annotations

import json
import math
from collections import Counter

import pytest
from corpus import CATEGORIES, generate, make_logs, run_case

CASES = generate(seed=0, scale=1)


@pytest.fixture(scope="session")
def corpus_logs(tmp_path_factory):
    """One short low-resolution run per log format, made once per session."""
    return make_logs(tmp_path_factory.mktemp("corpus-logs"))


def test_the_corpus_covers_every_category_with_a_few_hundred_cases():
    counts = Counter(c.category for c in CASES)
    assert set(counts) == set(CATEGORIES)
    assert len(CASES) >= 200
    assert sum(c.subprocess for c in CASES) >= 3


def test_the_corpus_is_the_same_for_the_same_seed():
    assert [c.id for c in generate(seed=0)] == [c.id for c in CASES]
    assert [c.id for c in generate(seed=1)] != [c.id for c in CASES]


@pytest.mark.parametrize("case", CASES, ids=[c.id for c in CASES])
def test_a_hostile_case_obeys_the_rule(case, tmp_path, request):
    logs = request.getfixturevalue("corpus_logs") if case.needs_logs else {}
    outcome = run_case(case, tmp_path / "case", logs)
    assert not outcome.problems, f"{case.id}: {outcome.problems}\n{outcome.stderr}"


@pytest.mark.slow
def test_a_bigger_sweep_of_the_corpus_obeys_the_rule(tmp_path, corpus_logs):
    failed = []
    cases = generate(seed=1, scale=4)
    for i, case in enumerate(cases):
        outcome = run_case(case, tmp_path / f"case{i:05d}", corpus_logs)
        if outcome.problems:
            failed.append(f"{case.id}: {outcome.problems}")
    assert not failed, f"{len(failed)} of {len(cases)} cases broke the rule:\n" + "\n".join(failed[:20])


# ---- summary.json stays strict JSON ----------------------------------------------------


def test_a_summary_with_non_finite_values_is_strict_json_with_them_flagged():
    from avs_cli.experiment.metrics import summary_json

    text = summary_json({"final_J_a_error": math.nan, "phases": [{"peak": {"d_x": math.inf}}], "ticks": 3})
    doc = json.loads(text, parse_constant=lambda name: pytest.fail(f"{name} in summary.json"))
    assert doc["final_J_a_error"] is None and doc["phases"][0]["peak"]["d_x"] is None
    assert doc["non_finite"] == ["final_J_a_error", "phases[0].peak.d_x"]
    assert doc["ticks"] == 3


def test_the_growth_of_an_estimate_that_stopped_being_finite_is_not_finite():
    from types import SimpleNamespace

    import numpy as np

    from avs_cli.experiment.metrics import DIVERGENCE_GROWTH, estimate_growth

    ones = np.ones(3)
    assert estimate_growth(SimpleNamespace(J_a_norm=np.array([1.0, np.nan, 2.0]), J_x_norm=ones)) != 1.0
    assert math.isnan(estimate_growth(SimpleNamespace(J_a_norm=np.array([1.0, np.nan, 2.0]), J_x_norm=ones)))
    assert estimate_growth(SimpleNamespace(J_a_norm=np.array([1.0, np.inf]), J_x_norm=ones[:2])) == math.inf
    assert estimate_growth(SimpleNamespace(J_a_norm=np.array([2.0, 4.0]), J_x_norm=ones[:2])) == 2.0 < DIVERGENCE_GROWTH
