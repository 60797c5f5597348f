"""Expectations: what a scenario or a sweep must show, declared beside it as data (``expect:``).

An expectation is one line, ``METRIC OP VALUE [UNIT]``, e.g.::

    expect:
      - phase[right].peak.d_x < 12 px      # a phase: its motion's axis word, its index, or rest
      - all.tracker_losses == 0            # the whole run
      - final.points_px < 5 px             # the last tick
      - verdict in [tracked, sluggish]     # avs compare's closed-loop verdict

and, in a sweep file only, an aggregate over the seeds of one parameter set::

      - max(all.peak_point_error_px) < 10 px
      - mean(phase[1].return_time_s) <= 3 s

OP is one of ``< <= > >= == != in``, ``not in``; VALUE a number, ``true``/``false``, ``null``, a
word, or a list ``[a, b]``. A UNIT, when given, must be the metric's unit (``px``, ``s``,
``deg``/``rad`` for φ as the scenario's ``units.angle`` says): a threshold in the wrong unit is
an error, not a silent mismatch.

Metric names form a fixed registry (:data:`METRICS`), so an unknown name is a validation error
that lists the names that exist, before any run starts. Each name is a path into
``summary.json`` (see :func:`metric_value`); the registry says its unit and meaning.

Evaluation (:func:`evaluate`) gives each expectation its value and its *margin*: how far the
value is on the passing side of the threshold (``threshold - value`` for ``<``/``<=``,
``value - threshold`` for ``>``/``>=``; negative when it fails; none for ``==``/``in``). A
metric that has no value (``return_time_s`` of a view that never settled, a run that produced
no summary) fails every comparison except ``== null``.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import yaml

from avs_cli.errors import ScenarioError

FEATURES = ("d_x", "d_y", "lambda", "phi")
#: unit of each affine feature's error; "angle" means the scenario's units.angle
FEATURE_UNITS = {"d_x": "px", "d_y": "px", "lambda": "1", "phi": "angle"}

# ---- the registry ------------------------------------------------------------------------
#: fields of one phase entry of summary.json: name → (unit, meaning)
PHASE_FIELDS: dict[str, tuple[str, str]] = {
    **{f"peak.{f}": (FEATURE_UNITS[f], f"largest |{f} error| in the phase") for f in FEATURES},
    **{f"rms.{f}": (FEATURE_UNITS[f], f"RMS {f} error over the phase") for f in FEATURES},
    **{f"final.{f}": (FEATURE_UNITS[f], f"{f} error at the phase's last tick (signed)") for f in FEATURES},
    "peak_point_error_px": ("px", "largest distance of any tracked point from its desired position"),
    "points_px": ("px", "alias of peak_point_error_px"),
    "final_point_error_px": ("px", "largest point error at the phase's last tick"),
    "return_time_s": ("s", "from the motion's end until the view stays within the tolerances (null: never)"),
    "back": ("bool", "the view is within the tolerances over the phase's last second"),
    "commands_clipped": ("count", "ticks whose command was rate-limited or clipped at a joint limit"),
    "tracker_losses": ("count", "ticks with at least one lost template"),
    "own_feature_moves_most": ("bool", "the motion's own feature has the largest normalised peak error"),
}
#: the study's phase fields (avs_cli.experiment.study_metrics; every live run has them)
STUDY_PHASE_FIELDS: dict[str, tuple[str, str]] = {
    "peak.shear": ("1", "largest |shear| of the fitted A (the part of A x_a leaves out)"),
    "peak.aspect": ("1", "largest |aspect| of the fitted A (the part of A x_a leaves out)"),
    **{f"uncompensated.{f}": (FEATURE_UNITS[f], f"peak {f} change of the view with the arm still") for f in FEATURES},
    "uncompensated.points_px": ("px", "peak point displacement of the view with the arm still"),
    "uncompensated.shear": ("1", "peak |shear| change of the view with the arm still"),
    "uncompensated.aspect": ("1", "peak |aspect| change of the view with the arm still"),
    "null_share_median": ("1", "median ‖u_null‖/‖u‖: the point (eq. 14) or redundancy term's share"),
    "null_share_max": ("1", "largest ‖u_null‖/‖u‖ in the phase"),
    "gain_eig_min": ("1", "smallest real part of the effective-gain eigenvalues (of J Ĵ⁺) in the phase"),
    "gain_eig_max": ("1", "largest real part of the effective-gain eigenvalues (of J Ĵ⁺) in the phase"),
    "lambda_loop_gain": ("1", "(J_a Ĵ_a⁺)_λλ at the phase's end: the λ loop's share of its gain"),
    "J_a_rel_error": ("1", "‖Ĵ_a − J_a‖/‖J_a‖ at the phase's end"),
    "J_x_rel_error": ("1", "‖Ĵ_x − J_x‖/‖J_x‖ at the phase's end"),
    "lambda_row_ratio": ("1", "‖Ĵ_a λ row‖/‖J_a λ row‖ at the phase's end"),
    "residual_ratio": ("1", "peak |own feature error| / its peak uncompensated change (null: a tilt)"),
    "point_residual_ratio": ("1", "peak point error / peak uncompensated point displacement"),
    "return_time_rel_s": ("s", "from the motion's end until the point error stays < 10 % of the "
                               "uncompensated peak (null: never)"),
}
PHASE_FIELDS.update(STUDY_PHASE_FIELDS)
#: whole-run metrics (``all.NAME``): name → (unit, meaning)
RUN_FIELDS: dict[str, tuple[str, str]] = {
    "tracker_losses": ("count", "ticks with at least one lost template, whole run"),
    "commands_clipped": ("count", "rate-limited or joint-limit-clipped ticks, whole run"),
    "tracker_lost_any": ("bool", "a template was lost at some tick"),
    "first_tracker_loss_s": ("s", "time of the first lost template (null: never)"),
    "estimate_growth": ("1", "largest ‖Ĵ(k)‖ / ‖Ĵ(0)‖ of Ĵ_a and Ĵ_x (Frobenius norms)"),
    "estimate_diverging": ("bool", "‖Ĵ‖ grew more than 100-fold or a command was not finite"),
    "ticks": ("count", "ticks run"),
    "duration_s": ("s", "simulated time run"),
    "final_J_a_error": ("1", "‖Ĵ_a − J_a‖ (Frobenius, feature units per joint unit) at the last tick"),
    "final_J_x_error": ("1", "‖Ĵ_x − J_x‖ (Frobenius, px per joint unit) at the last tick"),
    **{f"peak.{f}": (FEATURE_UNITS[f], f"largest |{f} error| over every phase") for f in FEATURES},
    "peak_point_error_px": ("px", "largest point error over every phase"),
    "points_px": ("px", "alias of peak_point_error_px"),
    "back": ("bool", "every phase ends with the view back"),
    "own_feature_moves_most": ("bool", "in every motion phase the motion's own feature moved most"),
    "return_time_s": ("s", "the longest return time of any motion phase (null if one never settles)"),
    **{name: (unit, f"the largest over the phases: {meaning}") for name, (unit, meaning) in STUDY_PHASE_FIELDS.items()
       if name not in ("gain_eig_min", "return_time_rel_s")},
}
#: the last tick of the run (``final.NAME``)
FINAL_FIELDS: dict[str, tuple[str, str]] = {
    **{f: (FEATURE_UNITS[f], f"{f} error at the run's last tick (signed)") for f in FEATURES},
    "points_px": ("px", "largest point error at the run's last tick"),
}
#: top-level names
TOP_FIELDS: dict[str, tuple[str, str]] = {
    "verdict": ("word", "closed-loop verdict: tracked, sluggish, oscillating, lost track, diverged"),
    "outcome": ("word", "completed, or how the run ended early (the first word: diverged, interrupted, ...)"),
}
#: extra summary sections other modules register: full name → (unit, meaning). A dotted name
#: here is looked up as that path in summary.json.
EXTRA_FIELDS: dict[str, tuple[str, str]] = {
    "study.gain_eig_min": ("1", "smallest real part of the effective-gain eigenvalues over the run"),
    "study.null_share_median": ("1", "median ‖u_null‖/‖u‖ over the run's moving ticks"),
}
AGGREGATES = ("mean", "max", "min", "std")
OPS = ("<=", ">=", "==", "!=", "<", ">", "not in", "in")
UNIT_WORDS = {"px": "px", "s": "s", "deg": "deg", "rad": "rad"}


def register(name: str, unit: str, meaning: str) -> None:
    """Make a summary field (a dotted path into summary.json) available to ``expect:``."""
    EXTRA_FIELDS[name] = (unit, meaning)


def metric_names(phase_keys: Sequence[str] = ("rest", "1")) -> list[str]:
    """Every metric name, with phase[...] written for the given phase keys."""
    names = list(TOP_FIELDS)
    names += [f"all.{f}" for f in RUN_FIELDS]
    names += [f"final.{f}" for f in FINAL_FIELDS]
    names += [f"phase[{k}].{f}" for k in phase_keys for f in PHASE_FIELDS]
    names += list(EXTRA_FIELDS)
    return names


# ---- parsing ----------------------------------------------------------------------------

_EXPR_RE = re.compile(
    r"^\s*(?:(?P<agg>[a-z]+)\(\s*(?P<inner>[^()]+?)\s*\)|(?P<metric>[A-Za-z_][\w.\[\]]*))"
    r"\s*(?P<op><=|>=|==|!=|<|>|not\s+in\b|in\b)\s*(?P<value>.+?)\s*$"
)
_PHASE_RE = re.compile(r"^phase\[(?P<key>[^\]]+)\]\.(?P<field>.+)$")


@dataclass(frozen=True)
class Expectation:
    """One parsed expectation line."""

    text: str
    metric: str
    op: str
    value: Any
    unit: str | None
    aggregate: Literal["mean", "max", "min", "std"] | None = None

    @property
    def is_aggregate(self) -> bool:
        return self.aggregate is not None


@dataclass(frozen=True)
class PhaseKeys:
    """How phase[...] keys map to summary phase indices for one scenario."""

    by_key: Mapping[str, int]

    @staticmethod
    def of(phase_names: Sequence[str]) -> PhaseKeys:
        """From the phase names metrics.phases() gives: 'rest', '1: translate right 0.25', ..."""
        keys: dict[str, int] = {}
        words: dict[str, list[int]] = {}
        for i, name in enumerate(phase_names):
            keys[str(i)] = i
            if name == "rest":
                keys["rest"] = i
                continue
            parts = name.split()
            if len(parts) >= 3:
                words.setdefault(parts[2], []).append(i)
        for word, idx in words.items():
            if len(idx) == 1 and word not in keys:
                keys[word] = idx[0]
        return PhaseKeys(keys)


def _parse_value(text: str, source: str) -> tuple[Any, str | None]:
    unit = None
    words = text.rsplit(None, 1)
    if len(words) == 2 and words[1] in UNIT_WORDS and not text.rstrip().endswith("]"):
        text, unit = words[0], UNIT_WORDS[words[1]]
    try:
        value = yaml.safe_load(text)
    except yaml.YAMLError:
        raise ScenarioError(f"{source}: {text!r} is not a value (a number, true/false, a word or [a, b])") from None
    if isinstance(value, float) and not math.isfinite(value):
        raise ScenarioError(f"{source}: the threshold must be finite, got {text!r}")
    return value, unit


def parse(text: str, source: str = "expect") -> Expectation:
    """One ``expect:`` line → Expectation (ScenarioError naming the line on bad syntax)."""
    if not isinstance(text, str):
        raise ScenarioError(f"{source}: each expectation is a line of text like 'all.tracker_losses == 0', "
                            f"got {text!r}")
    m = _EXPR_RE.match(text)
    where = f"{source}: {text!r}"
    if not m:
        raise ScenarioError(f"{where}: expected METRIC OP VALUE, e.g. 'phase[right].peak.d_x < 12 px' "
                            f"(OP one of {', '.join(OPS)})")
    op = re.sub(r"\s+", " ", m.group("op"))
    agg = m.group("agg")
    if agg is not None and agg not in AGGREGATES:
        raise ScenarioError(f"{where}: unknown aggregate {agg}(); use one of {', '.join(AGGREGATES)}")
    metric = (m.group("inner") if agg else m.group("metric")).strip()
    value, unit = _parse_value(m.group("value"), where)
    if op in ("in", "not in") and not isinstance(value, list):
        raise ScenarioError(f"{where}: '{op}' needs a list, e.g. [tracked, sluggish]")
    if op in ("<", "<=", ">", ">=") and (isinstance(value, bool) or not isinstance(value, (int, float))):
        raise ScenarioError(f"{where}: '{op}' needs a number")
    return Expectation(text.strip(), metric, op, value, unit, agg)


# ---- checking names against one scenario --------------------------------------------------


def metric_unit(metric: str, keys: PhaseKeys, angle_unit: str = "deg", source: str = "expect") -> str:
    """The unit of a metric name, resolving phase keys; ScenarioError listing what exists."""
    unit: str | None = None
    m = _PHASE_RE.match(metric)
    if m:
        if m.group("key") not in keys.by_key:
            raise ScenarioError(f"{source}: phase[{m.group('key')}] is not a phase of this scenario; "
                                f"phases: {', '.join(f'phase[{k}]' for k in keys.by_key)}")
        field = PHASE_FIELDS.get(m.group("field"))
        unit = field[0] if field else None
    elif metric.startswith("all."):
        unit = RUN_FIELDS.get(metric[4:], (None,))[0]
    elif metric.startswith("final."):
        unit = FINAL_FIELDS.get(metric[6:], (None,))[0]
    elif metric in TOP_FIELDS:
        unit = TOP_FIELDS[metric][0]
    elif metric in EXTRA_FIELDS:
        unit = EXTRA_FIELDS[metric][0]
    if unit is None:
        first = next(iter(keys.by_key), "1")
        names = metric_names([first])
        raise ScenarioError(f"{source}: unknown metric {metric!r}; metrics are: {', '.join(names)} "
                            f"(phase[...] takes: {', '.join(keys.by_key)})")
    return angle_unit if unit == "angle" else unit


def check(expectations: Sequence[Expectation], keys: PhaseKeys, angle_unit: str, source: str,
          allow_aggregates: bool) -> None:
    """Every name known, every unit right (ScenarioError otherwise): done before any run starts."""
    for e in expectations:
        where = f"{source}: expect {e.text!r}"
        if e.is_aggregate and not allow_aggregates:
            raise ScenarioError(f"{where}: {e.aggregate}() aggregates over seeds; it belongs in a sweep file's expect:")
        unit = metric_unit(e.metric, keys, angle_unit, where)
        if e.unit is not None and e.unit != unit:
            raise ScenarioError(f"{where}: {e.metric} is in {unit}, the threshold says {e.unit}")
        if e.op in ("<", "<=", ">", ">=") and unit in ("bool", "word"):
            raise ScenarioError(f"{where}: '{e.op}' compares numbers; {e.metric} is a {unit} (use == or in)")
        if e.is_aggregate and unit in ("bool", "word"):
            raise ScenarioError(f"{where}: {e.aggregate}() needs a numeric metric; {e.metric} is a {unit}")


def parse_all(lines: Sequence[str] | None, source: str) -> list[Expectation]:
    if lines is None:
        return []
    if not isinstance(lines, list):
        raise ScenarioError(f"{source}: expect must be a list of lines like 'all.tracker_losses == 0'")
    return [parse(line, f"{source}: expect[{i}]") for i, line in enumerate(lines)]


# ---- values from a summary ----------------------------------------------------------------


def _dig(node: Any, path: str) -> Any:
    for part in path.split("."):
        if not isinstance(node, Mapping) or part not in node:
            return None
        node = node[part]
    return node


def _phase_value(phase: Mapping[str, Any], field: str) -> Any:
    return _dig(phase, "peak_point_error_px" if field == "points_px" else field)


def _over_phases(phases: Sequence[Mapping[str, Any]], field: str) -> Any:
    if field in ("back", "own_feature_moves_most"):
        vals = [p.get(field) for p in phases if field in p]
        return bool(vals) and all(bool(v) for v in vals)
    if field == "return_time_s":
        vals = [p.get("return_time_s") for p in phases if "return_time_s" in p]
        return None if not vals or any(v is None for v in vals) else max(vals)
    vals = [_phase_value(p, field) for p in phases]
    vals = [v for v in vals if isinstance(v, (int, float))]
    return max(vals) if vals else None


def metric_value(summary: Mapping[str, Any] | None, metric: str, keys: PhaseKeys) -> Any:
    """The value of a metric in one run's summary (None where there is none)."""
    if summary is None:
        return None
    phases = summary.get("phases") or []
    m = _PHASE_RE.match(metric)
    if m:
        i = keys.by_key.get(m.group("key"))
        if i is None or i >= len(phases):
            return None
        return _phase_value(phases[i], m.group("field"))
    if metric.startswith("all."):
        field = metric[4:]
        if field in ("tracker_losses",):
            return sum(int(p.get("tracker_losses", 0)) for p in phases)
        if field in summary and not isinstance(summary[field], Mapping):
            return summary[field]
        return _over_phases(phases, field)
    if metric.startswith("final."):
        if not phases:
            return None
        last = phases[-1]
        field = metric[6:]
        return last.get("final_point_error_px") if field == "points_px" else _dig(last, f"final.{field}")
    if metric == "outcome":
        text = summary.get("outcome")
        return text.split()[0] if isinstance(text, str) and text else text
    return _dig(summary, metric)


