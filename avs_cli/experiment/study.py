"""The study of issue 12 (``avs study``): the sweeps under ``scenarios/study/`` run through the
batch seam, and ``results/study/README.md`` written from their indexes and run summaries.

Sections, one sweep each: the central case (tilts, with and without the paper's gain
scheduling), fair baselines, the null-space task (μ, eq. (13) vs eq. (14)), adaptation,
statistics (seeds × noise × latency) and the seventh joint. Every table cell is the mean ± std
over the parameter set's seeds and, in brackets, the worst seed (the largest error, the smallest
gain eigenvalue); the study's measurements are defined in :mod:`~avs_cli.experiment.study_metrics`.

A *reduced* study (:func:`reduce_plan`, ``avs study --reduced``) runs the same sweeps with fewer
seeds, at low resolution and on a time-compressed path (every time halved: the target moves
twice as fast), and says so at the top of the page; its numbers are a first look, not the study.
"""

from __future__ import annotations

import dataclasses
import json
import shutil
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from avs_cli.errors import OutputError, ScenarioError
from avs_cli.experiment.study_findings import findings_json, findings_section, finite, mean_std, metric_value, number
from avs_cli.experiment.study_metrics import RETURN_FRACTION
from avs_cli.logio.safe_io import atomic_path, write_atomic

STUDY_DIR = Path("scenarios/study")
RUNS_DIR = "runs"
#: the findings as data, beside the page (the claims page quotes them)
FINDINGS_JSON = "findings.json"
#: the adaptation section's second figure: Ĵ against J at each phase's end
ADAPTATION_FIGURE = "adaptation_time.png"
#: (sweep file stem, section title, what the section asks)
SECTIONS = (
    ("central", "1. The central case: tilts, with and without gain scheduling",
     "The target tilts about the image x, y and diagonal axes (§3.1 case (c)). Scheduled: the paper's "
     "K_a = diag(0.03, 0.03, 0.8, 1.5), K_x = 0.001; unscheduled: 0.1 for every feature."),
    ("baselines", "2. Fair baselines",
     "eq. (5) and eq. (14) from the same initial guess (Ĵ_a(0) = M Ĵ_x(0)), the oracle (TRUE J_x from the "
     "simulation: ground truth, a reference, not an uncalibrated method), each with the same rate limit and "
     "damping (0.25 deg/tick, μ = 5) or none for all."),
    ("nullspace", "3. Does the null-space task matter?",
     "μ of eq. (14)'s damped {Ĵ_x N_a}⁺ from 0 to 100, and eq. (13) (no point task), on the paper path."),
    ("adaptation", "4. Adaptation", "RLS and ρ, W0, λ in percent, a short excitation before the target moves."),
    ("statistics", "5. Statistics", "eq. (5) vs eq. (14) over seeds, noise σ = 0, 2, 5 and latency 0, 1 frames."),
    ("seventh", "7. The seventh joint", "S3 locked (the paper) against all seven joints, with and without "
                                         "joint-limit avoidance."),
)
#: section 6: the rules the tables read runs by, and why they read the paper's figures fairly
CHECKS_SECTION = f"""## 6. Better checks

Beside the paper checks of `scenarios/hosoda1998.yaml` (kept, and still judged by `avs run` and the
nightly batch: each motion's own feature moves most, its peak within a tolerance), the tables read
every run by three rules:

- **Residual ratios.** A phase's peak point error over the peak displacement the points would have
  had with the arm still (the *uncompensated* view, from the simulation's truth, for the log only):
  0 is perfect compensation, 1 none, above 1 the arm made the view worse. The own-feature residual
  ratio does the same for the feature the motion drives (d_x for a move right, d_y up, φ for a turn
  about the optical axis, λ for a move away).
- **Effective gains.** The eigenvalues of J Ĵ⁺ (the true J from the log's truth, Ĵ the estimate the
  controller used): a direction with Re ≤ 0 does not converge at that tick. The tables give the
  minimum over every tick.
- **Return time.** After a motion ends, the time until the largest point error stays below
  {RETURN_FRACTION:.0%} of the motion's uncompensated displacement (the phase table; none: never),
  beside the first table's return time, which uses the scenario's tolerances.

Why this is a fair reading of Figs. 9–12: the figures plot each affine feature's error through each
motion and the paper reads them as "the feature a motion excites is compensated and comes back".
A peak divided by a tolerance of our choosing depends on that choice (a loose λ tolerance passes a
large λ error) and rewards a feature that lags (it moves less because it follows late). Dividing by
what the motion would have done to the view puts every feature and every motion on one scale set by
the motion itself, and a lag shows as a larger ratio instead of passing."""
#: table columns: (header, how to read it from a summary, worst = "max" | "min")
COLUMNS: tuple[tuple[str, str, str], ...] = (
    ("peak point error [px]", "all.peak_point_error_px", "max"),
    ("point residual ratio", "all.point_residual_ratio", "max"),
    ("null share (median)", "study.null_share_median", "max"),
    ("min Re eig(J Ĵ⁺)", "study.gain_eig_min", "min"),
    ("‖Ĵ_a−J_a‖/‖J_a‖ end", "end.J_a_rel_error", "max"),
    ("Ĵ_a λ row / J_a λ row end", "end.lambda_row_ratio", "max"),
    ("clipped ticks", "all.commands_clipped", "max"),
    ("return time [s]", "all.return_time_s", "max"),
)
REDUCED_SEEDS = {"statistics": 2}
REDUCED_DEFAULT_SEEDS = 1
REDUCED_TIME_SCALE = 0.5
REDUCED_SET = {"camera.width_px": 160, "camera.height_px": 160, "tracker.template_px": 11,
               "tracker.search_px": 6, "tracker.min_marker_area_px": 4}


