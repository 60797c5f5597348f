"""The robustness table (results/faults/README.md) from a real small batch: one row per fault
strength in the order of its number, counts that add up to the runs, the fingerprint."""

from __future__ import annotations

import json

import numpy as np
import yaml
from testkit import PAPER, ROOT, SHORT
from typer.testing import CliRunner

from avs_cli.cli import app
from avs_cli.experiment.fault_metrics import _back_from
from avs_cli.experiment.fault_table import strength_order, write_page
from avs_cli.experiment.fingerprint import _MARK_RE


def test_strengths_sort_by_their_number_then_by_name():
    assert sorted(["15px", "5px", "35px", "two-2s", "2s", "0.5s"], key=strength_order) == \
        ["0.5s", "2s", "two-2s", "5px", "15px", "35px"]


def test_the_view_is_back_only_once_it_stays_within_the_tolerances_for_the_settle_window():
    within = np.array([False, False, True, True, False, True, True, True, False, True, True])
    assert _back_from(within, 0, 3) == 5
    assert _back_from(within, 0, 2) == 2
    assert _back_from(within, 9, 2) == 9  # two ticks left: just enough
    assert _back_from(within, 9, 3) is None  # the run ends before the view has settled
    assert _back_from(within, 0, 4) is None


def test_the_page_counts_every_run_once_in_its_row(tmp_path, monkeypatch):
    short = {o.split("=", 1)[0]: yaml.safe_load(o.split("=", 1)[1]) for o in SHORT if not o.startswith("expect")}
    short["duration_s"] = 3.0
    short["target.motions"] = [{"kind": "translate", "axis": "right", "amount": 0.05, "start_s": 0.5, "end_s": 2.0}]
    blackout = "[{kind: occlusion, region_px: [0, 0, 160, 160], start_s: 1.0, end_s: %s}]"
    sweep = tmp_path / "blackout.yaml"
    sweep.write_text(yaml.safe_dump({
        "sweep": "faults-blackout", "base": str(PAPER),
        "set": {**short, "camera.noise_std": 1.0, "expect": []},
        "variants": [{"label": "1.5s", "set": {"faults": yaml.safe_load(blackout % 2.5)}},
                     {"label": "0.2s", "set": {"faults": yaml.safe_load(blackout % 1.2)}}],
        "seeds": 2}))
    batch = tmp_path / "batch"
    result = CliRunner().invoke(app, ["batch", str(sweep), "-o", str(batch), "-j", "2", "--no-logs",
                                      "--no-figures", "-q"])
    assert result.exit_code in (0, 1), result.output
    monkeypatch.chdir(ROOT)  # the page fingerprints the project's scenario files
    page = write_page(batch, tmp_path / "page", ROOT, note="NOTE TEXT").read_text()
    rows = [line for line in page.splitlines() if line.startswith("| blackout |")]
    assert [r.split(" | ")[1] for r in rows] == ["0.2s", "1.5s"]
    verdicts = [json.loads((batch / "runs" / r["run_id"] / "summary.json").read_text())["robustness"]["verdict"]
                for r in json.loads((batch / "index.json").read_text())["rows"]]
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        runs, counts = int(cells[2]), [int(c.split()[0]) for c in cells[3:7]]
        assert runs == 2 and sum(counts) == 2
        assert cells[8] == "0"  # a whole-image blackout is lost by score at its first tick
    # 1.5 s dark ends 0.5 s before the run: too late to settle (1 s), so never back, and failed
    late = [c.strip() for c in rows[1].strip("|").split("|")]
    assert late[6] == "2" and late[9] == "never / never"
    assert sum(int(c.strip().split()[0]) for r in rows for c in r.strip("|").split("|")[3:7]) == len(verdicts)
    assert "NOTE TEXT" in page and "2 seeds (0, 1)" in page
    assert _MARK_RE.search(page)
    assert len(list((tmp_path / "page").glob("*.png"))) == 2
