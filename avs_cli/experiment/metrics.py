"""summary.json: per-phase metrics of a run (the paper's Figures 9-12 in numbers).

What a run must show is not decided here: a scenario declares it in ``expect:``
(``avs_cli.experiment.expect``), judged on these metrics.

Phases: ``rest`` from 0 to the first motion, then one phase per motion, from its start to the
next motion's start (or the end of the run): the motion and the rest after it.

Rules (each written into the summary so a reader need not open this file):

- *back*: over the last ``SETTLE_WINDOW_S`` of a phase every tick has |d_x|, |d_y| < d_px,
  |λ - 1| < lambda, |φ| < phi_deg and every point within points_px of its desired position;
- *return time*: from the motion's end to the first tick after which the view stays within
  those tolerances until the phase ends (null when it never settles);
- *own feature moves most*: among d_x, d_y, λ, φ, each normalised by its tolerance, the
  motion's own feature (translation right/left → d_x, up/down → d_y, along the optical axis
  → λ, rotation about it → φ) has the largest peak error in the motion's interval;
- *diverging estimate*: ‖Ĵ‖ grew more than ``DIVERGENCE_GROWTH``-fold over the run, or Ĵ or
  a command stopped being finite (NaN or infinity anywhere);
- *non-finite values*: summary.json is strict JSON: a value that is NaN or infinite is written
  as null and its key path listed under ``non_finite``.
"""

from __future__ import annotations

import json
from dataclasses import dataclass

import numpy as np

from avs_cli.experiment.scenario import MotionModel, Scenario
from avs_cli.experiment.trace import Trace

SETTLE_WINDOW_S = 1.0
DIVERGENCE_GROWTH = 100.0
FEATURES = ("d_x", "d_y", "lambda", "phi")


@dataclass(frozen=True)
class Phase:
    name: str
    start_s: float
    end_s: float
    motion: MotionModel | None
    motion_end_s: float | None


def phases(scenario: Scenario) -> list[Phase]:
    motions = sorted(scenario.target.motions, key=lambda m: m.start_s)
    out: list[Phase] = []
    first = motions[0].start_s if motions else scenario.duration_s
    out.append(Phase("rest", 0.0, first, None, None))
    for i, m in enumerate(motions):
        end = motions[i + 1].start_s if i + 1 < len(motions) else scenario.duration_s
        label = f"{i + 1}: {m.kind} {m.axis if isinstance(m.axis, str) else list(m.axis)} {m.amount:g}"
        out.append(Phase(label, m.start_s, end, m, m.end_s))
    return out


def own_feature(motion: MotionModel) -> str:
    axis = np.abs(np.asarray(motion.axis_vector()))
    dominant = int(np.argmax(axis))
    if motion.kind == "rotate":
        return "phi" if dominant == 2 else "none"
    return ("d_x", "d_y", "lambda")[dominant]


def _tolerances(s: Scenario) -> np.ndarray:
    t = s.tolerances
    phi_tol = t.phi_deg if s.units.angle == "deg" else np.radians(t.phi_deg)
    return np.array([t.d_px, t.d_px, t.lambda_, phi_tol])


def _within(trace: Trace, tol: np.ndarray, points_px: float) -> np.ndarray:
    aff = np.all(np.abs(trace.affine_error) < tol, axis=1)
    pts = np.all(trace.point_error_px < points_px, axis=1) if trace.point_error_px.size else aff
    return aff & pts