def _time_scaled(raw: dict, scale: float) -> dict:
    out = json.loads(json.dumps(raw))
    out["duration_s"] = float(out["duration_s"]) * scale
    for m in out.get("target", {}).get("motions", []) or []:
        m["start_s"] = float(m["start_s"]) * scale
        m["end_s"] = float(m["end_s"]) * scale
    ex = (out.get("controller") or {}).get("excitation")
    if isinstance(ex, dict):
        ex["until_s"] = float(ex["until_s"]) * scale
    return out


def reduce_plan(plan: Any, stem_of: Callable[[Any], str]) -> Any:
    """The plan with fewer seeds, low resolution and every time halved (module docstring)."""
    from avs_cli.experiment.scenario import apply_override, scenario_from_mapping

    targets = []
    for target in plan.targets:
        keep = REDUCED_SEEDS.get(stem_of(target), REDUCED_DEFAULT_SEEDS)
        seeds = sorted({r.seed for r in target.runs})[:keep]
        runs = []
        for r in target.runs:
            if r.seed not in seeds:
                continue
            raw = _time_scaled(r.scenario, REDUCED_TIME_SCALE)
            for k, v in REDUCED_SET.items():
                apply_override(raw, f"{k}={json.dumps(v)}")
            scenario_from_mapping(raw, f"{r.source} (reduced)")  # still valid
            runs.append(dataclasses.replace(r, scenario=raw, overrides=r.overrides + ("(reduced)",)))
        targets.append(dataclasses.replace(target, runs=tuple(runs)))
    return dataclasses.replace(plan, targets=tuple(targets))


# ---- reading the runs -----------------------------------------------------------------------


def _cell(values: Sequence[Any], worst: str, digits: int = 3) -> str:
    nums = finite(values)
    if not nums:
        return "–"
    missing = len(values) - len(nums)
    if len(nums) == 1:
        text = number(nums[0], digits)
    else:
        mean, spread = mean_std(nums)
        w = max(nums) if worst == "max" else min(nums)
        text = f"{number(mean, digits)} ± {number(spread, digits)} ({number(w, digits)})"
    return text + (f" [{missing} none]" if missing else "")


def _groups(index: dict, batch_dir: Path) -> list[tuple[str, list[dict], list[dict | None]]]:
    """(label, rows, summaries) per parameter set, in the sweep's order."""
    order: list[str] = []
    by: dict[str, list[dict]] = {}
    for row in index["rows"]:
        g = row["group"]
        if g not in by:
            order.append(g)
            by[g] = []
        by[g].append(row)
    out = []
    for g in order:
        rows = by[g]
        sums = []
        for r in rows:
            p = batch_dir / r["run_dir"] / "summary.json" if r.get("run_dir") else None
            sums.append(json.loads(p.read_text()) if p is not None and p.is_file() else None)
        out.append((rows[0]["label"] or g, rows, sums))
    return out


