"""``avs compare``: one scenario under several gain sets, side by side.

Closed loop (default): each gain set re-simulates the same scenario and seed in its own worker
process (``run_scenario``, through the executor of :mod:`avs_cli.experiment.executor`: local
processes or a Dask cluster), so the answer is "what would have happened". ``--offline LOG``
instead re-runs the log's recorded images (``reprocess_many``): open loop, "what these gains
would have commanded at the recorded views"; every output says so.

A gain set is a list of ``--set`` overrides plus a label: a YAML file (a mapping of key paths to
values, optional ``label``) or one point of ``--grid`` products. Every gain set is validated
before any run starts (bad input is one error line); a run that raises or diverges is a result
(verdict ``diverged``, its error recorded), never a crash of the comparison.

Verdicts (closed loop), the first rule that applies:

- *diverged*: the run raised, stopped early (``outcome`` not ``completed``), its estimate
  diverged (summary ``estimate_diverging``: ‖Ĵ‖ grew more than 100-fold or a command was not
  finite), or the divergence monitor stopped the arm (summary ``safe_stop.stopped``: the loop
  was lost and held still, not tracking);
- *lost track*: the tracker lost a template at some tick (summary ``tracker_lost_any``);
- *oscillating*: in some phase, some feature error (d_x, d_y, λ-1, φ) swings beyond its
  tolerance with alternating sign at least ``OSCILLATION_REVERSALS`` times (a there-and-back
  motion followed smoothly gives one or two reversals);
- *sluggish*: some phase does not end with the view back within the tolerances (summary
  ``back`` false);
- *tracked*: otherwise.

Open loop (``--offline``) there is no closed-loop verdict: *diverged* when the re-run failed or
a counterfactual command was not finite or exceeded ``DIVERGED_COMMAND``, else *open loop*.
"""

from __future__ import annotations

import contextlib
import csv
import io
import itertools
import json
import os
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from avs_cli.errors import ScenarioError
from avs_cli.experiment.executor import (
    AffineSeries,
    Executor,
    LocalExecutor,
    RunOutcome,
    RunSpec,
    side_by_side,
)
from avs_cli.experiment.metrics import FEATURES, phases
from avs_cli.experiment.reprocess import (
    DIVERGED_COMMAND,
    OPEN_LOOP,
    command_differences,
    reprocess_many,
)
from avs_cli.experiment.scenario import (
    Scenario,
    apply_override,
    load_raw,
    scenario_from_mapping,
)
from avs_cli.experiment.verdicts import (  # noqa: F401  (re-exported)
    OSCILLATION_REVERSALS,
    VERDICTS,
    oscillation,
    reversals,
    verdict,
)
from avs_cli.logio.safe_io import check_apart, create_run_folder, write_atomic

OPEN_LOOP_VERDICT = "open loop"
_GRID_RE = re.compile(r"^\s*([^=]+?)\s*=(.*)$", re.DOTALL)


@dataclass(frozen=True)
class GainSet:
    """One gain set: a label and its ``--set`` overrides (``key.path=value``, YAML value)."""

    label: str
    overrides: tuple[str, ...]


def load_gain_file(path: Path) -> GainSet:
    """A gain file: a YAML mapping of key paths to values, e.g. ``controller.K_a: [...]``,
    plus an optional ``label`` (default: the file's stem)."""
    raw = load_raw(Path(path), "gain")
    label = str(raw.pop("label", Path(path).stem))
    if not raw:
        raise ScenarioError(f"{path}: a gain file maps key paths to values; it has none")
    return GainSet(label, tuple(f"{key}={json.dumps(value)}" for key, value in raw.items()))


def _split_values(text: str) -> list[str]:
    """Split at commas outside brackets/braces, so list values survive."""
    parts, depth, current = [], 0, ""
    for ch in text:
        depth += ch in "[{"
        depth -= ch in "]}"
        if ch == "," and depth == 0:
            parts.append(current.strip())
            current = ""
        else:
            current += ch
    parts.append(current.strip())
    return parts


def parse_grid(spec: str) -> tuple[str, list[str]]:
    """``'controller.K_a[0]=0.01,0.03,0.1'`` → (key, values)."""
    match = _GRID_RE.match(spec)
    values = _split_values(match.group(2)) if match else []
    if not match or not all(values):
        raise ScenarioError(f"--grid {spec!r}: expected KEY.PATH=V1,V2,..., e.g. 'controller.K_a[0]=0.01,0.03,0.1'")
    return match.group(1), values


def grid_gain_sets(specs: Sequence[str]) -> list[GainSet]:
    """The product of every ``--grid`` axis, one gain set per combination."""
    axes = [parse_grid(s) for s in specs]
    sets = []
    for combo in itertools.product(*(values for _, values in axes)):
        overrides = tuple(f"{key}={value}" for (key, _), value in zip(axes, combo))
        label = " ".join(f"{key.split('.')[-1]}={value}" for (key, _), value in zip(axes, combo))
        sets.append(GainSet(label, overrides))
    return sets


