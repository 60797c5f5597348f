"""Real processes: Ctrl-C / SIGTERM during `avs run` leave a finished log of whole ticks and exit
130 / 143; two runs into one --out never share it; outputs never overwrite what is there."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from testkit import PAPER, SHORT, TINY, one_line_error
from typer.testing import CliRunner

from avs_cli.cli import app
from avs_cli.logio.reader import is_truncated, read_ticks

AVS = [sys.executable, "-c", "from avs_cli.cli import main; main()"]
#: long enough that the signal always lands mid-run
LONG = [o for o in SHORT if not o.startswith(("duration_s", "target.motions"))] + [
    "duration_s=30.0",
    "target.motions=[]",
]
START_TIMEOUT_S = 60.0


def _sets(overrides: list[str]) -> list[str]:
    return [arg for o in overrides for arg in ("--set", o)]


def _start(out: Path, overrides: list[str], *extra: str) -> subprocess.Popen:
    return subprocess.Popen(
        [*AVS, "run", str(PAPER), *_sets(overrides), "--out", str(out), "-q", "--no-figures", *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def _wait_for_first_chunk(process: subprocess.Popen, log: Path) -> None:
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline and process.poll() is None:
        if log.exists() and log.stat().st_size > 50_000:  # header, metadata and a chunk
            return
        time.sleep(0.05)
    raise AssertionError(f"the run wrote no chunk in {START_TIMEOUT_S} s: {process.poll()}")


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM], ids=["SIGINT", "SIGTERM"])
def test_a_signal_during_a_run_finishes_the_log_on_a_whole_tick_and_exits_128_plus_its_number(
    tmp_path, signum
) -> None:
    out = tmp_path / "run"
    process = _start(out, LONG)
    _wait_for_first_chunk(process, out / "log.mcap")
    process.send_signal(signum)
    stdout, stderr = process.communicate(timeout=60)
    assert process.returncode == 128 + signum, stderr
    assert "Traceback" not in stderr
    lines = [line for line in stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "interrupted at t = " in lines[0] and "whole ticks" in lines[0], stderr
    log = out / "log.mcap"
    assert not is_truncated(log)  # finished: summary and footer written
    ticks = list(read_ticks(log, complete=True))
    summary = json.loads((out / "summary.json").read_text())
    stopped_s = float(summary["outcome"].split("t = ")[1].split(" s")[0])
    assert 0 < len(ticks) < 30.0 / 0.033
    assert [t.servo.step for t in ticks] == list(range(len(ticks)))  # none partial, none missing
    assert stopped_s == pytest.approx(len(ticks) * 0.033, abs=0.006)
    assert f"holds {len(ticks)} whole ticks" in lines[0]
    if signum == signal.SIGINT:  # the interrupted log re-runs open loop, bit for bit
        result = CliRunner().invoke(app, ["reprocess", str(log), "--out", str(tmp_path / "re"), "-q"])
        assert result.exit_code == 0, result.output
        diff = json.loads((tmp_path / "re" / "diff.json").read_text())
        assert diff["ticks"] == len(ticks)


def test_two_runs_into_the_same_out_folder_one_completes_the_other_is_refused(tmp_path) -> None:
    out = tmp_path / "shared"
    first, second = _start(out, TINY), _start(out, TINY)
    results = [p.communicate(timeout=120) + (p.returncode,) for p in (first, second)]
    codes = sorted(code for _, _, code in results)
    assert codes == [0, 2], results
    _, refused_err, _ = next(r for r in results if r[2] == 2)
    lines = [line for line in refused_err.splitlines() if line.strip()]
    assert len(lines) == 1 and lines[0].startswith("avs: error: ") and "Traceback" not in refused_err
    assert "another avs process" in lines[0] or "not empty" in lines[0]
    # the winner's outputs are whole and belong together
    ticks = list(read_ticks(out / "log.mcap", complete=True))
    assert len(ticks) == 61 and not is_truncated(out / "log.mcap")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["outcome"].startswith("completed")
    assert sorted(p.name for p in out.iterdir()) == ["log.mcap", "scenario.yaml", "summary.json"]


def test_run_refuses_a_non_empty_out_and_force_replaces_it_whole(tmp_path) -> None:
    out = tmp_path / "D"
    (out / "log.mcap").mkdir(parents=True)
    (out / "log.mcap" / "mine.txt").write_text("keep me")
    line = one_line_error(CliRunner().invoke(app, ["run", str(PAPER), *_sets(TINY), "--out", str(out), "-q"]))
    assert "not empty" in line and "--force" in line
    assert (out / "log.mcap" / "mine.txt").read_text() == "keep me"
    args = ["run", str(PAPER), *_sets(TINY), "--out", str(out), "-q", "--no-figures", "--force"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in out.iterdir()) == ["log.mcap", "scenario.yaml", "summary.json"]
    assert len(list(read_ticks(out / "log.mcap"))) == 61
    assert not [p for p in tmp_path.iterdir() if p.name != "D"]  # no build folder left behind


def test_run_never_writes_through_a_symlink_in_its_out_folder(tmp_path) -> None:
    out = tmp_path / "D"
    out.mkdir()
    elsewhere = tmp_path / "elsewhere.json"
    elsewhere.write_text("precious")
    (out / "summary.json").symlink_to(elsewhere)
    line = one_line_error(CliRunner().invoke(app, ["run", str(PAPER), *_sets(TINY), "--out", str(out), "-q"]))
    assert "not empty" in line
    assert elsewhere.read_text() == "precious"


@pytest.mark.parametrize("kind", ["a file", "under a file", "read-only"])
def test_an_unwritable_out_is_one_line_and_exit_2(tmp_path, kind) -> None:
    blocker = tmp_path / "file"
    blocker.write_text("x")
    if kind == "a file":
        out = blocker
    elif kind == "under a file":
        out = blocker / "run"
    else:
        locked = tmp_path / "ro"
        locked.mkdir()
        locked.chmod(0o500)
        out = locked / "run"
        if (locked / "probe").parent.stat().st_uid == 0 and __import__("os").geteuid() == 0:
            pytest.skip("root can write into a read-only folder")
    line = one_line_error(CliRunner().invoke(app, ["run", str(PAPER), *_sets(TINY), "--out", str(out), "-q"]))
    assert str(out.name) in line or str(blocker) in line
    assert blocker.read_text() == "x"


def test_a_scenario_name_that_would_leave_results_is_refused(tmp_path) -> None:
    result = CliRunner().invoke(app, ["run", str(PAPER), *_sets(TINY), "--set", "name=..", "-q"])
    line = one_line_error(result)
    assert "name" in line


def test_a_full_disk_is_one_line_naming_the_log_and_what_it_kept(tmp_path) -> None:
    disk = tmp_path / "disk"
    disk.mkdir()
    mounted = subprocess.run(["mount", "-t", "tmpfs", "-o", "size=40k", "tmpfs", str(disk)], capture_output=True)
    if mounted.returncode != 0:
        pytest.skip("a small tmpfs cannot be mounted here (needs root)")
    try:
        args = ["run", str(PAPER), *_sets(TINY), "--out", str(disk / "run"), "-q", "--no-figures"]
        result = CliRunner().invoke(app, args)
        line = one_line_error(result)
        assert "log.mcap: the disk is full" in line and "complete chunks" in line
        assert (disk / "run" / "scenario.yaml").exists()  # what was written before stays
    finally:
        subprocess.run(["umount", str(disk)], check=False)
