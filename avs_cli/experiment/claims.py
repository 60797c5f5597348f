"""``avs claims``: the paper's claim, measured — runs the sweep ``scenarios/claims/claims.yaml``
through the batch seam (the same runs ``avs batch`` makes of it) and writes its page.

Hosoda, Ishida & Asada (§3.1, §3.3) claim that with affine features the gains map to camera
motions, so translation (d_x, d_y), scale (λ) and rotation (φ) can be given large gains while
the distortional directions (left to K_x in eq. (14)) stay slow, which improves tracking
"without losing the stability". The study compares, on the paper's target path, three
families over one per-tick gain g (the fraction of the error corrected per tick):

- ``eq5``: points only, eq. (5), K_x = g on every point coordinate (all six camera motions
  at the same rate, distortional ones included);
- ``eq14``: affine + points, eq. (14), K_a = [g, g, 0.8, 1.5], K_x = 0.001 (the paper's
  scheduling: only the translation gain changes);
- ``eq14-all``: eq. (14) without scheduling, K_a = [g, g, g, g] and K_x = g (the ablation:
  distortional directions as fast as translation).

The sweep's variants say which family a set belongs to by the start of their label
(``FAMILIES``) and its gain g by the number after the ``=``. Everything else is the
scenario's and shared by every set: seed, Ĵ(0), rate limit, damping, target path.

Verdict of the claim (written on the page with the numbers behind it):

- *supported*: every eq14 set is tracked, and at every gain where eq5 is tracked the eq14 set
  has a peak point error no larger than eq5's in every motion phase, and the largest tracked
  eq14 gain is at least the largest tracked eq5 gain;
- *not supported*: some eq14 set loses stability (diverged, oscillating or lost track) while
  eq5 at the same gain is tracked;
- *partly supported*: otherwise (each part stated separately).
"""

from __future__ import annotations

import json
import re
import shutil
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from avs_cli.errors import OutputError, ScenarioError
from avs_cli.experiment.metrics import FEATURES, phases
from avs_cli.experiment.scenario import scenario_from_mapping
from avs_cli.experiment.trace import Trace, TraceBuilder
from avs_cli.logio import reader
from avs_cli.logio.safe_io import atomic_path, write_atomic

if TYPE_CHECKING:
    from avs_cli.experiment.executor import Executor

#: label prefix → family name on the page (longest prefix first when matching)
FAMILIES = {"eq14 all": "eq14-all", "eq14": "eq14", "eq5": "eq5"}
FAMILY_TEXT = {
    "eq5": "points only, eq. (5): K_x = g",
    "eq14": "affine + points, eq. (14), scheduled: K_a = [g, g, 0.8, 1.5], K_x = 0.001",
    "eq14-all": "eq. (14) unscheduled: K_a = [g, g, g, g], K_x = g",
}
FAMILY_STYLE = {"eq5": ("C0", "o"), "eq14": ("C3", "s"), "eq14-all": ("C2", "^")}
STABLE = ("tracked", "sluggish")
#: two peak errors within this ratio are "about equal" on the page
ABOUT_EQUAL_RATIO = 1.25
RUNS_DIR = "runs"
#: the study's findings (``avs study`` writes them beside its page), relative to the repository root
STUDY_FINDINGS = Path("results/study/findings.json")
#: the runs whose d_x, d_y, λ, φ the page plots over time: (family, gain)
PATH_FIGURE_RUNS = (("eq5", None), ("eq14", 0.03), ("eq14", None), ("eq14-all", None))
_GAIN_RE = re.compile(r"=\s*([0-9.eE+-]+)")


@dataclass(frozen=True)
class ClaimRow:
    """One gain set's result as the page reads it."""

    label: str
    family: str
    gain: float
    verdict: str
    clipped: int | None
    run_dir: str | None
    phases: tuple[dict, ...]
    error: str | None


def family_of(label: str) -> str:
    for prefix in sorted(FAMILIES, key=len, reverse=True):
        if label.startswith(prefix):
            return FAMILIES[prefix]
    return "other"


def gain_of(label: str) -> float:
    match = _GAIN_RE.search(label)
    return float(match.group(1)) if match else float("nan")


