"""``avs batch``: a plan of runs (``sweep.plan``) through one executor, into a results index.

The batch folder (``--out``, default ``results/batch-<time>``)::

    batch.json      the plan: every run's id, parameter set, overrides, seed, spec hash
    runs.jsonl      one line per finished run, appended and fsynced as it finishes (the record a
                    killed batch keeps, and what ``--resume`` reads)
    index.json      rows (one per run), aggregates over seeds, aggregate expectations, totals
    index.csv       the rows, flat (one column per key metric)
    index.md        the same as tables, for a reader
    figures/        each key metric against each swept parameter, error bars over seeds
    runs/<run id>/  each run's scenario.yaml, summary.json, log and figures

``index.*`` are rewritten atomically after every finished run, so a killed batch keeps an
index of what finished. A row's ``status`` is the executor's (completed / failed / timeout /
crashed); a completed run's ``verdict`` is avs compare's (tracked, sluggish, oscillating, lost
track, diverged): a diverging or crashing run is a result, and the others go on.

Exit status (the CLI's): 0 when every expectation holds and every run completed; 1 when an
expectation fails or a run failed, timed out or crashed; 130 when interrupted (what finished
is kept; ``--resume`` runs the rest).
"""

from __future__ import annotations

import contextlib
import csv
import fcntl
import io
import json
import math
import os
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any
from xml.sax.saxutils import quoteattr

from avs_cli import __version__
from avs_cli.errors import OutputError
from avs_cli.experiment import expect
from avs_cli.experiment.executor import Executor, RunOutcome, RunSpec, side_by_side
from avs_cli.experiment.fingerprint import made_with
from avs_cli.experiment.sweep import Plan, PlannedRun, Target
from avs_cli.logio.safe_io import atomic_path, output_error, write_atomic

#: the metrics every index row carries (expect metric names; see avs_cli.experiment.expect)
KEY_METRICS = (
    "all.peak_point_error_px",
    "all.peak.d_x",
    "all.peak.d_y",
    "all.peak.lambda",
    "all.peak.phi",
    "all.return_time_s",
    "all.commands_clipped",
    "all.tracker_losses",
    "all.estimate_growth",
    "final.points_px",
)
#: the metrics plotted against each swept parameter
FIGURE_METRICS = ("all.peak_point_error_px", "all.commands_clipped", "all.tracker_losses")
RUNS_DIR = "runs"
PLAN_FILE = "batch.json"
LOG_FILE = "runs.jsonl"
LOCK_FILE = ".avs-batch.lock"
FINISHED = ("completed", "failed", "timeout", "crashed")


@dataclass
class Counts:
    """What the progress display shows."""

    total: int
    done: int = 0
    failed: int = 0      # a run that did not complete, or completed with an expectation failing
    running: int = 0
    skipped: int = 0     # already done (--resume)
    started_at: float = field(default_factory=time.monotonic)

    def eta_s(self) -> float | None:
        fresh = self.done - self.skipped
        if fresh <= 0:
            return None
        per_run = (time.monotonic() - self.started_at) / fresh
        return per_run * (self.total - self.done)


@dataclass(frozen=True)
class BatchResult:
    out_dir: Path
    rows: list[dict]
    index: dict
    interrupted: bool

    @property
    def failed(self) -> bool:
        return bool(self.index["totals"]["failed_runs"] or self.index["totals"]["failed_expectations"])


# ---- one row per run ----------------------------------------------------------------------


def _finite(value: Any) -> Any:
    return None if isinstance(value, float) and not math.isfinite(value) else value


