"""The robustness table (issue 11): per fault kind and strength, over seeds, how the loop fared.

Input: a batch folder written by ``avs batch scenarios/sweeps/faults`` (its ``index.json`` and
each run's ``summary.json``). Output: ``results/faults/README.md`` with the table, two figures
and the fingerprint (:mod:`avs_cli.experiment.fingerprint`). Per parameter set (a sweep's
variant, i.e. one fault kind at one strength) it counts the runs whose
``robustness.verdict`` (:mod:`avs_cli.experiment.fault_metrics`) is tracked / recovered /
stopped safely / failed, and reports the peak point error (median and largest over the
seeds), the detection delay and the time until the view is back after the fault.

    python -m avs_cli.experiment.fault_table BATCH_DIR [OUT_DIR] [--note TEXT]
"""

from __future__ import annotations

import json
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from avs_cli.experiment.fault_metrics import VERDICTS
from avs_cli.logio.safe_io import atomic_path

COMMAND = ("avs batch scenarios/sweeps/faults -o BATCH -j 2 --no-logs --no-figures"
           " && python -m avs_cli.experiment.fault_table BATCH")


@dataclass(frozen=True)
class Cell:
    """One parameter set: a fault kind at one strength, over its seeds."""

    kind: str
    label: str
    runs: int
    counts: dict[str, int]
    peak_px: tuple[float, ...]
    back_s: tuple[float | None, ...]
    detection_ticks: tuple[int | None, ...]
    stop_reasons: tuple[str, ...]
    #: the fault lasts to the end of the run: there is no "after" to come back in
    whole_run: bool = False


def _median(values) -> float | None:
    vals = [v for v in values if v is not None]
    return float(np.median(vals)) if vals else None


def cells_from_batch(batch: Path) -> list[Cell]:
    index = json.loads((batch / "index.json").read_text())
    groups: dict[tuple[str, str], list[dict]] = {}
    for row in index["rows"]:
        summary_path = batch / "runs" / row["run_id"] / "summary.json"
        summary = json.loads(summary_path.read_text()) if summary_path.is_file() else None
        kind = str(row.get("target", "")).removeprefix("faults-")
        groups.setdefault((kind, str(row.get("label", ""))), []).append({"row": row, "summary": summary})
    cells = []
    for (kind, label), members in groups.items():
        counts = dict.fromkeys(VERDICTS, 0)
        peaks, backs, detections, reasons, whole = [], [], [], [], []
        for m in members:
            s = m["summary"]
            if s is None or m["row"].get("status") != "completed" or "robustness" not in s:
                counts["failed"] += 1
                continue
            counts[s["robustness"]["verdict"]] += 1
            peaks.append(float(s["robustness"]["peak_point_error_px"]))
            backs.append(s["faults"]["max_back_s"])
            detections.append(s["faults"]["max_detection_ticks"])
            whole.append(all(it["end_s"] >= s["duration_s"] - 1e-6 for it in s["faults"]["items"]))
            if s["safe_stop"]["stopped"]:
                reasons.append(s["safe_stop"]["reason"])
        cells.append(Cell(kind, label, len(members), counts, tuple(peaks), tuple(backs), tuple(detections),
                          tuple(sorted(set(reasons))), bool(whole) and all(whole)))
    return cells


def _fmt(value: float | None, digits: int = 1, none: str = "never") -> str:
    return none if value is None else f"{value:.{digits}f}"


