"""The study's findings, read from its runs by stated rules: the sentences at the top of
``results/study/README.md`` and its ``findings.json``, which the claims page quotes.

Every finding compares parameter sets of one section (a sweep under ``scenarios/study/``) on
one metric of their run summaries, over the set's seeds (:class:`Stat`: mean, population
std, the worst seed). Two sets *differ* on a metric when their means are further apart than
the sum of their standard deviations (:func:`reading`); otherwise the finding says they do not
differ beyond the seeds' spread. Nothing here is typed in: a changed run changes the sentence.

The claim's cases (:func:`claim_cases`) are every place the study runs the paper's two laws
side by side: eq. (5), points only, against eq. (14), affine first and points in the null
space. In each, eq. (14) *tracks better* when its peak point error is lower by the rule above
and all of its runs completed (the claim is better tracking "without losing the stability").
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

Group = tuple[str, list[dict], list[dict | None]]  # (label, index rows, run summaries)

PEAK = "all.peak_point_error_px"
RESIDUAL = "all.point_residual_ratio"
NULL_SHARE = "study.null_share_median"
LAMBDA_ROW = "end.lambda_row_ratio"
#: the reading of two sets whose means are within their spreads
SAME = "no difference beyond the seeds' spread"


@dataclass(frozen=True)
class Stat:
    """One metric over one parameter set's runs: mean and population std of the finite
    values, the worst run (``worst``: the largest, or the smallest for ``min`` metrics), how
    many values there were (``n``) and how many runs, and how many of them completed."""

    mean: float
    std: float
    worst: float
    n: int
    runs: int
    completed: int

    def text(self, unit: str = "") -> str:
        if self.n == 1:
            return f"{number(self.mean)}{unit}"
        return f"{number(self.mean)} ± {number(self.std)}{unit} (worst {number(self.worst)})"


#: round-off: a printed |value| below it is 0, and so is a spread below it times the values' scale
DUST = 1e-12


def number(v: float, digits: int = 3) -> str:
    """``v`` to ``digits`` significant digits; round-off (|v| < DUST) as 0."""
    return f"{0.0 if abs(v) < DUST else v:.{digits}g}"


def finite(values: Sequence[Any]) -> list[float]:
    """The finite numbers among ``values`` (None, booleans, NaN and inf left out)."""
    return [float(v) for v in values
            if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v))]


def mean_std(vals: Sequence[float]) -> tuple[float, float]:
    """Mean and (population) standard deviation of the finite ``vals`` (not empty), as a
    batch's aggregates take them (``expect.aggregate``); a std of round-off, as equal values
    give (8.9e-16 for ten 6.3s), is the 0 it is."""
    from avs_cli.experiment import expect

    mean, std = expect.aggregate(vals, "mean"), expect.aggregate(vals, "std")
    assert mean is not None and std is not None  # finite and not empty
    return mean, (0.0 if std <= DUST * max(abs(v) for v in vals) else std)


def metric_value(summary: dict | None, name: str) -> Any:
    from avs_cli.experiment import expect

    if summary is None:
        return None
    if name.startswith("end."):
        ph = summary.get("phases") or []
        return ph[-1].get(name[4:]) if ph else None
    return expect.metric_value(summary, name, expect.PhaseKeys({}))


def stat(group: Group, metric: str, worst: str = "max") -> Stat | None:
    _, rows, sums = group
    vals = finite([metric_value(s, metric) for s in sums])
    if not vals:
        return None
    mean, std = mean_std(vals)
    completed = sum(1 for r in rows if r.get("outcome") == "completed")
    return Stat(mean, std, max(vals) if worst == "max" else min(vals), len(vals), len(rows), completed)


def find(groups: Sequence[Group], variant: str, *params: str) -> Group | None:
    """The group whose label is ``variant`` followed by ``params`` (the sweep's ``key=value``
    suffixes of its grid or zip), or None when the study did not run it."""
    label = " ".join((variant, *params))
    return next((g for g in groups if g[0] == label), None)


def reading(a: Stat, b: Stat) -> str:
    """``lower``, ``higher`` or ``same``: a's mean against b's, beyond their spreads."""
    if a.mean + a.std < b.mean - b.std:
        return "lower"
    if a.mean - a.std > b.mean + b.std:
        return "higher"
    return "same"


@dataclass(frozen=True)
class Case:
    """One side-by-side of eq. (5) and eq. (14) in the study (peak point error, px)."""

    section: str
    condition: str
    eq5: Stat
    eq14: Stat
    outcome: str  # "eq14 tracks better" | "eq14 tracks worse" | SAME

    def sentence(self) -> str:
        return (f"{self.condition}: eq. (14) {self.eq14.text(' px')} against eq. (5) {self.eq5.text(' px')} "
                f"peak point error over {self.eq14.runs} seeds: {self.outcome}")


def _case(section: str, condition: str, g5: Group | None, g14: Group | None) -> Case | None:
    if g5 is None or g14 is None:
        return None
    s5, s14 = stat(g5, PEAK), stat(g14, PEAK)
    if s5 is None or s14 is None:
        return None
    r = reading(s14, s5)
    if r == "lower" and s14.completed == s14.runs:
        outcome = "eq14 tracks better"
    elif r == "higher" or s14.completed < s14.runs:
        outcome = "eq14 tracks worse" + ("" if s14.completed == s14.runs else
                                         f" ({s14.runs - s14.completed} of its runs did not complete)")
    else:
        outcome = SAME
    return Case(section, condition, s5, s14, outcome)


_EQ5 = "eq5 K_x=0.03"
_NOISE = ("0.0", "2.0", "5.0")
_LATENCY = (("faults=[]", "no latency"), ('faults=[{"kind": "latency", "frames": 1}]', "1 frame of latency"))


def claim_cases(sections: Mapping[str, Sequence[Group]]) -> list[Case]:
    """Every eq. (5) / eq. (14) side-by-side the study ran, in the page's order."""
    cases: list[Case | None] = []
    central = sections.get("central", ())
    cases.append(_case("central", "Tilts (the central case), the paper's scheduled gains",
                       find(central, _EQ5), find(central, "eq14 scheduled")))
    base = sections.get("baselines", ())
    for guards, text in (("rate_limit=0.25 null_damping=5.0", "the same rate limit and damping for both"),
                         ("rate_limit=0.0 null_damping=0.0", "no rate limit and no damping for either")):
        g = guards.split()
        cases.append(_case("baselines", f"Paper path, the same initial guess, {text}",
                           find(base, _EQ5, *g), find(base, "eq14 paper gains", *g)))
    stats = sections.get("statistics", ())
    for latency, text in _LATENCY:
        for sigma in _NOISE:
            cases.append(_case("statistics", f"Paper path and initial guesses, noise σ = {float(sigma):g}, {text}",
                               find(stats, _EQ5, f"noise_std={sigma}", latency),
                               find(stats, "eq14 paper", f"noise_std={sigma}", latency)))
    return [c for c in cases if c is not None]