# ---- judging ------------------------------------------------------------------------------


def _holds(value: Any, op: str, threshold: Any) -> bool:
    if op == "==":
        return value == threshold
    if op == "!=":
        return value != threshold
    if op in ("in", "not in"):
        inside = value in threshold
        return inside if op == "in" else not inside
    if not isinstance(value, (int, float)) or isinstance(value, bool) or not math.isfinite(value):
        return False
    return {"<": value < threshold, "<=": value <= threshold, ">": value > threshold, ">=": value >= threshold}[op]


def _margin(value: Any, op: str, threshold: Any) -> float | None:
    if op not in ("<", "<=", ">", ">=") or not isinstance(value, (int, float)) or isinstance(value, bool):
        return None
    if not math.isfinite(value):
        return None
    return float(threshold - value) if op in ("<", "<=") else float(value - threshold)


def judge(e: Expectation, value: Any) -> dict[str, Any]:
    """One expectation's record: what it says, the value, pass, margin."""
    ok = _holds(value, e.op, e.value)
    return {
        "expect": e.text,
        "metric": e.metric if e.aggregate is None else f"{e.aggregate}({e.metric})",
        "op": e.op,
        "threshold": e.value,
        "unit": e.unit,
        "value": value if not (isinstance(value, float) and not math.isfinite(value)) else None,
        "pass": bool(ok),
        "margin": _margin(value, e.op, e.value),
    }