def _mappings(scenario_path: Path, base: Sequence[str], gain_sets: Sequence[GainSet]) -> list[tuple[dict, str]]:
    """Every gain set's raw scenario mapping (overrides applied) and its source for messages."""
    if not gain_sets:
        raise ScenarioError("no gain sets: give --gains FILE ... or --grid KEY=V1,V2")
    labels = [g.label for g in gain_sets]
    if len(set(labels)) != len(labels):
        raise ScenarioError(f"gain set labels must be unique, got {labels}")
    raw = load_raw(scenario_path)
    out = []
    for g in gain_sets:
        mapping = json.loads(json.dumps(raw))  # a deep copy of plain YAML data
        for assignment in (*base, *g.overrides):
            apply_override(mapping, assignment)
        out.append((mapping, f"{scenario_path} [{g.label}]"))
    return out


def validate(scenario_path: Path, base: Sequence[str], gain_sets: Sequence[GainSet]) -> list[Scenario]:
    """Every gain set's scenario, validated before any run starts (ScenarioError on bad input)."""
    return [scenario_from_mapping(mapping, source) for mapping, source in _mappings(scenario_path, base, gain_sets)]


def run_specs(scenario_path: Path, gain_sets: Sequence[GainSet], base: Sequence[str] = ()) -> list[RunSpec]:
    """One executor run spec per gain set, every one validated before any run starts; the run
    folder of set i is ``NN-<label>``."""
    return [spec for spec, _ in _planned(scenario_path, gain_sets, base)]


def _planned(scenario_path: Path, gain_sets: Sequence[GainSet],
             base: Sequence[str]) -> list[tuple[RunSpec, Scenario]]:
    """:func:`run_specs`, each with the scenario its validation made."""
    return [(RunSpec(_slug(i, g.label), mapping, source, series=True), scenario_from_mapping(mapping, source))
            for i, (g, (mapping, source)) in enumerate(zip(gain_sets, _mappings(scenario_path, base, gain_sets)))]


# ---- closed-loop runs, through the executor ----------------------------------------------


@dataclass
class CompareRow:
    """One gain set's result."""

    label: str
    overrides: tuple[str, ...]
    verdict: str
    out_dir: Path | None
    summary: dict | None = None
    error: str | None = None
    #: closed loop: the run's affine features over time (the overlay) and its oscillation count
    series: AffineSeries | None = field(default=None, repr=False)
    oscillation_reversals: int | None = None
    offline: dict | None = None


def _slug(index: int, label: str) -> str:
    return f"{index:02d}-" + (re.sub(r"[^A-Za-z0-9_.=-]+", "_", label).strip("_")[:60] or "set")


def compare_closed_loop(
    scenario_path: Path,
    gain_sets: Sequence[GainSet],
    out_dir: Path,
    base: Sequence[str] = (),
    jobs: int | None = None,
    progress: Callable[[int, int], None] | None = None,
    executor: Executor | None = None,
    force: bool = False,
) -> list[CompareRow]:
    """Run every gain set closed loop on ``executor`` (default: a LocalExecutor of ``jobs``
    processes, at most one per gain set); write the outputs into a fresh ``out_dir`` (an
    existing non-empty one only with ``force``, replaced when the comparison ends). Each run
    judges itself and sends back its affine features over time (``RunSpec.series``), from
    which the overlay is drawn: nothing is decoded again from the logs."""
    planned = _planned(scenario_path, gain_sets, base)
    specs, scenarios = [spec for spec, _ in planned], [scenario for _, scenario in planned]
    with create_run_folder(out_dir, force=force) as folder:
        return _compare_closed_loop(specs, scenarios, gain_sets, folder.work, jobs, progress, executor)


def _compare_closed_loop(specs: Sequence[RunSpec], scenarios: Sequence[Scenario], gain_sets: Sequence[GainSet],
                         out_dir: Path, jobs: int | None, progress: Callable[[int, int], None] | None,
                         executor: Executor | None) -> list[CompareRow]:
    outcomes: dict[str, RunOutcome] = {}
    with contextlib.ExitStack() as stack:
        if executor is None:
            executor = stack.enter_context(LocalExecutor(max(1, min(jobs or os.cpu_count() or 1, len(specs)))))
        for done, outcome in enumerate(executor.map(specs, out_dir), start=1):
            outcomes[outcome.run_id] = outcome
            if progress is not None:
                progress(done, len(specs))
    rows = []
    for g, spec in zip(gain_sets, specs):
        o = outcomes[spec.run_id]
        rows.append(CompareRow(g.label, g.overrides, o.verdict, o.run_dir or out_dir / spec.run_id, o.summary,
                               o.error, o.series, o.oscillation_reversals))
    write_outputs(rows, scenarios[0], out_dir, open_loop=False)
    return rows