def rows_from(compare_json: dict) -> list[ClaimRow]:
    return [
        ClaimRow(r["label"], family_of(r["label"]), gain_of(r["label"]), r["verdict"],
                 r.get("commands_clipped"), r.get("run_dir"), tuple(r.get("phases", [])), r.get("error"))
        for r in compare_json["gain_sets"]
    ]


def _motion_phases(row: ClaimRow) -> list[dict]:
    return [p for p in row.phases if p["name"] != "rest"]


def _peak_points(row: ClaimRow) -> list[float]:
    return [p["peak_point_error_px"] for p in _motion_phases(row)]


def judge(rows: Sequence[ClaimRow]) -> tuple[str, list[str]]:
    """The claim's verdict by the rule in this module's docstring, and the reasons (sentences)."""
    fam = {f: sorted((r for r in rows if r.family == f), key=lambda r: r.gain) for f in FAMILIES.values()}
    eq5 = {r.gain: r for r in fam["eq5"]}
    reasons: list[str] = []
    unstable14 = [r for r in fam["eq14"] if r.verdict not in STABLE]
    broken = [r for r in unstable14 if r.gain in eq5 and eq5[r.gain].verdict == "tracked"]
    all_tracked14 = all(r.verdict == "tracked" for r in fam["eq14"])
    tracked5 = [r.gain for r in fam["eq5"] if r.verdict == "tracked"]
    tracked14 = [r.gain for r in fam["eq14"] if r.verdict == "tracked"]
    no_worse = True
    for r in fam["eq14"]:
        other = eq5.get(r.gain)
        if other is not None and other.verdict == "tracked":
            worse = [i for i, (a, b) in enumerate(zip(_peak_points(r), _peak_points(other))) if a > b]
            if worse:
                no_worse = False
                reasons.append(f"at g = {r.gain:g} eq. (14) has the larger peak point error in motion phase(s) "
                               f"{', '.join(str(i + 1) for i in worse)} than eq. (5)")
    if all_tracked14:
        reasons.append(f"eq. (14) tracks at every translation gain tried ({', '.join(f'{g:g}' for g in tracked14)})")
    else:
        reasons.append("eq. (14) is not tracked at g = " + ", ".join(
            f"{r.gain:g} ({r.verdict})" for r in fam["eq14"] if r.verdict != "tracked"))
    reasons.append("eq. (5) is tracked at g = " + (", ".join(f"{g:g}" for g in tracked5) or "none of the gains")
                   + "; " + (", ".join(f"{r.gain:g} is {r.verdict}" for r in fam["eq5"] if r.verdict != "tracked")
                             or "no other gain"))
    if fam["eq14-all"]:
        reasons.append("without scheduling (eq14-all) " + ", ".join(f"g = {r.gain:g} is {r.verdict}"
                                                                   for r in fam["eq14-all"]))
    if broken:
        return "not supported", reasons
    if all_tracked14 and no_worse and (not tracked5 or max(tracked14) >= max(tracked5)):
        return "supported", reasons
    return "partly supported", reasons


def best_per_phase(rows: Sequence[ClaimRow], family: str) -> list[tuple[float, float] | None]:
    """Per motion phase: (gain, peak point error px) of the family's best tracked set."""
    tracked = [r for r in rows if r.family == family and r.verdict == "tracked"]
    n = max((len(_peak_points(r)) for r in rows), default=0)
    out: list[tuple[float, float] | None] = []
    for i in range(n):
        cands = [(r.gain, _peak_points(r)[i]) for r in tracked if len(_peak_points(r)) > i]
        out.append(min(cands, key=lambda c: c[1]) if cands else None)
    return out