def row_of(run: PlannedRun, target: Target, outcome: RunOutcome, out_dir: Path) -> dict:
    """A run's index row: what it was, how it ended, its key metrics and expectations."""
    summary = dict(outcome.summary) if outcome.summary is not None else None
    keys = target.keys[run.group]
    if summary is not None:
        summary["verdict"] = outcome.verdict
    records = expect.evaluate(run.expectations, summary, keys)
    run_dir = outcome.run_dir
    log = None
    if run_dir is not None:
        logs = [p for p in ("log.mcap", "log.bag", "log_rosbag2") if (run_dir / p).exists()]
        log = str((run_dir / logs[0]).relative_to(out_dir)) if logs else None
    return {
        "run_id": run.run_id,
        "target": target.name,
        "kind": target.kind,
        "group": run.group,
        "scenario": run.base,
        "label": run.label,
        "overrides": list(run.overrides),
        "params": {k: v for k, v in run.params},
        "seed": run.seed,
        "spec_hash": run.spec_hash,
        "made_with": made_with(),  # the client's code and libraries (Dask workers need the same install)
        "status": outcome.status,
        "verdict": outcome.verdict,
        "outcome": None if summary is None else summary.get("outcome"),
        "error": outcome.error,
        "wall_s": round(outcome.wall_s, 3),
        "metrics": {m: _finite(expect.metric_value(summary, m, keys)) for m in KEY_METRICS},
        # what the target's aggregate expectations read, kept so that aggregating needs no re-reading
        "aggregate_inputs": {e.metric: _finite(expect.metric_value(summary, e.metric, keys))
                             for e in target.aggregates.get(run.group, ())},
        "expectations": records,
        "expectations_pass": expect.all_pass(records),
        "run_dir": None if run_dir is None else str(run_dir.relative_to(out_dir)),
        "log": log,
    }


# ---- aggregates -----------------------------------------------------------------------------


def aggregates(plan: Plan, rows: Sequence[dict]) -> list[dict]:
    """Per parameter set (a run without its seed): each key metric's mean, std, min, max over
    the seeds, and the target's aggregate expectations judged on them."""
    by_group: dict[str, list[dict]] = {}
    for r in rows:
        by_group.setdefault(r["group"], []).append(r)
    out = []
    for target in plan.targets:
        groups = list(dict.fromkeys(run.group for run in target.runs))
        for g in groups:
            members = by_group.get(g, [])
            if not members:
                continue
            stats = {}
            for m in KEY_METRICS:
                vals = [r["metrics"].get(m) for r in members]
                nums = [float(v) for v in vals if isinstance(v, (int, float)) and not isinstance(v, bool)]
                stats[m] = None if not nums else {
                    "mean": sum(nums) / len(nums),
                    "std": expect.aggregate(nums, "std"),
                    "min": min(nums),
                    "max": max(nums),
                    "n": len(nums),
                }
            records = [dict(expect.judge(e, expect.aggregate([r.get("aggregate_inputs", {}).get(e.metric)
                                                              for r in members], e.aggregate or "mean")),
                            runs=len(members))
                       for e in target.aggregates.get(g, ())]
            first = next(run for run in target.runs if run.group == g)
            out.append({
                "target": target.name,
                "group": g,
                "label": first.label,
                "params": {k: v for k, v in first.params},
                "runs": len(members),
                "seeds": sorted(r["seed"] for r in members),
                "verdicts": {v: sum(r["verdict"] == v for r in members)
                             for v in sorted({r["verdict"] for r in members})},
                "metrics": stats,
                "expectations": records,
                "expectations_pass": expect.all_pass(records),
            })
    return out


def totals(rows: Sequence[dict], aggs: Sequence[dict], planned: int) -> dict:
    run_exp = [e for r in rows for e in r["expectations"]]
    agg_exp = [e for a in aggs for e in a["expectations"]]
    return {
        "planned_runs": planned,
        "finished_runs": len(rows),
        "completed_runs": sum(r["status"] == "completed" for r in rows),
        "failed_runs": sum(r["status"] != "completed" for r in rows),
        "expectations": len(run_exp) + len(agg_exp),
        "failed_expectations": sum(not e["pass"] for e in run_exp + agg_exp),
    }


# ---- the index files ------------------------------------------------------------------------


def _cell(v: Any) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.4g}"
    return str(v)


def _exp_cell(records: Sequence[dict]) -> str:
    if not records:
        return "-"
    failed = [r for r in records if not r["pass"]]
    return f"{len(records) - len(failed)}/{len(records)}" + ("" if not failed else " FAIL")


