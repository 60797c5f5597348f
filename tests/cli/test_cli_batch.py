"""avs batch on real closed-loop runs: the index, JUnit, exit codes, resume, Ctrl-C, Dask."""

import json
import os
import signal
import subprocess
import sys
import textwrap
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest
from testkit import one_line_error
from typer.testing import CliRunner

from avs_cli.cli import app

runner = CliRunner()

#: 1.5 s at 96x96: one small move right; a run is a few seconds of work
QUICK = ("""\
name: quick
duration_s: 1.5
camera: {width_px: 96, height_px: 96}
tracker: {template_px: 9, search_px: 5, min_marker_area_px: 3}
target:
  motions:
    - {kind: translate, axis: right, amount: 0.03, start_s: 0.3, end_s: 1.2}
controller:
  J_a0: [[5,0,0,5,0,1],[0,-5,-1,1,-5,1],[1,1,1,1,0,2],[-5,1,1,1,1,1]]
  J_x0: [[1,0,0,1,0,1],[0,-1,-1,1,-1,1],[2,0,0,1,0,2],[0,-2,-1,1,-1,2],"""  # one line of YAML in two literals
"""[3,0,0,1,0,1],[0,-3,-1,3,-1,1],[4,0,0,4,0,1],[0,-4,-1,1,-4,1]]
  null_damping: 5
  rate_limit: 0.25
expect:
  - all.tracker_losses == 0
  - phase[right].peak.d_x < 12 px
""")


def _files(tmp_path: Path, sweep_expect: str = "max(all.peak_point_error_px) < 50 px") -> tuple[Path, Path]:
    scenario = tmp_path / "quick.yaml"
    scenario.write_text(QUICK)
    sweep = tmp_path / "rates.yaml"
    sweep.write_text(textwrap.dedent(f"""\
        sweep: rates
        base: quick.yaml
        grid:
          controller.rate_limit: [0.2, 0.4]
        seeds: 2
        expect:
          - verdict in [tracked, sluggish]
          - {sweep_expect}
        """))
    return scenario, sweep


def _index(out: Path) -> dict:
    return json.loads((out / "index.json").read_text())


def _without_timings(index: dict) -> list[dict]:
    return [{k: v for k, v in r.items() if k != "wall_s"} for r in index["rows"]]


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """One real batch: a sweep (2 rates x 2 seeds) and a plain scenario, two worker processes."""
    tmp = tmp_path_factory.mktemp("batch")
    scenario, sweep = _files(tmp)
    out = tmp / "out"
    result = runner.invoke(app, ["batch", str(sweep), str(scenario), "--out", str(out), "--jobs", "2",
                                 "--junit", str(tmp / "junit.xml")])
    return tmp, out, result


def test_a_batch_writes_one_index_row_per_run_with_metrics_and_expectations(finished):
    tmp, out, result = finished
    assert result.exit_code == 0, result.output
    index = _index(out)
    assert [r["run_id"] for r in index["rows"]] == [
        "0000-quick-rate_limit=0.2-s0", "0001-quick-rate_limit=0.2-s1",
        "0002-quick-rate_limit=0.4-s0", "0003-quick-rate_limit=0.4-s1", "0004-quick"]
    row = index["rows"][0]
    assert row["status"] == "completed" and row["seed"] == 0 and row["params"] == {"controller.rate_limit": 0.2}
    assert row["metrics"]["all.peak.d_x"] > 0.0
    assert [e["expect"] for e in row["expectations"]] == [
        "all.tracker_losses == 0", "phase[right].peak.d_x < 12 px", "verdict in [tracked, sluggish]"]
    assert (out / row["run_dir"] / "summary.json").is_file() and (out / row["log"]).is_file()
    assert index["totals"] == {"planned_runs": 5, "finished_runs": 5, "completed_runs": 5, "failed_runs": 0,
                               "expectations": 3 * 4 + 2 + 2, "failed_expectations": 0}