def plain_statement(rows: Sequence[ClaimRow], motion_names: Sequence[str]) -> list[str]:
    """Where the simulation agrees with the claim and where not, phase by phase, in numbers."""
    lines = []
    best5, best14 = best_per_phase(rows, "eq5"), best_per_phase(rows, "eq14")
    for name, b5, b14 in zip(motion_names, best5, best14):
        if b5 is None or b14 is None:
            continue
        winner = "eq. (14)" if b14[1] < b5[1] else "eq. (5)"
        ratio = max(b5[1], b14[1]) / max(min(b5[1], b14[1]), 1e-9)
        outcome = f"{winner} better ({ratio:.1f}x)" if ratio >= ABOUT_EQUAL_RATIO else f"about equal ({ratio:.1f}x)"
        lines.append(f"{name}: best tracked eq. (14) {b14[1]:.2f} px (g = {b14[0]:g}) vs eq. (5) {b5[1]:.2f} px "
                     f"(g = {b5[0]:g}): {outcome}")
    clipped = {r.label: r.clipped for r in rows}
    top5 = [r for r in rows if r.family == "eq5" and r.verdict == "tracked"]
    top14 = [r for r in rows if r.family == "eq14" and r.verdict == "tracked"]
    if top5 and top14:
        g5 = max(top5, key=lambda r: r.gain)
        g14 = max(top14, key=lambda r: r.gain)
        lines.append(f"stability: eq. (14) is tracked up to g = {g14.gain:g} "
                     f"({clipped[g14.label]} rate-limited ticks); "
                     f"eq. (5) up to g = {g5.gain:g} ({clipped[g5.label]} rate-limited ticks)"
                     + "".join(f", at g = {r.gain:g} it is {r.verdict} ({r.clipped} rate-limited ticks)"
                               for r in rows if r.family == "eq5" and r.gain > g5.gain))
    return lines


# ---- figures ------------------------------------------------------------------------------


def peaks_figure(rows: Sequence[ClaimRow], phase_names: Sequence[str], path: Path) -> Path:
    """Per motion phase: peak point error [px] against the gain g, one line per family;
    filled markers: tracked, hollow: any other verdict."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(phase_names)
    fig, axes = plt.subplots(1, n, figsize=(2.6 * n + 1.0, 3.2), sharey=True, squeeze=False)
    for i, (ax, name) in enumerate(zip(axes[0], phase_names)):
        for family, (colour, marker) in FAMILY_STYLE.items():
            members = sorted((r for r in rows if r.family == family and len(_peak_points(r)) > i),
                             key=lambda r: r.gain)
            if not members:
                continue
            g = [r.gain for r in members]
            peak = [_peak_points(r)[i] for r in members]
            ax.plot(g, peak, color=colour, lw=1.0, label=family)
            for r, gi, pi in zip(members, g, peak):
                ax.plot(gi, pi, marker, color=colour, mfc=colour if r.verdict == "tracked" else "white", ms=6)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.set_title(name, fontsize=9)
        ax.set_xlabel("per-tick gain g")
        ax.grid(alpha=0.3, which="both")
    axes[0, 0].set_ylabel("peak point error [px]")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle("Peak point error per motion phase (filled: verdict tracked; hollow: not)", fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as temp:  # a reader never sees half a PNG
        fig.savefig(temp, dpi=80)
    plt.close(fig)
    return path


def row_scale(log: Path, t_s: float) -> np.ndarray | None:
    """‖row of Ĵ_a‖ / ‖row of the true J_a‖ for d_x, d_y, λ, φ at the first tick at or after
    ``t_s`` (how far the estimate's scale is from the plant's; 1 = right)."""
    start = None
    for tick in reader.read_ticks(log):
        start = tick.stamp_ns if start is None else start
        if (tick.stamp_ns - start) * 1e-9 >= t_s - 1e-9:
            true = np.linalg.norm(tick.truth.J_a_true, axis=1)
            return np.linalg.norm(tick.servo.J_a_hat, axis=1) / np.where(true > 0, true, np.nan)
    return None


def trace_of(log: Path) -> Trace:
    builder = TraceBuilder()
    for tick in reader.read_ticks(log):
        builder.add(tick)
    return builder.build()


def paths_figure(traces: dict[str, Trace], scenario, path: Path) -> Path:
    """d_x, d_y, λ - 1, φ over time of a few runs (label → trace)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    units = ("px", "px", "", scenario.units.angle)
    fig, axes = plt.subplots(4, 1, figsize=(8, 7), sharex=True)
    motions = [p.motion for p in phases(scenario) if p.motion is not None]
    for i, ax in enumerate(axes):
        for m in motions:
            ax.axvspan(m.start_s, m.end_s, color="0.92", lw=0)
        for j, (label, trace) in enumerate(traces.items()):
            ax.plot(trace.t_s, trace.affine_error[:, i], lw=0.9, color=f"C{j}", label=label)
        ax.set_ylabel(f"{('d_x', 'd_y', 'λ - 1', 'φ')[i]} {('[' + units[i] + ']') if units[i] else ''}")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7, ncol=2, loc="upper right")
    axes[-1].set_xlabel("time [s] (grey: target motions)")
    fig.suptitle("Affine feature errors over the paper's target path", fontsize=10)
    fig.tight_layout()
    with atomic_path(path) as temp:  # a reader never sees half a PNG
        fig.savefig(temp, dpi=80)
    plt.close(fig)
    return path