def index_markdown(index: dict) -> str:
    t = index["totals"]
    lines = [
        f"# avs batch {index['batch']}",
        "",
        f"Made by `{index['command']}` (avs {index['avs_version']}); {t['finished_runs']} of "
        f"{t['planned_runs']} runs finished, {t['failed_runs']} did not complete; "
        f"{t['expectations'] - t['failed_expectations']} of {t['expectations']} expectations hold.",
        "",
        "## Runs",
        "",
        "| run | status | verdict | expectations | peak pt px | clipped | lost | wall s |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in index["rows"]:
        m = r["metrics"]
        lines.append(f"| {r['run_id']} | {r['status']}{' (' + r['error'] + ')' if r.get('error') else ''} | "
                     f"{r['verdict']} | {_exp_cell(r['expectations'])} | {_cell(m.get('all.peak_point_error_px'))} | "
                     f"{_cell(m.get('all.commands_clipped'))} | {_cell(m.get('all.tracker_losses'))} | "
                     f"{r['wall_s']:.1f} |")
    failed = [(r["run_id"], e) for r in index["rows"] for e in r["expectations"] if not e["pass"]]
    failed += [(a["group"], e) for a in index["aggregates"] for e in a["expectations"] if not e["pass"]]
    if failed:
        lines += ["", "## Failed expectations", "", "| run / parameter set | expectation | value | margin |",
                  "|---|---|---|---|"]
        lines += [f"| {who} | `{e['expect']}` | {_cell(e['value'])} | {_cell(e['margin'])} |" for who, e in failed]
    multi = [a for a in index["aggregates"] if a["runs"] > 1]
    if multi:
        lines += ["", "## Over seeds (mean ± std [min, max])", "",
                  "| parameter set | runs | verdicts | peak pt px | clipped | expectations |",
                  "|---|---|---|---|---|---|"]
        def ms(a: dict, metric: str) -> str:
            s = a["metrics"].get(metric)
            return "-" if not s else f"{s['mean']:.3g} ± {s['std']:.2g} [{s['min']:.3g}, {s['max']:.3g}]"

        for a in multi:
            verdicts = ", ".join(f"{k} {v}" for k, v in a["verdicts"].items())
            lines.append(f"| {a['group']} | {a['runs']} | {verdicts} | {ms(a, 'all.peak_point_error_px')} | "
                         f"{ms(a, 'all.commands_clipped')} | {_exp_cell(a['expectations'])} |")
    if index.get("figures"):
        lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in index["figures"]]
    if index.get("skipped"):
        lines += ["", "Skipped (neither a scenario nor a sweep): " + ", ".join(f"`{s}`" for s in index["skipped"])]
    return "\n".join(lines) + "\n"


def index_csv(rows: Sequence[dict]) -> str:
    buffer = io.StringIO()
    columns = ["run_id", "target", "group", "label", "seed", "status", "verdict", "expectations_pass",
               "expectations_failed", *KEY_METRICS, "wall_s", "run_dir", "log", "error", "overrides"]
    writer = csv.DictWriter(buffer, fieldnames=columns)
    writer.writeheader()
    for r in rows:
        flat = {c: r.get(c) for c in columns if c in r}
        flat.update({m: r["metrics"].get(m) for m in KEY_METRICS})
        flat["expectations_failed"] = sum(not e["pass"] for e in r["expectations"])
        flat["overrides"] = "; ".join(r["overrides"])
        writer.writerow(flat)
    return buffer.getvalue()


def _expectation_case(cls: str, owner: str, e: dict, detail: str, counts: list[int]) -> str:
    """One expectation (of a run or of an aggregate over seeds) as a JUnit test case, counted
    in ``counts`` [tests, failures, errors]; ``detail`` follows the expectation in the message."""
    counts[0] += 1
    counts[1] += 0 if e["pass"] else 1
    fail = "" if e["pass"] else f"<failure message={quoteattr(e['expect'] + detail)}/>"
    return f'    <testcase classname={cls} name={quoteattr(owner + ": " + e["expect"])} time="0">{fail}</testcase>'


def junit_xml(index: dict) -> str:
    """JUnit XML: one test case per run (an error when it did not complete) and one per
    expectation (a failure with the value), one per aggregate expectation; one suite per target."""
    suites = []
    by_target: dict[str, list[str]] = {}
    counts: dict[str, list[int]] = {}
    for r in index["rows"]:
        cases = by_target.setdefault(r["target"], [])
        c = counts.setdefault(r["target"], [0, 0, 0])
        name = quoteattr(r["run_id"])
        cls = quoteattr(f"avs.{r['target']}")
        body = ""
        if r["status"] != "completed":
            text = f"{r['status']}: {r.get('error') or ''}"
            body = f"<error message={quoteattr(text)}/>"
            c[2] += 1
        cases.append(f'    <testcase classname={cls} name={name} time="{r["wall_s"]:.3f}">{body}</testcase>')
        c[0] += 1
        for e in r["expectations"]:
            cases.append(_expectation_case(cls, r["run_id"], e, f": value {_cell(e['value'])}, "
                                                                 f"margin {_cell(e['margin'])}", c))
    for a in index["aggregates"]:
        cases = by_target.setdefault(a["target"], [])
        c = counts.setdefault(a["target"], [0, 0, 0])
        cls = quoteattr(f"avs.{a['target']}")
        for e in a["expectations"]:
            cases.append(_expectation_case(cls, a["group"], e, f" over {e['runs']} runs: value {_cell(e['value'])}", c))
    for target, cases in by_target.items():
        n, f, err = counts[target]
        suites.append(f"  <testsuite name={quoteattr(target)} tests=\"{n}\" failures=\"{f}\" errors=\"{err}\">\n"
                      + "\n".join(cases) + "\n  </testsuite>")
    head = '<?xml version="1.0" encoding="UTF-8"?>\n<testsuites name="avs batch">\n'
    return head + "\n".join(suites) + "\n</testsuites>\n"