def summarize(trace: Trace, scenario: Scenario, outcome: str) -> dict:
    tol = _tolerances(scenario)
    within = _within(trace, tol, scenario.tolerances.points_px)
    err = np.abs(trace.affine_error)
    t = trace.t_s
    result_phases = []
    for ph in phases(scenario):
        sel = (t >= ph.start_s) & (t < ph.end_s)
        if not np.any(sel):
            continue
        e = err[sel]
        pe = trace.point_error_px[sel]
        entry: dict = {
            "name": ph.name,
            "start_s": ph.start_s,
            "end_s": ph.end_s,
            "peak": {f: float(v) for f, v in zip(FEATURES, e.max(axis=0))},
            "rms": {f: float(v) for f, v in zip(FEATURES, np.sqrt((e**2).mean(axis=0)))},
            "peak_point_error_px": float(pe.max()) if pe.size else 0.0,
            "commands_clipped": int(trace.clipped[sel].sum()),
            "tracker_losses": int(trace.lost[sel].any(axis=1).sum()),
            "final": {f: float(v) for f, v in zip(FEATURES, trace.affine_error[sel][-1])},
            "final_point_error_px": float(pe[-1].max()) if pe.size else 0.0,
        }
        settle = sel & (t >= ph.end_s - SETTLE_WINDOW_S)
        entry["back"] = bool(np.all(within[settle]) and t[sel][-1] >= ph.end_s - 2 * scenario.period_s)
        if ph.motion is not None:
            after = sel & (t >= ph.motion_end_s)
            idx = np.flatnonzero(after)
            ret = None
            if idx.size and within[idx[-1]]:
                bad = idx[~within[idx]]
                first_good = idx[0] if bad.size == 0 else bad[-1] + 1
                ret = float(max(0.0, t[first_good] - ph.motion_end_s))
            entry["return_time_s"] = ret
            during = sel & (t < ph.motion_end_s)
            normalised = err[during].max(axis=0) / tol
            mover = FEATURES[int(np.argmax(normalised))]
            entry["own_feature"] = own_feature(ph.motion)
            entry["most_moved_feature"] = mover
            entry["own_feature_moves_most"] = mover == entry["own_feature"]
        result_phases.append(entry)
    lost_any = bool(trace.lost.any())
    lost_ticks = np.flatnonzero(trace.lost.any(axis=1)) if trace.lost.size else np.array([], int)
    first_loss_s = float(t[lost_ticks[0]]) if lost_ticks.size else None
    growth = estimate_growth(trace)
    finite = all(np.all(np.isfinite(a)) for a in (trace.J_a_norm, trace.J_x_norm, trace.command))
    diverging = not finite or not np.isfinite(growth) or growth > DIVERGENCE_GROWTH
    return strict_json_values({
        "scenario": scenario.name,
        "outcome": outcome,
        "ticks": int(t.size),
        "duration_s": float(t[-1] + scenario.period_s) if t.size else 0.0,
        "tolerances": {"d_px": float(tol[0]), "lambda": float(tol[2]), "phi": float(tol[3]),
                       "points_px": scenario.tolerances.points_px},
        "angle_unit": scenario.units.angle,
        "joint_unit": scenario.units.joint,
        "phases": result_phases,
        "tracker_lost_any": lost_any,
        "first_tracker_loss_s": first_loss_s,
        "estimate_growth": growth,
        "estimate_diverging": bool(diverging),
        "commands_clipped": int(trace.clipped.sum()),
        "final_J_a_error": float(trace.J_a_err[-1]) if t.size else None,
        "final_J_x_error": float(trace.J_x_err[-1]) if t.size else None,
        "rules": rules_text(scenario),
    })


def rules_text(scenario: Scenario) -> str:
    """The module's rules as summary.json carries them: complete sentences, every constant and
    tolerance by value (a reader of the file alone can check each number)."""
    rules = __doc__.split("Rules (", 1)[1].split("\n\n", 1)[1] if __doc__ else ""
    tol = scenario.tolerances
    values = {
        "``SETTLE_WINDOW_S``": f"{SETTLE_WINDOW_S:g} s",
        "``DIVERGENCE_GROWTH``": f"{DIVERGENCE_GROWTH:g}",
        "< d_px,": f"< d_px = {tol.d_px:g} px,",
        "< lambda,": f"< lambda = {tol.lambda_:g},",
        "< phi_deg and": f"< phi_deg = {tol.phi_deg:g} deg and",
        "within points_px of": f"within points_px = {tol.points_px:g} px of",
    }
    for name, value in values.items():
        rules = rules.replace(name, value)
    return "How summary.json's judgements are made:\n\n" + rules.strip()


def estimate_growth(trace: Trace) -> float:
    """max over the run of ‖Ĵ(k)‖ / ‖Ĵ(0)‖, for Ĵ_a and Ĵ_x (inf or NaN when Ĵ stopped being finite)."""
    if not trace.J_a_norm.size:
        return 1.0
    with np.errstate(divide="ignore", invalid="ignore"):
        ratios = [np.max(norm) / norm[0] for norm in (trace.J_a_norm, trace.J_x_norm)]
    if not all(np.isfinite(r) for r in ratios):
        return float("nan") if any(np.isnan(r) for r in ratios) else float("inf")
    return float(max(ratios))


def strict_json_values(summary: dict) -> dict:
    """``summary`` with every NaN/±inf float replaced by None and the key paths of those values
    listed under ``non_finite`` (so json.dumps(..., allow_nan=False) always succeeds)."""
    bad: list[str] = []

    def clean(value: object, path: str) -> object:
        if isinstance(value, float) and not np.isfinite(value):
            bad.append(path)
            return None
        if isinstance(value, dict):
            return {k: clean(v, f"{path}.{k}" if path else str(k)) for k, v in value.items()}
        if isinstance(value, (list, tuple)):
            return [clean(v, f"{path}[{i}]") for i, v in enumerate(value)]
        return value

    out = clean(summary, "")
    assert isinstance(out, dict)
    out["non_finite"] = sorted(set(bad) | set(summary.get("non_finite") or []))
    return out


def summary_json(summary: dict) -> str:
    """summary.json's text: strict JSON (no NaN or Infinity tokens)."""
    return json.dumps(strict_json_values(summary), indent=2, allow_nan=False) + "\n"