# ---- the page -----------------------------------------------------------------------------


def _fmt(v: float | None, digits: int = 3) -> str:
    return "-" if v is None else f"{v:.{digits}g}"


def page(rows: Sequence[ClaimRow], scenario, verdict: str, reasons: Sequence[str], command: str,
         figures: Sequence[str], scales: dict[str, np.ndarray] | None = None,
         sweep_path: Path = Path("scenarios/claims/claims.yaml"), study: dict | None = None) -> str:
    """The page. ``study``: the study's findings (:func:`~avs_cli.experiment.study_findings.findings_json`),
    whose side-by-sides of the two laws make the page's verdict with this sweep's
    (:func:`overall_verdict`); None: this sweep's verdict alone."""
    motion_names = [p.name for p in phases(scenario) if p.motion is not None]
    c = scenario.controller
    lines = [
        "# The paper's claim, measured: points only (eq. 5) vs affine + points (eq. 14)",
        "",
        f"Generated by `{command}` from the sweep `{Path(sweep_path).as_posix()}` on `scenarios/{scenario.name}.yaml` "
        f"({scenario.duration_s:g} s, {scenario.camera.width_px}x{scenario.camera.height_px}, seed {scenario.seed}, "
        f"rate limit {c.rate_limit:g} {scenario.units.joint}/tick, null-space damping {c.null_damping:g}, "
        "the paper's Ĵ(0) and target path). Closed loop: every gain set re-simulated.",
        "",
        "**Claim** (§3.1, §3.3): with affine features the gains map to camera motions, so translation, "
        "scale and rotation can be given large gains while the distortional directions stay slow, which "
        "improves tracking \"without losing the stability\".",
        "",
        f"## Verdict: {overall_verdict(verdict, study)}",
        "",
    ]
    if study is not None:
        lines += [f"On the paper's own conditions (this sweep: one seed, no noise, the paper's Ĵ(0), "
                  f"common guards): **{verdict}**.", ""]
    lines += [f"- {r}." for r in reasons]
    if study is not None:
        lines += ["", "Under the study's conditions ([`results/study/README.md`](../study/README.md): "
                  "equal initial guesses, guards for both or for neither, ten seeds with camera noise, "
                  f"latency, the tilts): **{study['claim_summary']}**.", ""]
        lines += [f"- {c['sentence']}." for c in study["claim_cases"]]
    lines += ["", "In numbers, phase by phase (best tracked set of each family):", ""]
    lines += [f"- {line}." for line in plain_statement(rows, motion_names)]
    if scales:
        last = [p for p in phases(scenario) if p.motion is not None][-1]
        lines += ["", f"Why eq. (14) is slow in the last phase ({last.name}): the scale of Ĵ_a, "
                  f"‖row of Ĵ_a‖ / ‖row of the true J_a‖ at t = {last.start_s:g} s (1 = right). The λ "
                  "gain acts through that row, so a row far too large turns the paper's K_a[2] = 0.8 into "
                  "a much smaller effective gain, and the fixed-W estimator (ρ = 1) barely corrects it:", "",
                  "| gain set | d_x | d_y | λ | φ |", "|---|---|---|---|---|"]
        for label, sc in scales.items():
            lines.append(f"| {label} | " + " | ".join(_fmt(float(v)) for v in sc) + " |")
    lines += ["", "Families (g = the per-tick gain: the fraction of the error corrected per tick):", ""]
    lines += [f"- `{f}`: {t}" for f, t in FAMILY_TEXT.items()]
    lines += ["", "## Peak point error per motion phase [px], verdict, rate-limited ticks", "",
              "| gain set | verdict | rate-limited ticks | " + " | ".join(motion_names) + " | all phases back |",
              "|---|---|---|" + "---|" * len(motion_names) + "---|"]
    for r in sorted(rows, key=lambda r: (list(FAMILY_TEXT).index(r.family) if r.family in FAMILY_TEXT else 9, r.gain)):
        cells = []
        for p in _motion_phases(r):
            cells.append(f"{p['peak_point_error_px']:.2f}" + ("" if p["back"] else " (not back)"))
        cells += ["-"] * (len(motion_names) - len(cells))
        back = all(p["back"] for p in r.phases) if r.phases else False
        verdict_cell = r.verdict + (f" ({r.error})" if r.error else "")
        lines.append(f"| {r.label} | {verdict_cell} | {_fmt(r.clipped)} | " + " | ".join(cells)
                     + f" | {'yes' if back else 'no'} |")
    lines += ["", "## Peak affine feature errors of each motion's own feature", "",
              "| gain set | " + " | ".join(f"{n}" for n in motion_names) + " |",
              "|---|" + "---|" * len(motion_names)]
    for r in sorted(rows, key=lambda r: (list(FAMILY_TEXT).index(r.family) if r.family in FAMILY_TEXT else 9, r.gain)):
        cells = []
        for p, m in zip(_motion_phases(r), [p.motion for p in phases(scenario) if p.motion is not None]):
            own = _own(m)
            unit = {"d_x": " px", "d_y": " px", "lambda": "", "phi": f" {scenario.units.angle}"}[own]
            cells.append(f"{own} {p['peak'][own]:.3g}{unit}")
        lines.append(f"| {r.label} | " + " | ".join(cells) + " |")
    lines += ["", "## Figures", ""]
    lines += [f"![{f}]({f})" for f in figures]
    lines += [
        "",
        "## How to read it",
        "",
        "- Verdicts per gain set (`tracked`, `sluggish`, `oscillating`, `lost track`, `diverged`) follow the "
        "rules of `avs compare` (`avs_cli/experiment/compare.py`); "
        "`not back`: the view was not within the tolerances over the last second of the phase.",
        "- Rate-limited ticks: ticks where the command was scaled down to the rate limit; where they are "
        "many, the limit, not the gain, sets the speed, and a large gain is partly hidden by it.",
        "- The verdict of the claim follows the rule in `avs_cli/experiment/claims.py`.",
        "- The runs (the batch folder: index.json/md/csv, each run's log, summary and figures) are written to "
        "`runs/`, which git ignores; `avs batch scenarios/claims/claims.yaml` runs the same sweep.",
        "",
    ]
    return "\n".join(lines)