def compare_offline(
    log: Path,
    gain_sets: Sequence[GainSet],
    out_dir: Path,
    progress: Callable[[int, int], None] | None = None,
    force: bool = False,
) -> list[CompareRow]:
    """Compare gain sets over one recorded log, open loop (decode and track once), into a
    fresh ``out_dir`` (an existing non-empty one only with ``force``)."""
    if not gain_sets:
        raise ScenarioError("no gain sets: give --gains FILE ... or --grid KEY=V1,V2")
    check_apart(out_dir, [log])
    with create_run_folder(out_dir, force=force) as folder:
        return _compare_offline(log, gain_sets, folder.work, progress)


def _compare_offline(log: Path, gain_sets: Sequence[GainSet], out_dir: Path,
                     progress: Callable[[int, int], None] | None) -> list[CompareRow]:
    recorded, t_s, joints, runs = reprocess_many(log, [g.overrides for g in gain_sets], progress)
    rec_cmd = np.asarray([s.command_applied for s in recorded])
    rows = []
    for g, run in zip(gain_sets, runs):
        cmd, raw = run.command_applied, run.command  # (T, n), without building the step records
        n = len(cmd)
        finite = bool(np.all(np.isfinite(raw)))
        huge = bool(n and finite and np.max(np.abs(raw)) > DIVERGED_COMMAND)
        error = run.error or (None if finite else "a counterfactual command was not finite") or (
            f"a counterfactual command exceeded {DIVERGED_COMMAND:g}" if huge else None)
        offline = {
            "mode": OPEN_LOOP,
            "ticks": n,
            "ticks_limited": int(np.sum(np.any(raw != cmd, axis=1))) if n else 0,
            "peak_command": float(np.max(np.abs(raw))) if n and finite else None,
            "command_applied_vs_recorded": command_differences(rec_cmd[:n], cmd, t_s[:n], runs[0].scenario, joints)
            if n and finite else None,
        }
        rows.append(CompareRow(g.label, g.overrides, "diverged" if error else OPEN_LOOP_VERDICT, None,
                               None, error, offline=offline))
    write_outputs(rows, runs[0].scenario, out_dir, open_loop=True)
    from avs_cli.experiment.plots import command_overlay_figure  # matplotlib: ~0.3 s to import

    command_overlay_figure(
        t_s, rec_cmd,
        {r.label: run.command_applied for r, run in zip(rows, runs) if len(run.command_applied)},
        joints, runs[0].scenario, out_dir / "overlay.png",
        title=f"{runs[0].scenario.name}: applied commands per gain set, OPEN LOOP over {Path(log).name}",
    )
    return rows


# ---- outputs ----------------------------------------------------------------------------


def _phase_entries(row: CompareRow) -> list[dict]:
    return (row.summary or {}).get("phases", [])


def row_record(row: CompareRow) -> dict:
    """One gain set in compare.json."""
    rec: dict[str, Any] = {
        "label": row.label,
        "overrides": list(row.overrides),
        "verdict": row.verdict,
        "error": row.error,
        "run_dir": row.out_dir.name if row.out_dir else None,
    }
    if row.summary is not None:
        s = row.summary
        rec.update({
            "outcome": s.get("outcome"),
            "commands_clipped": s.get("commands_clipped"),
            "tracker_losses": sum(p["tracker_losses"] for p in s.get("phases", [])),
            "estimate_growth": s.get("estimate_growth"),
            "expectations_pass": s.get("expectations_pass"),
            "phases": [
                {k: p.get(k) for k in ("name", "peak", "rms", "peak_point_error_px", "return_time_s",
                                       "back", "commands_clipped", "tracker_losses")}
                for p in s.get("phases", [])
            ],
        })
    if row.oscillation_reversals is not None:
        rec["oscillation_reversals"] = row.oscillation_reversals
    if row.offline is not None:
        rec["open_loop"] = row.offline
    return rec


def csv_rows(records: Sequence[dict]) -> list[dict]:
    out = []
    for rec in records:
        flat: dict[str, Any] = {k: rec.get(k) for k in ("label", "verdict", "outcome", "commands_clipped",
                                                         "tracker_losses", "error")}
        flat["overrides"] = "; ".join(rec["overrides"])
        for i, p in enumerate(rec.get("phases", [])):
            for f in FEATURES:
                flat[f"phase{i}.peak_{f}"] = p["peak"][f]
            flat[f"phase{i}.peak_point_px"] = p["peak_point_error_px"]
            flat[f"phase{i}.return_time_s"] = p.get("return_time_s")
            flat[f"phase{i}.back"] = p["back"]
        if "open_loop" in rec:
            ol = rec["open_loop"]
            flat["open_loop.ticks"] = ol["ticks"]
            flat["open_loop.ticks_limited"] = ol["ticks_limited"]
            flat["open_loop.peak_command"] = ol["peak_command"]
            diff = ol["command_applied_vs_recorded"]
            if diff:
                for j, v in diff["whole_run"]["rms"].items():
                    flat[f"open_loop.rms_diff_{j}"] = v
        out.append(flat)
    return out