def section_table(groups: Sequence[tuple[str, list[dict], list[dict | None]]]) -> str:
    head = "| parameter set | runs (completed) | " + " | ".join(c[0] for c in COLUMNS) + " |"
    lines = [head, "|" + "---|" * (len(COLUMNS) + 2)]
    for label, rows, sums in groups:
        done = sum(1 for r in rows if r.get("outcome") == "completed")
        cells = [_cell([metric_value(s, name) for s in sums], worst) for _, name, worst in COLUMNS]
        lines.append(f"| {label} | {len(rows)} ({done}) | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def phase_table(groups: Sequence[tuple[str, list[dict], list[dict | None]]]) -> str:
    """Per motion phase: the uncompensated change next to what the servo left (points, shear, aspect)."""
    first = next((s for _, _, sums in groups for s in sums if s), None)
    if first is None:
        return ""
    names = [p["name"] for p in first.get("phases", []) if p["name"] != "rest"]
    lines = ["| parameter set | phase | uncompensated points [px] | point residual ratio | own-feature "
             "residual ratio | peak abs shear (uncomp.) | peak abs aspect (uncomp.) | return time rel. [s] |",
             "|---|---|---|---|---|---|---|---|"]
    for label, _, sums in groups:
        for i, name in enumerate(names, start=1):
            ph = [s["phases"][i] if s and len(s.get("phases", [])) > i else None for s in sums]

            def col(path: str, worst: str = "max", ph: list = ph) -> str:
                vals = []
                for p in ph:
                    node: Any = p
                    for part in path.split("."):
                        node = node.get(part) if isinstance(node, dict) else None
                    vals.append(node)
                return _cell(vals, worst)

            lines.append(f"| {label} | {name} | {col('uncompensated.points_px')} | {col('point_residual_ratio')} | "
                         f"{col('residual_ratio')} | {col('peak.shear')} ({col('uncompensated.shear')}) | "
                         f"{col('peak.aspect')} ({col('uncompensated.aspect')}) | {col('return_time_rel_s')} |")
    return "\n".join(lines)


def residual_figure(groups: Sequence[tuple[str, list[dict], list[dict | None]]], title: str, path: Path) -> bool:
    """Bars: each parameter set's point residual ratio per motion phase (mean, std as error bar)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = next((s for _, _, sums in groups for s in sums if s), None)
    if first is None:
        return False
    names = [p["name"] for p in first.get("phases", []) if p["name"] != "rest"]
    fig, ax = plt.subplots(figsize=(max(6.0, 1.2 * len(groups) * max(1, len(names)) / 2), 3.6))
    width = 0.8 / max(1, len(groups))
    for gi, (label, _, sums) in enumerate(groups):
        means, stds = [], []
        for i in range(1, len(names) + 1):
            vals = [s["phases"][i].get("point_residual_ratio") for s in sums
                    if s and len(s.get("phases", [])) > i]
            vals = [v for v in vals if isinstance(v, (int, float))]
            means.append(np.mean(vals) if vals else np.nan)
            stds.append(np.std(vals) if vals else 0.0)
        x = np.arange(len(names)) + gi * width
        ax.bar(x, means, width, yerr=stds, label=label)
    ax.axhline(1.0, color="k", lw=0.8, ls="--")
    ax.set_xticks(np.arange(len(names)) + 0.4 - width / 2, [n.split(":")[0] for n in names])
    ax.set_ylabel("peak point error / uncompensated")
    ax.set_title(title, fontsize=9)
    ax.set_yscale("log")
    ax.legend(fontsize=6)
    fig.tight_layout()
    with atomic_path(path) as temp:  # a reader never sees half a PNG
        fig.savefig(temp, dpi=110)
    plt.close(fig)
    return True


#: (summary field of each phase's end, axis label, y scale) of the adaptation figure's panels
ADAPTATION_PANELS = (
    ("J_a_rel_error", "‖Ĵ_a − J_a‖ / ‖J_a‖", "log"),
    ("lambda_row_ratio", "‖Ĵ_a λ row‖ / ‖J_a λ row‖", "log"),
    ("gain_eig_end", "min Re eig(J_a Ĵ_a⁺)", "symlog"),
)


def adaptation_figure(groups: Sequence[tuple[str, list[dict], list[dict | None]]], path: Path) -> bool:
    """How Ĵ approaches J over the run, from the log's truth: per parameter set, at the end of
    each phase (its ``end_s``), ‖Ĵ_a − J_a‖/‖J_a‖, the λ row's scale and the smallest real part
    of the effective-gain eigenvalues (1 = the nominal loop, ≤ 0 = a direction that does not
    converge); mean over seeds, the band ± one std."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    first = next((s for _, _, sums in groups for s in sums if s), None)
    if first is None:
        return False
    ends = [float(p.get("end_s", np.nan)) for p in first.get("phases", [])]
    order = np.argsort(ends)
    fig, axes = plt.subplots(1, len(ADAPTATION_PANELS), figsize=(13.0, 3.6))
    for ax, (field_name, ylabel, scale) in zip(axes, ADAPTATION_PANELS):
        for label, _, sums in groups:
            rows = []
            for s in sums:
                if not s or len(s.get("phases", [])) != len(ends):
                    continue
                vals = []
                for p in s["phases"]:
                    v = p.get(field_name)
                    v = min(v) if isinstance(v, list) and v else v  # gain_eig_end: all of them, sorted
                    vals.append(float(v) if isinstance(v, (int, float)) else np.nan)
                rows.append(vals)
            if not rows:
                continue
            arr = np.asarray(rows)[:, order]
            t = np.asarray(ends)[order]
            mean, std = np.nanmean(arr, axis=0), np.nanstd(arr, axis=0)
            (line,) = ax.plot(t, mean, marker="o", ms=3, label=label)
            ax.fill_between(t, mean - std, mean + std, color=line.get_color(), alpha=0.15, lw=0)
        ax.set_xlabel("phase end [s]")
        ax.set_ylabel(ylabel)
        ax.set_yscale(scale)
        if field_name in ("gain_eig_end", "lambda_row_ratio"):  # 1: Ĵ right in that respect
            ax.axhline(1.0, color="k", lw=0.8, ls="--")
    axes[0].legend(fontsize=6)
    fig.suptitle("4. Adaptation: how Ĵ approaches J (the log's truth), at each phase's end; "
                 "mean over seeds, band ± std", fontsize=9)
    fig.tight_layout()
    with atomic_path(path) as temp:  # a reader never sees half a PNG
        fig.savefig(temp, dpi=110)
    plt.close(fig)
    return True


def expectation_lines(the_plan: Any, index: dict, batch_dir: Path) -> str:
    """The sweep file's expectations judged on these runs (the sweep as it is now, so an edited
    expectation is judged without re-running): how many hold, and each that fails."""
    from avs_cli.experiment import expect

    rows = {r["run_id"]: r for r in index["rows"]}
    held = total = 0
    failing: list[str] = []

    def count(rec: dict, where: str) -> None:
        nonlocal held, total
        total += 1
        held += bool(rec["pass"])
        if not rec["pass"]:
            failing.append(f"`{rec['expect']}` ({where}: {rec['value']})")

    for target in the_plan.targets:
        by_group: dict[str, list[dict | None]] = {}
        labels: dict[str, str] = {}
        for run in target.runs:
            row = rows.get(run.run_id)
            summary = None
            if row is not None and row.get("run_dir"):
                p = batch_dir / row["run_dir"] / "summary.json"
                if p.is_file():
                    summary = json.loads(p.read_text())
                    summary["verdict"] = row.get("verdict")
            by_group.setdefault(run.group, []).append(summary)
            labels[run.group] = run.label or run.base
            for rec in expect.evaluate(run.expectations, summary, target.keys[run.group]):
                count(rec, f"{run.label or run.base}, seed {run.seed}")
        for group, summaries in by_group.items():  # aggregates over each parameter set's seeds
            for rec in expect.evaluate_aggregates(target.aggregates.get(group, ()), summaries, target.keys[group]):
                count(rec, f"{labels[group]}, {len(summaries)} seeds")
    if not total:
        return ""
    text = f"Expectations of the sweep file, judged on these runs: **{held} of {total} hold**."
    if failing:
        text += " Failing: " + "; ".join(failing[:20]) + (" …" if len(failing) > 20 else "") + "."
    return text


def page(sections: Sequence[tuple[str, str, str, list, str]], reduced: bool, command: str,
         findings: str = "") -> str:
    lines = ["# The study of issue 12: the paper's claim tested the way a reviewer would", ""]
    if reduced:
        lines += ["> **REDUCED RUN.** These numbers come from `avs study --reduced`: "
                  f"{REDUCED_DEFAULT_SEEDS} seed per parameter set "
                  f"({REDUCED_SEEDS.get('statistics')} for the statistics), "
                  f"160x160 images and every time multiplied by {REDUCED_TIME_SCALE} (the target moves "
                  f"{1 / REDUCED_TIME_SCALE:g} times as fast). A first look, not the study; the full study is "
                  "`avs study` (every seed, 512x512, the paths as written).", ""]
    lines += [f"Made by `{command}` from the sweeps in `scenarios/study/`. Cells: mean ± std over seeds "
              "(the worst seed in brackets); one number when there is one run. Definitions: "
              "`avs_cli/experiment/study_metrics.py`; the point residual ratio is the peak point error over "
              "the peak displacement the view would have had with the arm still (0 perfect, 1 = the arm did "
              "nothing); min Re eig(J Ĵ⁺) ≤ 0 is a loop direction that does not converge (the minimum over every "
              "tick, so one bad tick shows). Images from each scenario's `camera.renderer`. The simulation is "
              "deterministic: seeds differ only by the camera's noise (`camera.noise_std`, which each sweep "
              "sets), so a set without noise is its seeds' identical copies.", ""]
    if findings:
        lines += [findings, ""]
    for title, blurb, table, figure, extra in sections:
        if title.startswith("7."):
            lines += [CHECKS_SECTION, ""]
        lines += [f"## {title}", "", blurb, "", table, ""]
        if extra:
            lines += [extra, ""]
        if figure:
            lines += [f"![{title}]({figure})", ""]
    return "\n".join(lines)


def make_study_page(study_dir: Path, out_dir: Path, executor: Any = None, reduced: bool = False,
                    reuse: bool = False, command: str = "avs study", root: Path = Path("."),
                    only: Sequence[str] = (), on_finish: Callable[[dict, object], None] | None = None) -> Path:
    """Run each section's sweep into ``out_dir/runs/<stem>`` (unless ``reuse``) and write
    ``out_dir/README.md`` with its tables, figures and the fingerprint footer."""
    from avs_cli.experiment.batch import run_batch
    from avs_cli.experiment.fingerprint import footer, stamp
    from avs_cli.experiment.sweep import plan

    stems = [s for s, _, _ in SECTIONS if not only or s in only]
    inputs: set[Path] = set()
    built = []
    by_stem: dict[str, list] = {}  # the sections' groups, which the findings read
    batch_dirs: list[Path] = []  # the batches the page is made from: their code is its fingerprint
    for stem, title, blurb in SECTIONS:
        if stem not in stems:
            continue
        sweep = Path(study_dir) / f"{stem}.yaml"
        if not sweep.is_file():
            raise ScenarioError(f"{sweep}: no such sweep file (the study's sweeps live in {study_dir})")
        the_plan = plan([sweep])
        for r in the_plan.runs:
            inputs.update({Path(r.source).resolve(), Path(r.base).resolve()})
        if reduced:
            the_plan = reduce_plan(the_plan, lambda t, s=stem: s)
        runs = out_dir / RUNS_DIR / stem
        batch_dirs.append(runs)
        if not (reuse and (runs / "index.json").exists()):
            if executor is None:
                raise ScenarioError("avs study needs an executor to run the sweeps (or --reuse)")
            if runs.exists():
                if not any((runs / name).exists() for name in ("index.json", "runs.jsonl")):
                    raise OutputError(f"{runs} exists and is not an avs batch folder; not replacing it")
                shutil.rmtree(runs)  # the section's previous batch, which avs study wrote
            run_batch(the_plan, runs, executor, command=command, figures=False, keep_logs=False,
                      on_finish=on_finish)
        index = json.loads((runs / "index.json").read_text())
        groups = by_stem[stem] = _groups(index, runs)
        out_dir.mkdir(parents=True, exist_ok=True)
        figure = f"{stem}.png" if residual_figure(groups, title, out_dir / f"{stem}.png") else ""
        extra = phase_table(groups) if stem in ("central", "baselines") else ""
        if stem == "adaptation" and adaptation_figure(groups, out_dir / ADAPTATION_FIGURE):
            extra = (f"![4. Adaptation: how Ĵ approaches J]({ADAPTATION_FIGURE})")
        judged = expectation_lines(the_plan, index, runs)
        extra = "\n\n".join(x for x in (judged, extra) if x)
        built.append((title, blurb, section_table(groups), figure, extra))
    try:
        rel = sorted(p.relative_to(Path(root).resolve()) for p in inputs)
    except ValueError:
        raise ScenarioError("run avs study from the repository root "
                            "(the page names its inputs relative to it)") from None
    path = out_dir / "README.md"
    made_by = command + (" --reduced" if reduced else "")
    data = findings_json(by_stem)
    write_atomic(out_dir / FINDINGS_JSON, json.dumps(data, indent=1, ensure_ascii=False) + "\n")
    write_atomic(path, page(built, reduced, made_by, findings_section(data))
                 + footer(stamp(rel, Path(root), made_by, batches=batch_dirs)))
    return path