def overall_verdict(verdict: str, study: dict | None) -> str:
    """This sweep's verdict joined with the study's cases: *supported* when both support the
    claim (every case of the study: eq. 14 tracks better), *not supported* when this sweep's
    verdict is and no case of the study supports it either, else *partly supported* (the
    page lists where it holds)."""
    if study is None:
        return verdict
    cases = study.get("claim_cases", [])
    better = sum(1 for c in cases if c["outcome"] == "eq14 tracks better")
    if verdict == "supported" and cases and better == len(cases):
        return "supported"
    if verdict == "not supported" and better == 0:
        return "not supported"
    return "partly supported"


def _own(motion) -> str:
    from avs_cli.experiment.metrics import own_feature

    own = own_feature(motion)
    return own if own in FEATURES else "d_x"


def rows_from_batch(index: dict, batch_dir: Path) -> list[ClaimRow]:
    """The page's rows from a batch index (each run's phases from its summary.json)."""
    rows = []
    for r in index["rows"]:
        summary: dict = {}
        if r.get("run_dir") and (batch_dir / r["run_dir"] / "summary.json").is_file():
            summary = json.loads((batch_dir / r["run_dir"] / "summary.json").read_text())
        rows.append(ClaimRow(r["label"], family_of(r["label"]), gain_of(r["label"]), r["verdict"],
                             summary.get("commands_clipped"), r.get("run_dir"), tuple(summary.get("phases", [])),
                             r.get("error")))
    return rows