def _versus(groups: Sequence[Group], a: str, b: str, metric: str, what: str,
            lower: str, higher: str, same: str, unit: str = "", params: Sequence[str] = (),
            names: tuple[str, str] | None = None) -> str | None:
    """One finding: variant ``a`` against ``b`` (each with the sweep's ``params``) on
    ``metric``, in a sentence naming them ``names`` (default: their labels)."""
    ga, gb = find(groups, a, *params), find(groups, b, *params)
    if ga is None or gb is None:
        return None
    sa, sb = stat(ga, metric), stat(gb, metric)
    if sa is None or sb is None:
        return None
    verdict = {"lower": lower, "higher": higher, "same": same}[reading(sa, sb)]
    name_a, name_b = names or (a, b)
    return f"{what}: {name_a} {sa.text(unit)} against {name_b} {sb.text(unit)}: {verdict}"


def other_findings(sections: Mapping[str, Sequence[Group]]) -> list[str]:
    """The findings that are not a side-by-side of the two laws, one sentence each."""
    out: list[str | None] = []
    central = sections.get("central", ())
    out.append(_versus(central, "eq14 scheduled", "eq14 unscheduled", RESIDUAL,
                       "Tilts: does the paper's gain scheduling help? Point residual ratio "
                       "(1 = as if the arm stood still)",
                       "scheduling helps", "scheduling hurts", SAME))
    out.append(_versus(central, "oracle K_x=0.1 (ground truth)", "eq14 scheduled", PEAK,
                       "Tilts: the calibrated reference (true J, ground truth) against the paper's law, "
                       "peak point error",
                       "the reference tracks better", "the reference tracks worse",
                       SAME, " px"))
    base = sections.get("baselines", ())
    for guards in ("rate_limit=0.25 null_damping=5.0", "rate_limit=0.0 null_damping=0.0"):
        out.append(_versus(base, "oracle K_x=0.1 (ground truth)", "eq14 paper gains", PEAK,
                           f"Paper path, {guards.replace(' ', ', ')}, peak point error",
                           "the reference tracks better", "the reference tracks worse", SAME, " px",
                           params=guards.split(), names=("the calibrated reference (true J_x)", "eq. (14)")))
    null = sections.get("nullspace", ())
    shares = [(mu, stat(g, NULL_SHARE)) for mu in ("0", "5", "100")
              if (g := find(null, f"eq14 mu={mu}")) is not None]
    if shares and all(s is not None for _, s in shares):
        out.append("Null-space task, its share of the command (median over ticks) by μ: "
                   + ", ".join(f"μ = {mu}: {s.text()}" for mu, s in shares if s is not None))
    out.append(_versus(null, "eq13", "eq14 mu=5", PEAK,
                       "Does the point task matter at the paper's μ = 5? eq. (13) (no point task) against eq. (14), "
                       "peak point error", "eq. (13) tracks better: the point task does not help",
                       "the point task helps", "it does not matter beyond the seeds' spread", " px"))
    adapt = sections.get("adaptation", ())
    for other in ("rls rho=0.99", "lambda percent", "lambda percent + excitation"):
        out.append(_versus(adapt, other, "fixed W (paper)", LAMBDA_ROW,
                           "Adaptation: Ĵ_a's λ row over the true one at the end (1 = right)",
                           "closer to the truth than the paper's estimator",
                           "further from the truth than the paper's estimator",
                           SAME))
    out.append(_versus(adapt, "rls rho=0.99", "fixed W (paper)", PEAK,
                       "Adaptation: peak point error", "RLS tracks better", "RLS tracks worse",
                       SAME, " px"))
    seventh = sections.get("seventh", ())
    out.append(_versus(seventh, "seven joints + limit avoidance", "S3 locked (paper)", PEAK,
                       "The seventh joint: peak point error", "seven joints with limit avoidance track better",
                       "seven joints with limit avoidance track worse", SAME,
                       " px"))
    return [f for f in out if f is not None]