def table_markdown(cells: list[Cell]) -> str:
    lines = [
        "| fault | strength | runs | tracked | recovered | stopped safely | failed "
        "| peak point error [px] median / max | detected after [ticks] (worst) "
        "| view back after the fault [s] median / worst |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for c in cells:
        stopped = f"{c.counts['stopped']}" + (f" ({', '.join(c.stop_reasons)})" if c.stop_reasons else "")
        peak = f"{_fmt(_median(c.peak_px))} / {_fmt(max(c.peak_px) if c.peak_px else None)}"
        det = [d for d in c.detection_ticks if d is not None]
        detected = f"{max(det)}" if det else "no loss"
        worst_back = None if any(b is None for b in c.back_s) or not c.back_s else max(c.back_s)
        back = f"{_fmt(_median(c.back_s), 2)} / {_fmt(worst_back, 2)}" if not c.whole_run else "— (the whole run)"
        lines.append(f"| {c.kind} | {c.label} | {c.runs} | {c.counts['tracked']} | {c.counts['recovered']} | "
                     f"{stopped} | {c.counts['failed']} | {peak} | {detected} | {back} |")
    return "\n".join(lines) + "\n"


def figures(cells: list[Cell], out_dir: Path) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [f"{c.kind}\n{c.label}" for c in cells]
    x = np.arange(len(cells))
    colours = {"tracked": "#2ca02c", "recovered": "#1f77b4", "stopped": "#ff7f0e", "failed": "#d62728"}
    fig, ax = plt.subplots(figsize=(max(8.0, 0.55 * len(cells)), 4.0))
    bottom = np.zeros(len(cells))
    for v in VERDICTS:
        counts = np.array([c.counts[v] for c in cells], float)
        ax.bar(x, counts, bottom=bottom, color=colours[v], label="stopped safely" if v == "stopped" else v)
        bottom += counts
    ax.set_xticks(x, names, fontsize=7, rotation=90)
    ax.set_ylabel("runs (seeds)")
    ax.legend(fontsize=8, ncol=4, loc="upper center", bbox_to_anchor=(0.5, 1.15))
    fig.tight_layout()
    with atomic_path(out_dir / "verdicts.png") as temp:  # a reader never sees half a PNG
        fig.savefig(temp, dpi=120)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(max(8.0, 0.55 * len(cells)), 4.0))
    for i, c in enumerate(cells):
        ax.scatter(np.full(len(c.peak_px), i), c.peak_px, s=14, color="#1f77b4")
    ax.set_xticks(x, names, fontsize=7, rotation=90)
    ax.set_ylabel("peak point error [px] (each seed)")
    ax.set_yscale("log")
    fig.tight_layout()
    with atomic_path(out_dir / "peaks.png") as temp:  # a reader never sees half a PNG
        fig.savefig(temp, dpi=120)
    plt.close(fig)
    return ["verdicts.png", "peaks.png"]


def strength_order(label: str) -> tuple[float, str]:
    """Strengths in the order of their first number (``5px`` before ``15px``), then by name."""
    found = re.search(r"\d+(?:\.\d+)?", label)
    return (float(found.group()) if found else float("inf"), label)


def write_page(batch: Path, out_dir: Path, root: Path = Path("."), note: str = "") -> Path:
    """results/faults/README.md from the batch folder ``batch``."""
    from avs_cli.experiment.fingerprint import footer, stamp

    cells = sorted(cells_from_batch(batch), key=lambda c: (c.kind, strength_order(c.label)))
    out_dir.mkdir(parents=True, exist_ok=True)
    names = figures(cells, out_dir)
    index = json.loads((batch / "index.json").read_text())
    seeds = sorted({r.get("seed") for r in index["rows"]})
    inputs = sorted({Path("scenarios/hosoda1998.yaml")} | set(Path("scenarios/sweeps/faults").glob("*.yaml")))
    page = [
        "# Faults in the loop: the robustness table",
        "",
        "Each row is one fault kind at one strength, run over "
        f"{len(seeds)} seeds ({', '.join(str(s) for s in seeds)}) with the recovery defaults "
        "(consistency check, widened re-acquisition, masked features, the divergence monitor). "
        "A run is *tracked* (no template lost, the view back at the end), *recovered* (a template "
        "was lost, the view back at the end), *stopped safely* (the monitor stopped the arm, reason "
        "in brackets) or *failed* (diverged, a non-finite command, or the view not back at the end "
        "without a stop). Rules: `avs_cli/experiment/fault_metrics.py` (also in every "
        "`summary.json` as `fault_rules`).",
        "",
        note,
        "",
        table_markdown(cells),
        *[f"![{n}]({n})\n" for n in names],
    ]
    text = "\n".join(page) + footer(stamp(inputs, root, COMMAND, batches=[batch]))
    path = out_dir / "README.md"
    tmp = path.with_suffix(".md.tmp")
    tmp.write_text(text)
    tmp.replace(path)
    return path


def main(argv: list[str]) -> int:
    if not argv:
        print(__doc__.strip().splitlines()[-1].strip())
        return 2
    batch = Path(argv[0])
    out = Path(argv[1]) if len(argv) > 1 and not argv[1].startswith("--") else Path("results/faults")
    note = argv[argv.index("--note") + 1] if "--note" in argv else ""
    print(write_page(batch, out, Path("."), note))
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