def page_inputs(sweep_path: Path, root: Path) -> list[Path]:
    """The files the page depends on, relative to the repository root: the sweep and its bases."""
    from avs_cli.experiment.sweep import load_sweep

    target = load_sweep(sweep_path)
    files = {Path(sweep_path).resolve(), *(Path(r.base).resolve() for r in target.runs)}
    try:
        return sorted(f.relative_to(root.resolve()) for f in files)
    except ValueError:
        raise ScenarioError(f"{sweep_path}: run avs claims from the repository root (the page names its inputs "
                            "relative to it)") from None


def make_claims_page(
    sweep_path: Path,
    out_dir: Path,
    executor: Executor | None = None,
    reuse: bool = False,
    command: str = "avs claims",
    root: Path = Path("."),
    on_finish: Callable[[dict, object], None] | None = None,
    study_findings: Path | None = STUDY_FINDINGS,
) -> tuple[str, Path]:
    """Run the claims sweep (unless ``reuse`` and ``out_dir/runs/index.json`` exists) through
    the batch seam into ``out_dir/runs`` and write ``out_dir/README.md`` with its table,
    figures and fingerprint. ``study_findings`` (relative to ``root``): the study's findings,
    quoted and joined into the verdict where the file exists; it is then one of the page's
    inputs, so a regenerated study makes this page stale too. Returns (the page's verdict,
    page path)."""
    from avs_cli.experiment.batch import run_batch
    from avs_cli.experiment.fingerprint import footer, stamp
    from avs_cli.experiment.sweep import plan

    runs = out_dir / RUNS_DIR
    batch_plan = plan([sweep_path])
    scenario = scenario_from_mapping(batch_plan.runs[0].scenario, str(sweep_path))
    inputs = page_inputs(sweep_path, root)
    study = None
    if study_findings is not None and (Path(root) / study_findings).is_file():
        study = json.loads((Path(root) / study_findings).read_text())
        inputs = sorted({*inputs, Path(study_findings)})
    if not (reuse and (runs / "index.json").exists()):
        if executor is None:
            raise ScenarioError("avs claims needs an executor to run the study (or --reuse)")
        if runs.exists():
            if not any((runs / name).exists() for name in ("index.json", "runs.jsonl")):
                raise OutputError(f"{runs} exists and is not an avs batch folder; not replacing it")
            shutil.rmtree(runs)  # the previous study's batch folder, which avs claims wrote
        run_batch(batch_plan, runs, executor, command=command, figures=True, on_finish=on_finish)
    rows = rows_from_batch(json.loads((runs / "index.json").read_text()), runs)
    verdict, reasons = judge(rows)
    motion_names = [p.name for p in phases(scenario) if p.motion is not None]
    out_dir.mkdir(parents=True, exist_ok=True)
    figures = [peaks_figure(rows, motion_names, out_dir / "peaks.png").name]
    chosen: dict[str, Trace] = {}
    for family, gain in PATH_FIGURE_RUNS:
        members = [r for r in rows if r.family == family and r.run_dir and r.verdict != "diverged"]
        if gain is not None:
            members = [r for r in members if np.isclose(r.gain, gain)]
        else:  # the largest gain that is still tracked, else the largest gain
            tracked = [r for r in members if r.verdict == "tracked"]
            members = sorted(tracked or members, key=lambda r: r.gain)[-1:]
        for r in members:
            log = runs / r.run_dir / "log.mcap"
            key = f"{r.label} ({r.verdict})"
            if log.exists() and key not in chosen:
                chosen[key] = trace_of(log)
    if chosen:
        figures.append(paths_figure(chosen, scenario, out_dir / "paths.png").name)
    last = [p for p in phases(scenario) if p.motion is not None][-1]
    scales = {}
    for r in rows:
        if r.family in ("eq14", "eq14-all") and r.run_dir and (runs / r.run_dir / "log.mcap").exists():
            sc = row_scale(runs / r.run_dir / "log.mcap", last.start_s)
            if sc is not None:
                scales[r.label] = sc
    path = out_dir / "README.md"
    text = page(rows, scenario, verdict, reasons, command, figures, scales, sweep_path, study)
    write_atomic(path, text + footer(stamp(inputs, root, command, batches=[runs])))
    return overall_verdict(verdict, study), path