def claim_summary(cases: Sequence[Case]) -> str:
    """Where the claim holds, in one sentence: the cases where eq. (14) tracks better, and not."""
    better = [c for c in cases if c.outcome == "eq14 tracks better"]
    if not cases:
        return "The study ran no side-by-side of eq. (5) and eq. (14)."
    if len(better) == len(cases):
        return f"eq. (14) tracks better in all {len(cases)} cases the study compares"
    if not better:
        return f"eq. (14) tracks better in none of the {len(cases)} cases the study compares"
    return (f"eq. (14) tracks better in {len(better)} of the {len(cases)} cases the study compares ("
            + "; ".join(c.condition for c in better) + "), not in the others")


def findings_json(sections: Mapping[str, Sequence[Group]]) -> dict:
    """What ``findings.json`` holds: the claim's cases with their numbers, the summary sentence
    and the other findings' sentences."""
    cases = claim_cases(sections)
    return {"claim_summary": claim_summary(cases),
            "claim_cases": [asdict(c) | {"sentence": c.sentence()} for c in cases],
            "findings": other_findings(sections)}


def findings_section(data: dict) -> str:
    """The page's "Findings" section from :func:`findings_json`'s data."""
    lines = ["## Findings", "",
             "Read from the tables below by the rules in `avs_cli/experiment/study_findings.py`: two parameter sets "
             "differ on a metric when their means are further apart than the sum of their standard deviations "
             "over seeds; eq. (14) tracks better than eq. (5) when its peak point error is lower by that rule and "
             "all its runs completed.", "",
             f"**The claim (better tracking with affine features, eq. 14, than with points only, eq. 5):** "
             f"{data['claim_summary']}.", ""]
    lines += [f"- {c['sentence']}." for c in data["claim_cases"]]
    if data["findings"]:
        lines += ["", "Other findings:", ""]
        lines += [f"- {f}." for f in data["findings"]]
    return "\n".join(lines)