def test_aggregates_are_over_the_seeds_of_each_parameter_set(finished):
    _, out, _ = finished
    aggs = {a["group"]: a for a in _index(out)["aggregates"]}
    a = aggs["rates/quick [rate_limit=0.2]"]
    rows = [r for r in _index(out)["rows"] if r["group"] == a["group"]]
    peaks = [r["metrics"]["all.peak_point_error_px"] for r in rows]
    assert a["runs"] == 2 and a["seeds"] == [0, 1]
    assert a["metrics"]["all.peak_point_error_px"]["max"] == max(peaks)
    assert a["expectations"][0]["expect"] == "max(all.peak_point_error_px) < 50 px"
    assert a["expectations"][0]["value"] == max(peaks)


def test_the_csv_markdown_figure_and_junit_say_the_same(finished):
    tmp, out, _ = finished
    lines = (out / "index.csv").read_text().splitlines()
    assert len(lines) == 6 and lines[0].startswith("run_id,target,group")
    assert "0004-quick" in (out / "index.md").read_text()
    assert (out / "figures" / "rates-controller_rate_limit.png").stat().st_size > 5_000
    suites = ET.parse(tmp / "junit.xml").getroot()
    cases = suites.findall(".//testcase")
    assert len(cases) == 5 + 16 and not suites.findall(".//failure")
    assert {s.get("name") for s in suites} == {"rates", "quick"}


def test_resume_skips_what_completed_and_runs_what_is_missing(finished, tmp_path):
    tmp, out, _ = finished
    copy = tmp_path / "copy"
    subprocess.run(["cp", "-a", str(out), str(copy)], check=True)
    lines = (copy / "runs.jsonl").read_text().splitlines()
    (copy / "runs.jsonl").write_text("\n".join(lines[:-1]) + "\n")  # as if killed before the last run
    scenario, sweep = tmp / "quick.yaml", tmp / "rates.yaml"
    result = runner.invoke(app, ["batch", str(sweep), str(scenario), "--out", str(copy), "--resume"])
    assert result.exit_code == 0, result.output
    assert result.output.count("completed") == 1  # one run line: only the missing one ran
    assert _without_timings(_index(copy)) == _without_timings(_index(out))


