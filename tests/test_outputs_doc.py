"""docs/outputs.md against what avs really writes: every key of summary.json, diff.json,
compare.csv (closed and open loop), the batch index files and `avs inspect --json` is
documented, and every documented key is written (rows marked *only ...* excepted)."""

from __future__ import annotations

import csv
import io
import json
import re
from pathlib import Path

import pytest
from testkit import PAPER, ROOT, TINY
from typer.testing import CliRunner

from avs_cli.cli import app

DOC = ROOT / "docs" / "outputs.md"
JOINTS = {"S1", "S2", "S3", "E1", "E2", "W1", "W2"}
runner = CliRunner()


def expand(pattern: str) -> set[str]:
    """`a.{x,y}` -> {a.x, a.y} (every brace group)."""
    match = re.search(r"\{([^{}]*)\}", pattern)
    if not match:
        return {pattern}
    head, tail = pattern[: match.start()], pattern[match.end():]
    return set().union(*(expand(head + option + tail) for option in match.group(1).split(",")))


def documented(section: str) -> tuple[set[str], set[str]]:
    """(every key, the conditional ones) of the doc's table under the heading starting ``section``."""
    text = DOC.read_text()
    body = text.split(f"## {section}", 1)[1].split("\n## ", 1)[0]
    keys, conditional = set(), set()
    for line in body.splitlines():
        cells = [c.strip() for c in line.split("|")[1:-1]]
        if len(cells) < 3 or not cells[0].startswith("`"):
            continue
        for name in re.findall(r"`([^`]+)`", cells[0]):
            names = expand(name)
            keys |= names
            if "*only" in cells[2]:
                conditional |= names
    return keys, conditional


def flat_keys(value, prefix: str = "") -> set[str]:
    if isinstance(value, dict):
        return set().union(set(), *(flat_keys(v, f"{prefix}.{k}" if prefix else str(k)) for k, v in value.items()))
    if isinstance(value, list) and value and all(isinstance(v, dict) for v in value):
        return {prefix} | set().union(*(flat_keys(v, prefix + "[]") for v in value))
    return {prefix}


def normal(key: str) -> str:
    """Joint names, ServoStep fields, depends_on groups and phase indices as the doc's placeholders."""
    parts = key.split(".")
    for i, part in enumerate(parts):
        if part in JOINTS:
            parts[i] = "<joint>"
        elif i and parts[i - 1] in ("fields", "depends_on"):
            parts[i] = "<field>" if parts[i - 1] == "fields" else "<group>"
        elif re.fullmatch(r"phase\d+", part):
            parts[i] = "phase<i>"
        elif part.startswith("rms_diff_") and part[len("rms_diff_"):] in JOINTS:
            parts[i] = "rms_diff_<joint>"
    return ".".join(parts)


def assert_matches(section: str, written: set[str]) -> None:
    keys, conditional = documented(section)
    written = {normal(k) for k in written}
    undocumented = written - keys
    # a list of objects is documented by its items' keys (and the list itself)
    undocumented = {k for k in undocumented if not any(d.startswith(k + "[]") for d in keys)}
    assert not undocumented, f"{section}: written but not in docs/outputs.md: {sorted(undocumented)}"
    unwritten = {k for k in keys - conditional - written if not any(w.startswith(k) for w in written)}
    assert not unwritten, f"{section}: in docs/outputs.md but not written: {sorted(unwritten)}"


@pytest.fixture(scope="module")
def outputs(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("outputs")
    sets = []
    for o in TINY:
        sets += ["--set", o]
    closed = runner.invoke(app, ["compare", str(PAPER), "--grid", "controller.K_a[0]=0.03,0.1", "--jobs", "2",
                                 "--out", str(folder / "cmp"), "-q", *sets])
    assert closed.exit_code in (0, 1), closed.output
    (run_dir,) = [p for p in (folder / "cmp").iterdir() if p.name.startswith("00-")]
    log = next(run_dir.glob("log.*"))
    rerun = runner.invoke(app, ["reprocess", str(log), "--no-log", "--out", str(folder / "rp"), "-q"])
    assert rerun.exit_code == 0, rerun.output
    offline = runner.invoke(app, ["compare", "--offline", str(log), "--grid", "controller.K_a[0]=0.03,0.1",
                                  "--out", str(folder / "off"), "-q"])
    assert offline.exit_code == 0, offline.output
    batch = runner.invoke(app, ["batch", str(ROOT / "scenarios" / "quick.yaml"), "--jobs", "1",
                                "--out", str(folder / "batch")])
    assert batch.exit_code in (0, 1), batch.output
    inspect = runner.invoke(app, ["inspect", str(log), "--json"])
    assert inspect.exit_code == 0, inspect.output
    (folder / "inspect.json").write_text(inspect.output)
    return {"summary": run_dir / "summary.json", "diff": folder / "rp" / "diff.json",
            "closed": folder / "cmp" / "compare.csv", "offline": folder / "off" / "compare.csv",
            "batch": folder / "batch", "inspect": folder / "inspect.json"}


def test_every_summary_json_key_is_documented_and_every_documented_one_written(outputs) -> None:
    assert_matches("summary.json", flat_keys(json.loads(outputs["summary"].read_text())))


def test_every_diff_json_key_is_documented_and_every_documented_one_written(outputs) -> None:
    assert_matches("diff.json", flat_keys(json.loads(outputs["diff"].read_text())))


def test_every_compare_csv_column_is_documented(outputs) -> None:
    columns = set()
    for which in ("closed", "offline"):
        columns |= set(next(csv.reader(io.StringIO(outputs[which].read_text()))))
    assert_matches("compare.csv", columns)


def test_every_batch_index_row_key_is_documented(outputs) -> None:
    index = json.loads((outputs["batch"] / "index.json").read_text())
    rows = set().union(*(flat_keys(r) for r in index["rows"]))
    assert_matches("Batch index files", {re.sub(r"^metrics\..*", "metrics.<metric>", k) for k in rows})
    text = DOC.read_text()
    for metric in index["key_metrics"]:
        assert f"`{metric}`" in text or metric.startswith(("all.peak.", "all.peak_")), metric
    header = next(csv.reader(io.StringIO((outputs["batch"] / "index.csv").read_text())))
    assert {"run_id", "status", "verdict", "expectations_pass", "expectations_failed"} <= set(header)
    for key in ("batch", "command", "avs_version", "interrupted", "key_metrics", "aggregates", "figures", "skipped"):
        assert key in index and re.search(rf"`{key}(\[\])?`", text), key
    assert set(index["totals"]) <= set(re.search(r"totals\.\{([^}]*)\}", text.replace("\n", "")).group(1).split(","))


def test_the_inspect_json_keys_are_documented(outputs) -> None:
    report = json.loads(outputs["inspect"].read_text())
    text = DOC.read_text().split("## `avs inspect --json`", 1)[1]
    for key in report:
        assert f"`{key}" in text, key
    assert all(f"`{k}`" in text for k in report["scenario"]["parameters"])


def test_the_summary_rules_are_complete_sentences_with_their_constants_by_value(outputs) -> None:
    summary = json.loads(outputs["summary"].read_text())
    rules = summary["rules"]
    assert rules.startswith("How summary.json's judgements are made:")
    assert not re.search(r"``[A-Z][A-Z_]+``", rules), rules  # no constant left by name
    tol = summary["tolerances"]
    for text in ("last 1 s", f"d_px = {tol['d_px']:g} px", f"lambda = {tol['lambda']:g}",
                 f"points_px = {tol['points_px']:g} px", "more than 100-fold"):
        assert text in rules, text