# ---- figures --------------------------------------------------------------------------------


@dataclass(frozen=True)
class SweepFigure:
    """One figure of :func:`sweep_figures`, as plain data (drawn in another process)."""

    name: str  # its path in the batch folder
    title: str
    key: str  # the swept parameter on the x axis
    log_x: bool
    # per line: (label, {metric: (x values, means, stds)})
    lines: tuple[tuple[str, dict[str, tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]]]], ...]


def figure_plan(plan: Plan, aggs: Sequence[dict]) -> list[SweepFigure]:
    """For each sweep and each numeric swept parameter: the key metrics against it, mean ± std
    over seeds (error bars), one line per combination of the other swept parameters. Zipped
    parameters move together: one figure, against the first numeric one of them."""
    made = []
    for target in plan.targets:
        mine = [a for a in aggs if a["target"] == target.name]
        drawn_zip = False
        for key in target.swept:
            points = [a for a in mine if isinstance(a["params"].get(key), (int, float))
                      and not isinstance(a["params"].get(key), bool)]
            if len({a["params"][key] for a in points}) < 2 or (key in target.zipped and drawn_zip):
                continue
            paired = target.zipped if key in target.zipped else (key,)
            drawn_zip = drawn_zip or key in target.zipped
            groups: dict[str, list[dict]] = {}
            for a in points:
                rest = " ".join(f"{k.split('.')[-1]}={v}" for k, v in a["params"].items() if k not in paired)
                variant = a["label"].split(" ")[0] if a["label"] and "=" not in a["label"].split(" ")[0] else ""
                groups.setdefault(" ".join(p for p in (variant, rest) if p) or "all", []).append(a)
            lines = []
            for label, members in sorted(groups.items()):
                members = sorted(members, key=lambda m: m["params"][key])
                series = {}
                for metric in FIGURE_METRICS:
                    have = [m for m in members if m["metrics"].get(metric)]
                    series[metric] = (tuple(m["params"][key] for m in have),
                                      tuple(m["metrics"][metric]["mean"] for m in have),
                                      tuple(m["metrics"][metric]["std"] or 0.0 for m in have))
                lines.append((label, series))
            xs = [m["params"][key] for m in points]
            seeds = max((a["runs"] for a in points), default=1)
            made.append(SweepFigure(
                name=f"figures/{target.name}-{key.replace('[', '').replace(']', '').replace('.', '_')}.png",
                title=f"{target.name}: key metrics against {key}"
                      + (f" (with {', '.join(k for k in paired if k != key)})" if len(paired) > 1 else "")
                      + f" (mean ± std over {seeds} seed(s) per point)",
                key=key, log_x=all(v > 0 for v in xs) and max(xs) / min(xs) >= 30,
                lines=tuple(lines)))
    return made