def test_resume_runs_again_what_other_code_or_other_libraries_made(finished, tmp_path):
    # a batch must not mix runs of two codes or environments: its batch.json code hash (what a
    # page made from it is stamped with) would not hold for every row
    tmp, out, _ = finished
    copy = tmp_path / "copy"
    subprocess.run(["cp", "-a", str(out), str(copy)], check=True)
    rows = [json.loads(line) for line in (copy / "runs.jsonl").read_text().splitlines()]
    assert {json.dumps(r["made_with"], sort_keys=True) for r in rows} == {json.dumps(rows[0]["made_with"],
                                                                                    sort_keys=True)}
    assert set(rows[0]["made_with"]) == {"code_sha256", "environment"}
    rows[0]["made_with"]["code_sha256"] = "other code"
    rows[1]["made_with"]["environment"]["numpy"] = "1.0.0"
    (copy / "runs.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    scenario, sweep = tmp / "quick.yaml", tmp / "rates.yaml"
    result = runner.invoke(app, ["batch", str(sweep), str(scenario), "--out", str(copy), "--resume"])
    assert result.exit_code == 0, result.output
    assert result.output.count("completed") == 2  # the two rows of other code and libraries ran again
    assert _without_timings(_index(copy)) == _without_timings(_index(out))


def test_a_failing_expectation_exits_1_and_is_a_junit_failure(tmp_path):
    scenario, sweep = _files(tmp_path, sweep_expect="max(all.peak_point_error_px) < 0.001 px")
    out = tmp_path / "out"
    result = runner.invoke(app, ["batch", str(sweep), "--out", str(out), "--junit", str(tmp_path / "j.xml"),
                                 "--no-figures"])
    assert result.exit_code == 1, result.output
    assert "FAIL rates/quick [rate_limit=0.2]: max(all.peak_point_error_px) < 0.001 px" in result.output
    failures = ET.parse(tmp_path / "j.xml").getroot().findall(".//failure")
    assert len(failures) == 2 and "value" in failures[0].get("message")


@pytest.mark.parametrize("args, match", [
    (["nothing.yaml"], "no such file or folder"),
    (["{sweep}", "--scheduler", "tcp://127.0.0.1:9"], "scheduler"),
    (["{sweep}", "--exclude", "{sweep}x"], "matches none of the 1 files listed"),
    (["{sweep}", "--exclude", "{sweep}"], "no scenario or sweep file in"),
])
def test_bad_input_is_one_line_exit_2_and_nothing_is_written(tmp_path, args, match):
    _, sweep = _files(tmp_path)
    out = tmp_path / "out"
    argv = ["batch", *[a.format(sweep=sweep) for a in args], "--out", str(out)]
    result = runner.invoke(app, argv)
    assert match in one_line_error(result)
    assert not out.exists()


def test_an_unknown_metric_in_a_sweep_is_refused_listing_the_names(tmp_path):
    _, sweep = _files(tmp_path, sweep_expect="max(all.peak_pts) < 5")
    result = runner.invoke(app, ["batch", str(sweep), "--out", str(tmp_path / "out")])
    assert "unknown metric 'all.peak_pts'; metrics are: verdict, outcome" in one_line_error(result)


def test_an_existing_folder_is_refused_unless_resumed(finished):
    tmp, out, _ = finished
    before = sorted(p.name for p in out.iterdir())
    result = runner.invoke(app, ["batch", str(tmp / "quick.yaml"), "--out", str(out)])
    assert "exists and is not empty" in one_line_error(result)
    assert sorted(p.name for p in out.iterdir()) == before


def test_ctrl_c_keeps_what_finished_exits_130_and_resume_completes_it(tmp_path):
    scenario, sweep = _files(tmp_path)
    out = tmp_path / "out"
    cmd = [sys.executable, "-c", "from avs_cli.cli import main; main()", "batch", str(sweep), "--out", str(out),
           "--jobs", "1", "--no-figures"]
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            if (out / "runs.jsonl").is_file() and (out / "runs.jsonl").read_text().count("\n") >= 1:
                break
            assert process.poll() is None, process.communicate()
            time.sleep(0.1)
        process.send_signal(signal.SIGINT)
        stdout, stderr = process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr and "--resume" in stderr
    kept = _index(out)
    assert kept["interrupted"] is True and 1 <= kept["totals"]["finished_runs"] < 4
    result = runner.invoke(app, ["batch", str(sweep), "--out", str(out), "--resume", "--no-figures"])
    assert result.exit_code == 0, result.output
    assert _index(out)["totals"]["finished_runs"] == 4


def test_dask_on_a_local_cluster_gives_the_same_index_as_local_processes(finished, tmp_path):
    pytest.importorskip("distributed", reason="the dask extra is not installed (pip install -e '.[dask]')")
    tmp, out, _ = finished
    dask_out = tmp_path / "dask"
    result = runner.invoke(app, ["batch", str(tmp / "rates.yaml"), str(tmp / "quick.yaml"), "--out", str(dask_out),
                                 "--executor", "dask", "--jobs", "2"])
    assert result.exit_code == 0, result.output
    assert _without_timings(_index(dask_out)) == _without_timings(_index(out))
    row = _index(dask_out)["rows"][0]
    assert (dask_out / row["log"]).stat().st_size == (out / row["log"]).stat().st_size


def test_a_dask_batch_killed_outright_leaves_partial_folders_that_resume_clears(tmp_path):
    pytest.importorskip("distributed", reason="the dask extra is not installed (pip install -e '.[dask]')")
    from avs_cli.logio.safe_io import is_held

    _files(tmp_path)
    sweep = tmp_path / "long.yaml"  # two runs of 12 s simulated: long enough to be killed midway
    sweep.write_text("sweep: long\nbase: quick.yaml\nset:\n  duration_s: 12.0\n"
                     "grid:\n  controller.rate_limit: [0.2, 0.4]\n")
    out = tmp_path / "out"
    cmd = [sys.executable, "-c", "from avs_cli.cli import main; main()", "batch", str(sweep), "--out", str(out),
           "--executor", "dask", "--jobs", "1", "--no-figures", "--quiet"]
    process = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:  # once a run has written some of its log beside its place
            if any(log.stat().st_size > 0 for log in (out / "runs").glob(".*.dask-*/log.mcap")):
                break
            assert process.poll() is None, process.communicate()
            time.sleep(0.02)
        process.kill()  # SIGKILL: nothing of the client runs after this
        process.communicate(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
    left = sorted((out / "runs").glob(".*.dask-*"))
    assert left, "the batch was not killed midway"
    deadline = time.monotonic() + 30  # its orphaned worker follows its nanny, which died with it
    while any(is_held(p) for p in left) and time.monotonic() < deadline:
        time.sleep(0.1)
    result = runner.invoke(app, ["batch", str(sweep), "--out", str(out), "--resume", "--no-figures",
                                 "--executor", "dask", "--jobs", "1"])
    assert result.exit_code == 0, result.output
    assert _index(out)["totals"]["finished_runs"] == 2
    runs = sorted(p.name for p in (out / "runs").iterdir())
    assert len(runs) == 2 and not any(name.startswith(".") for name in runs), runs


def test_a_batch_started_where_another_avs_cli_would_shadow_its_workers_is_one_line_and_writes_nothing(
        tmp_path, monkeypatch):
    scenario, _ = _files(tmp_path)
    (tmp_path / "avs_cli").mkdir()
    (tmp_path / "avs_cli" / "__init__.py").write_text("raise SystemExit('another avs')\n")
    monkeypatch.chdir(tmp_path)
    result = runner.invoke(app, ["batch", str(scenario), "--out", str(tmp_path / "out")])
    assert "holds another avs_cli package" in one_line_error(result)
    assert not (tmp_path / "out").exists()
    # the program itself, whose head start (the workers' server before typer parses) meets it first
    avs = Path(sys.executable).parent / "avs"
    if avs.is_file():
        done = subprocess.run([str(avs), "batch", str(scenario), "--out", str(tmp_path / "out")],
                              capture_output=True, text=True, cwd=tmp_path, timeout=60)
        assert done.returncode == 2 and "Traceback" not in done.stderr, done.stderr
        assert done.stderr.strip().splitlines() == [done.stderr.strip()] and "holds another avs_cli" in done.stderr
        assert not (tmp_path / "out").exists()


def test_junit_never_replaces_a_file_avs_did_not_write(tmp_path):
    scenario, _ = _files(tmp_path)
    theirs = tmp_path / "report.xml"
    theirs.write_text("<testsuites name='someone else'/>")
    result = runner.invoke(app, ["batch", str(scenario), "--out", str(tmp_path / "out"), "--junit", str(theirs)])
    assert "is not a JUnit file avs batch wrote" in one_line_error(result)
    assert theirs.read_text() == "<testsuites name='someone else'/>" and not (tmp_path / "out").exists()


def test_a_variants_aggregate_expectation_is_judged_on_its_own_seeds_only(tmp_path):
    (tmp_path / "quick.yaml").write_text(QUICK)
    sweep = tmp_path / "variants.yaml"
    sweep.write_text(textwrap.dedent("""\
        sweep: variants
        base: quick.yaml
        set: {duration_s: 0.6, target.motions: [], expect: []}
        variants:
          - {label: held, expect: ["mean(all.peak_point_error_px) < 50 px"]}
          - {label: strict, expect: ["max(all.peak_point_error_px) > 1000 px"]}
        seeds: 1
        """))
    out = tmp_path / "out"
    result = runner.invoke(app, ["batch", str(sweep), "--out", str(out), "--jobs", "1", "--no-logs", "--no-figures",
                                 "--junit", str(tmp_path / "junit.xml")])
    assert result.exit_code == 1, result.output  # the strict variant's aggregate fails
    aggs = {a["label"]: a["expectations"] for a in _index(out)["aggregates"]}
    assert [(e["expect"], e["pass"]) for e in aggs["held"]] == [("mean(all.peak_point_error_px) < 50 px", True)]
    assert [(e["expect"], e["pass"]) for e in aggs["strict"]] == [("max(all.peak_point_error_px) > 1000 px", False)]
    assert len(ET.parse(tmp_path / "junit.xml").getroot().findall(".//failure")) == 1