def markdown(records: Sequence[dict], scenario: Scenario, open_loop: bool) -> str:
    mode = ("**OPEN LOOP** (recorded images re-run; commands are counterfactual, no closed-loop "
            "verdict possible)" if open_loop else "closed loop (each gain set re-simulated, same scenario and seed)")
    lines = [f"# avs compare: {scenario.name}", "", f"Mode: {mode}.", ""]
    if open_loop:
        lines += ["| gain set | verdict | ticks | rate-limited ticks | peak command | overrides |",
                  "|---|---|---|---|---|---|"]
        for r in records:
            ol = r["open_loop"]
            peak = "-" if ol["peak_command"] is None else f"{ol['peak_command']:.3g}"
            lines.append(f"| {r['label']} | {r['verdict']} | {ol['ticks']} | {ol['ticks_limited']} | {peak} | "
                         f"{'; '.join(r['overrides'])} |")
    else:
        names = [p.name for p in phases(scenario)]
        lines += ["| gain set | verdict | clipped | lost | "
                  + " | ".join(f"{n}: peak pt px / back" for n in names) + " |",
                  "|---|---|---|---|" + "---|" * len(names)]
        for r in records:
            cells = []
            by_name = {p["name"]: p for p in r.get("phases", [])}
            for n in names:
                p = by_name.get(n)
                cells.append("-" if p is None else f"{p['peak_point_error_px']:.2f} / {'yes' if p['back'] else 'no'}")
            lines.append(f"| {r['label']} | {r['verdict']}{' (' + r['error'] + ')' if r.get('error') else ''} | "
                         f"{r.get('commands_clipped', '-')} | {r.get('tracker_losses', '-')} | "
                         + " | ".join(cells) + " |")
    lines += ["", "Verdict rules:", ""] + [
        "> " + line for line in verdict_rules().splitlines()
    ]
    return "\n".join(lines) + "\n"


def verdict_rules() -> str:
    """The verdict rules as written in this module's docstring, constants filled in."""
    text = (__doc__ or "").split("Verdicts (closed loop), the first rule that applies:", 1)[1].strip()
    return (text.replace("``OSCILLATION_REVERSALS``", str(OSCILLATION_REVERSALS))
            .replace("``DIVERGED_COMMAND``", f"{DIVERGED_COMMAND:g}"))


def write_outputs(rows: Sequence[CompareRow], scenario: Scenario, out_dir: Path, open_loop: bool) -> None:
    records = [row_record(row) for row in rows]
    doc = {
        "scenario": scenario.name,
        "mode": OPEN_LOOP if open_loop else "closed loop",
        "gain_sets": records,
        "verdict_rules": verdict_rules(),
    }
    write_atomic(out_dir / "compare.json", json.dumps(doc, indent=2) + "\n")
    flat = csv_rows(records)
    columns: list[str] = []
    for f in flat:
        columns += [c for c in f if c not in columns]
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=columns)
    writer.writeheader()
    writer.writerows(flat)
    write_atomic(out_dir / "compare.csv", buffer.getvalue())
    write_atomic(out_dir / "compare.md", markdown(records, scenario, open_loop))
    if not open_loop:
        series = {r.label: r.series for r in rows if r.series is not None and len(r.series.t_s)}
        # drawn in a process forked from the workers' server, which has matplotlib imported
        # (this one need not import it: ~0.3 s)
        side_by_side(draw_overlay, [(series, scenario, out_dir / "overlay.png",
                                     f"{scenario.name}: affine features per gain set (closed loop)")])


def draw_overlay(series: dict[str, AffineSeries], scenario: Scenario, path: Path, title: str) -> Path:
    """overlay.png: every gain set's d_x, d_y, λ, φ on shared axes (``plots.overlay_figure``)."""
    from avs_cli.experiment.plots import overlay_figure

    return overlay_figure(series, scenario, path, title=title)


def gain_sets_from(files: Sequence[Path], grids: Sequence[str]) -> list[GainSet]:
    """Gain sets from ``--gains`` files, then the ``--grid`` product (when given)."""
    sets = [load_gain_file(p) for p in files]
    if grids:
        sets += grid_gain_sets(grids)
    return sets