def evaluate(expectations: Sequence[Expectation], summary: Mapping[str, Any] | None, keys: PhaseKeys) -> list[dict]:
    """Judge per-run expectations against one run's summary."""
    return [judge(e, metric_value(summary, e.metric, keys)) for e in expectations if not e.is_aggregate]


def aggregate(values: Sequence[Any], how: str) -> float | None:
    """mean / max / min / std of the numeric values (None when there are none, or one is missing:
    a seed without a value makes the aggregate unknown, never quietly smaller)."""
    nums = []
    for v in values:
        if isinstance(v, bool):
            v = float(v)
        if not isinstance(v, (int, float)) or not math.isfinite(v):
            return None
        nums.append(float(v))
    if not nums:
        return None
    if how == "mean":
        return sum(nums) / len(nums)
    if how == "max":
        return max(nums)
    if how == "min":
        return min(nums)
    mean = sum(nums) / len(nums)
    return math.sqrt(sum((x - mean) ** 2 for x in nums) / len(nums))


def evaluate_aggregates(expectations: Sequence[Expectation], summaries: Sequence[Mapping[str, Any] | None],
                        keys: PhaseKeys) -> list[dict]:
    """Judge aggregate expectations over the runs (seeds) of one parameter set."""
    out = []
    for e in expectations:
        if e.is_aggregate:
            vals = [metric_value(s, e.metric, keys) for s in summaries]
            rec = judge(e, aggregate(vals, e.aggregate or "mean"))
            rec["runs"] = len(summaries)
            out.append(rec)
    return out


def all_pass(records: Sequence[Mapping[str, Any]]) -> bool | None:
    """True when every expectation holds, False when one fails, None when there are none."""
    return None if not records else all(r["pass"] for r in records)


def for_scenario(scenario: Any, source: str = "scenario", extra: Sequence[str] = (),
                 allow_aggregates: bool = False) -> tuple[list[Expectation], PhaseKeys]:
    """The scenario's own ``expect:`` lines (plus ``extra`` ones, e.g. a sweep's), parsed and
    checked against its phases and units (ScenarioError before any run starts)."""
    from avs_cli.experiment.metrics import phases

    keys = PhaseKeys.of([p.name for p in phases(scenario)])
    own = parse_all(list(scenario.expect), source)
    check(own, keys, scenario.units.angle, source, allow_aggregates=False)
    more = parse_all(list(extra), source) if extra else []
    check(more, keys, scenario.units.angle, source, allow_aggregates=allow_aggregates)
    return own + more, keys