def draw_sweep_figure(figure: SweepFigure, out_dir: Path) -> str:
    """Draw ``figure`` into ``out_dir`` (its PNG written whole or not at all); its name."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, len(FIGURE_METRICS), figsize=(4.0 * len(FIGURE_METRICS), 3.2), squeeze=False)
    for ax, metric in zip(axes[0], FIGURE_METRICS, strict=True):
        for j, (label, series) in enumerate(figure.lines):
            x, y, e = series[metric]
            if x:
                ax.errorbar(x, y, yerr=e, marker="o", ms=4, capsize=3, lw=1.0, color=f"C{j % 10}", label=label)
        ax.set_xlabel(figure.key)
        ax.set_title(metric, fontsize=9)
        ax.grid(alpha=0.3)
        if figure.log_x:
            ax.set_xscale("log")
    if len(figure.lines) > 1:
        axes[0, 0].legend(fontsize=7)
    fig.suptitle(figure.title, fontsize=10)
    # fixed margins, not tight_layout: its extra pass over every text doubles the drawing time
    fig.subplots_adjust(left=0.05, right=0.99, bottom=0.16, top=0.84, wspace=0.25)
    (out_dir / "figures").mkdir(exist_ok=True)
    with atomic_path(out_dir / figure.name) as temp:
        fig.savefig(temp, dpi=80)
    plt.close(fig)
    return figure.name


def sweep_figures(plan: Plan, aggs: Sequence[dict], out_dir: Path) -> list[str]:
    """The batch's figures (:func:`figure_plan`), drawn side by side in processes forked from
    the workers' server, which has matplotlib imported already (``executor.side_by_side``):
    the client neither imports it (~0.7 s) nor draws one figure after another (~0.5 s each)."""
    return side_by_side(draw_sweep_figure, [(f, out_dir) for f in figure_plan(plan, aggs)])


# ---- the batch ------------------------------------------------------------------------------


def _plan_record(plan: Plan, command: str) -> dict:
    from avs_cli.experiment.fingerprint import code_hash

    return {
        "avs_version": __version__,
        # the code the runs are made with: a page built from this batch is stamped with it
        "code_sha256": code_hash(),
        "command": command,
        "targets": [{"name": t.name, "kind": t.kind, "path": str(t.path), "runs": len(t.runs)} for t in plan.targets],
        "skipped": list(plan.skipped),
        "runs": [{"run_id": r.run_id, "group": r.group, "overrides": list(r.overrides), "seed": r.seed,
                  "spec_hash": r.spec_hash} for r in plan.runs],
    }


def _read_finished(out_dir: Path) -> dict[str, dict]:
    """The rows a previous (maybe killed) batch appended; a cut last line is ignored."""
    rows: dict[str, dict] = {}
    try:
        text = (out_dir / LOG_FILE).read_text()
    except FileNotFoundError:
        return rows
    for line in text.splitlines():
        try:
            row = json.loads(line)
        except ValueError:
            continue
        if isinstance(row, dict) and "run_id" in row:
            rows[row["run_id"]] = row
    return rows


def _append(out_dir: Path, row: dict) -> None:
    fd = os.open(out_dir / LOG_FILE, os.O_WRONLY | os.O_CREAT | os.O_APPEND | os.O_NOFOLLOW, 0o644)
    try:
        os.write(fd, (json.dumps(row, allow_nan=False) + "\n").encode())
        os.fsync(fd)
    finally:
        os.close(fd)


def _write_index(plan: Plan, rows_by_id: dict[str, dict], out_dir: Path, command: str, batch: str,
                 figures: Sequence[str] = (), interrupted: bool = False) -> dict:
    order = {r.run_id: i for i, r in enumerate(plan.runs)}
    rows = sorted(rows_by_id.values(), key=lambda r: order.get(r["run_id"], 1 << 30))
    aggs = aggregates(plan, rows)
    index = {
        "batch": batch,
        "command": command,
        "avs_version": __version__,
        "interrupted": interrupted,
        "totals": totals(rows, aggs, len(plan.runs)),
        "rows": rows,
        "aggregates": aggs,
        "figures": list(figures),
        "skipped": list(plan.skipped),
        "key_metrics": list(KEY_METRICS),
    }
    write_atomic(out_dir / "index.json", json.dumps(index, indent=1, allow_nan=False) + "\n")
    write_atomic(out_dir / "index.csv", index_csv(rows))
    write_atomic(out_dir / "index.md", index_markdown(index))
    return index


class BatchBusy(OutputError):
    """Another avs batch is writing into the folder."""


def check_folder(out_dir: Path, resume: bool) -> None:
    """Refuse an unusable batch folder before anything starts (OutputError, one line)."""
    if out_dir.is_symlink() or (out_dir.exists() and not out_dir.is_dir()):
        raise OutputError(f"{out_dir} is not a folder; choose another --out")
    if out_dir.exists() and any(out_dir.iterdir()):
        if not resume:
            raise OutputError(f"{out_dir} exists and is not empty; choose another --out, or --resume to "
                              "continue the batch that made it")
        if not (out_dir / PLAN_FILE).exists():
            raise OutputError(f"{out_dir}: not a batch folder (no {PLAN_FILE}); --resume needs the --out of an "
                              "earlier avs batch")


@contextlib.contextmanager
def batch_folder(out_dir: Path, resume: bool) -> Iterator[Path]:
    """The batch folder, created fresh (an existing non-empty folder is refused: the batch never
    deletes what it did not write) or, with ``resume``, an earlier batch's; locked while the
    batch runs, so two batches cannot share it."""
    check_folder(out_dir, resume)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
        fd = os.open(out_dir / LOCK_FILE, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | os.O_CLOEXEC, 0o644)
    except OSError as error:
        raise output_error(out_dir, error) from error
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise BatchBusy(f"{out_dir}: another avs batch is writing into this folder; wait for it or "
                            "choose another --out") from None
        (out_dir / RUNS_DIR).mkdir(exist_ok=True)
        yield out_dir
    finally:
        os.close(fd)


def finished_rows(out_dir: Path, plan: Plan) -> dict[str, dict]:
    """The rows of an earlier batch in ``out_dir`` that still match the plan: same run id and
    spec hash, made by today's code in today's environment (``fingerprint.made_with``: a row
    of other code or other library versions is run again, so that a resumed batch does not mix
    them), completed, its summary still there. The rest is run again."""
    wanted = {r.run_id: r.spec_hash for r in plan.runs}
    now = made_with()
    done = {}
    for run_id, row in _read_finished(out_dir).items():
        if wanted.get(run_id) == row.get("spec_hash") and row.get("made_with") == now and (
                row.get("status") == "completed") and (
                row.get("run_dir") and (out_dir / row["run_dir"] / "summary.json").is_file()):
            done[run_id] = row
    return done


def run_batch(
    plan: Plan,
    out_dir: Path,
    executor: Executor,
    *,
    command: str = "avs batch",
    resume: bool = False,
    force: bool = False,
    timeout_s: float | None = None,
    figures: bool = True,
    keep_logs: bool = True,
    junit: Path | None = None,
    on_start: Callable[[str, Counts], None] | None = None,
    on_finish: Callable[[dict, Counts], None] | None = None,
) -> BatchResult:
    """Run the plan through ``executor`` into ``out_dir`` (see the module docstring)."""
    with batch_folder(out_dir, resume):
        done = finished_rows(out_dir, plan) if resume else {}
        write_atomic(out_dir / PLAN_FILE, json.dumps(_plan_record(plan, command), indent=1) + "\n")
        by_id = {r.run_id: (r, t) for t in plan.targets for r in t.runs}
        rows: dict[str, dict] = dict(done)
        todo = [r for r in plan.runs if r.run_id not in done]
        counts = Counts(total=len(plan.runs), done=len(done), skipped=len(done))
        specs = [RunSpec(run_id=r.run_id, scenario=r.scenario, source=f"{r.source} [{r.label or r.base}]",
                         figures=figures, keep_log=keep_logs) for r in todo]
        batch = out_dir.name
        _write_index(plan, rows, out_dir, command, batch)
        interrupted = False

        def started(run_id: str) -> None:
            counts.running += 1
            if on_start is not None:
                on_start(run_id, counts)

        try:
            for outcome in executor.map(specs, out_dir / RUNS_DIR, timeout_s=timeout_s, on_start=started):
                run, target = by_id[outcome.run_id]
                row = row_of(run, target, outcome, out_dir)
                _append(out_dir, row)
                rows[run.run_id] = row
                counts.done += 1
                counts.running = max(0, counts.running - 1)
                counts.failed += row["status"] != "completed" or row["expectations_pass"] is False
                _write_index(plan, rows, out_dir, command, batch)
                if on_finish is not None:
                    on_finish(row, counts)
        except KeyboardInterrupt:
            interrupted = True
        return _finish(plan, rows, out_dir, command, batch, figures, interrupted, junit)


def _finish(plan: Plan, rows: dict[str, dict], out_dir: Path, command: str, batch: str, figures: bool,
            interrupted: bool, junit: Path | None) -> BatchResult:
    made: list[str] = []
    if figures and not interrupted:
        made = sweep_figures(plan, aggregates(plan, list(rows.values())), out_dir)
    index = _write_index(plan, rows, out_dir, command, batch, made, interrupted)
    if junit is not None:
        write_atomic(junit, junit_xml(index))
    return BatchResult(out_dir, index["rows"], index, interrupted)
