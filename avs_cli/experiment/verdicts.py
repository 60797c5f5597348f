"""The closed-loop verdict of one run: tracked / sluggish / oscillating / lost track / diverged.

The rules are written once, in the docstring of :mod:`avs_cli.experiment.compare` (``avs
compare`` prints them into every ``compare.md``); this module implements them, so that the
executor's workers (which hold the run's trace) and ``avs compare`` judge a run the same way.
The verdict needs the per-tick trace, which stays in the worker: only the verdict and the
summary cross the process boundary.
"""

from __future__ import annotations

import numpy as np

from avs_cli.experiment import expect
from avs_cli.experiment.metrics import FEATURES, _tolerances, phases
from avs_cli.experiment.scenario import Scenario
from avs_cli.experiment.trace import Trace

VERDICTS = ("tracked", "sluggish", "oscillating", "lost track", "diverged")
#: the verdict of a run that raised, timed out or whose worker died
FAILED_VERDICT = "diverged"
#: sign reversals of a feature's error beyond its tolerance, within one phase, that mean oscillating
OSCILLATION_REVERSALS = 3


def reversals(error: np.ndarray, tolerance: float) -> int:
    """Sign alternations of the excursions of ``error`` (K,) beyond ±tolerance."""
    signs = np.sign(error[np.abs(error) > tolerance])
    if signs.size < 2:
        return 0
    return int(np.count_nonzero(np.diff(signs)))


def oscillation(trace: Trace, scenario: Scenario) -> int:
    """The most sign reversals beyond tolerance of any feature in any phase."""
    tol = _tolerances(scenario)
    worst = 0
    for ph in phases(scenario):
        sel = (trace.t_s >= ph.start_s) & (trace.t_s < ph.end_s)
        for i in range(len(FEATURES)):
            worst = max(worst, reversals(trace.affine_error[sel, i], float(tol[i])))
    return worst


def verdict(summary: dict | None, trace: Trace | None, scenario: Scenario, error: str | None) -> str:
    """The closed-loop verdict of one run, by the rules in ``avs_cli.experiment.compare``'s docstring."""
    if error is not None or summary is None or trace is None or not len(trace.t_s):
        return FAILED_VERDICT
    if not summary.get("outcome", "").startswith("completed") or summary.get("estimate_diverging") or (
            (summary.get("safe_stop") or {}).get("stopped")):
        return "diverged"
    if summary.get("tracker_lost_any"):
        return "lost track"
    if oscillation(trace, scenario) >= OSCILLATION_REVERSALS:
        return "oscillating"
    if not all(p["back"] for p in summary.get("phases", [])):
        return "sluggish"
    return "tracked"


def judged(summary: dict, trace: Trace | None, scenario: Scenario, error: str | None = None) -> dict:
    """The summary with its verdict, the oscillation count, and the scenario's ``expect:``
    lines judged (``expectations``; ``expectations_pass`` is null when there are none)."""
    out = dict(summary)
    out["verdict"] = verdict(summary, trace, scenario, error)
    out["oscillation_reversals"] = oscillation(trace, scenario) if trace is not None and len(trace.t_s) else None
    lines, keys = expect.for_scenario(scenario)
    out["expectations"] = expect.evaluate(lines, out, keys)
    out["expectations_pass"] = expect.all_pass(out["expectations"])
    return out
