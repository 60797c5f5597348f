"""What the log commands write: `replay --serve` on loopback only and still serving after
logging ends; `--plots`/`--rrd`/`recover --out` never overwrite, never write into the input;
a damaged log is read with one warning line per damaged chunk, recovered without it."""

from __future__ import annotations

import hashlib
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import numpy as np
import pytest
from testkit import PAPER, one_line_error
from typer.testing import CliRunner

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "logio"))
from logio_factories import build_tick  # noqa: E402

from avs_cli.cli import app
from avs_cli.experiment.scenario import load_scenario, resolved_yaml
from avs_cli.logio.mcap_sink import McapSink

runner = CliRunner()
TICKS = 40
AFTER_LOGGING_S = 3.0


@pytest.fixture(scope="module")
def log(tmp_path_factory, short_overrides) -> Path:
    """A 40-tick log of 256x256 noise images (3 chunks) carrying a real (short) scenario."""
    metadata = {"scenario_yaml": resolved_yaml(load_scenario(PAPER, short_overrides)), "avs_version": "test"}
    rng = np.random.default_rng(11)
    path = tmp_path_factory.mktemp("outputs") / "run.mcap"
    with McapSink(path, metadata) as sink:
        for k in range(TICKS):
            sink.write(build_tick(k, rng, shape=(256, 256), noise_image=True))
    return path


def _sha(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _listen_addresses(port: int) -> set[str]:
    """Local addresses with a TCP socket listening on ``port`` (from /proc/net/tcp{,6})."""
    found = set()
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        try:
            lines = Path(table).read_text().splitlines()[1:]
        except OSError:
            continue
        for line in lines:
            local, state = line.split()[1], line.split()[3]
            address, hex_port = local.split(":")
            if state == "0A" and int(hex_port, 16) == port:  # 0A: LISTEN
                if len(address) == 8:
                    found.add(socket.inet_ntop(socket.AF_INET, bytes.fromhex(address)[::-1]))
                else:
                    found.add(address)
    return found


def test_replay_serve_listens_on_loopback_only_and_keeps_serving_after_logging_ends(log) -> None:
    pytest.importorskip("rerun", reason="rerun-sdk not installed (a dependency of avs)")
    web, grpc = _free_port(), _free_port()
    proc = subprocess.Popen(
        [sys.executable, "-c", "from avs_cli.cli import main; main()", "replay", str(log),
         "--serve", "--web-port", str(web), "--grpc-port", str(grpc)],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    try:
        deadline = time.monotonic() + 60
        lines: list[str] = []
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            lines.append(line)
            if "logged" in line or not line:
                break
        assert any(f"logged {TICKS} ticks" in line for line in lines), lines
        assert not any("warning" in line for line in lines), lines
        time.sleep(AFTER_LOGGING_S)  # the old in-process server was gone ~0.5 s after this
        assert proc.poll() is None
        assert _listen_addresses(web) == {"127.0.0.1"} and _listen_addresses(grpc) == {"127.0.0.1"}
        with urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=10) as answer:
            assert answer.status == 200
        with socket.create_connection(("127.0.0.1", grpc), timeout=5):
            pass
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
    assert proc.returncode == 0
    assert not _listen_addresses(web) and not _listen_addresses(grpc)  # the server went with us


def test_replay_plots_refuses_a_non_empty_folder_and_the_input_folder(log, tmp_path) -> None:
    before = _sha(log)
    taken = tmp_path / "figs"
    taken.mkdir()
    (taken / "notes.txt").write_text("keep me")
    assert "not empty" in one_line_error(runner.invoke(app, ["replay", str(log), "--plots", str(taken)]))
    assert sorted(p.name for p in taken.iterdir()) == ["notes.txt"]
    assert "holds the input" in one_line_error(runner.invoke(app, ["replay", str(log), "--plots", str(log.parent)]))
    result = runner.invoke(app, ["replay", str(log), "--plots", str(tmp_path / "new")])
    assert result.exit_code == 0, result.output
    assert sorted(p.name for p in (tmp_path / "new").iterdir()) == ["affine.png", "points.png"]
    assert _sha(log) == before


def test_replay_rrd_refuses_an_existing_file_and_writes_a_new_one_whole(log, tmp_path) -> None:
    pytest.importorskip("rerun", reason="rerun-sdk not installed (a dependency of avs)")
    existing = tmp_path / "old.rrd"
    existing.write_text("keep me")
    assert "exists" in one_line_error(runner.invoke(app, ["replay", str(log), "--rrd", str(existing)]))
    assert existing.read_text() == "keep me"
    fresh = tmp_path / "new.rrd"
    result = runner.invoke(app, ["replay", str(log), "--rrd", str(fresh)])
    assert result.exit_code == 0, result.output
    assert fresh.stat().st_size > 10_000
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no temp left


def test_a_damaged_log_replays_with_one_warning_line_and_recovers_without_the_chunk(log, tmp_path) -> None:
    from mcap.reader import make_reader

    with open(log, "rb") as f:
        chunk = make_reader(f).get_summary().chunk_indexes[1]
    data = bytearray(log.read_bytes())
    data[chunk.chunk_start_offset + chunk.chunk_length // 2] ^= 0x01
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    before = _sha(bad)
    result = runner.invoke(app, ["replay", str(bad), "--plots", str(tmp_path / "figs")])
    assert result.exit_code == 0, result.output
    warnings = [line for line in result.output.splitlines() if line.startswith("avs: warning:")]
    assert len(warnings) == 1 and "chunk 1 (ticks " in warnings[0] and "failed its CRC; skipped" in warnings[0]
    assert "Traceback" not in result.output
    result = runner.invoke(app, ["recover", str(bad), "--out", str(tmp_path / "fixed.mcap")])
    assert result.exit_code == 0, result.output
    assert "chunk 1 failed its CRC, kept out" in result.output
    clean = runner.invoke(app, ["replay", str(tmp_path / "fixed.mcap"), "--plots", str(tmp_path / "figs2")])
    assert clean.exit_code == 0 and "warning" not in clean.output, clean.output
    assert _sha(bad) == before


def test_recover_onto_a_hard_link_of_its_input_is_one_line_and_the_input_is_whole(log, tmp_path) -> None:
    source = tmp_path / "t.mcap"
    source.write_bytes(log.read_bytes())
    before = _sha(source)
    (tmp_path / "hard.mcap").hardlink_to(source)
    line = one_line_error(runner.invoke(app, ["recover", str(source), "--out", str(tmp_path / "hard.mcap")]))
    assert "the same file" in line
    assert _sha(source) == before and source.stat().st_size == log.stat().st_size


def test_reprocess_refuses_a_damaged_log_in_one_line_and_writes_nothing(log, tmp_path) -> None:
    from mcap.reader import make_reader

    with open(log, "rb") as f:
        chunk = make_reader(f).get_summary().chunk_indexes[1]
    data = bytearray(log.read_bytes())
    data[chunk.chunk_start_offset + chunk.chunk_length // 2] ^= 0x01
    bad = tmp_path / "in" / "bad.mcap"
    bad.parent.mkdir()
    bad.write_bytes(bytes(data))
    before = _sha(bad)
    for extra in ([], ["--no-log"]):
        line = one_line_error(runner.invoke(app, ["reprocess", str(bad), "--out", str(tmp_path / "re"), "-q", *extra]))
        assert "chunk 1" in line and "failed its CRC" in line and "every tick" in line
        assert not (tmp_path / "re").exists()
    assert _sha(bad) == before


def test_inspect_counts_what_the_chunks_hold_and_names_a_damaged_chunk(log, tmp_path) -> None:
    from mcap.reader import make_reader

    with open(log, "rb") as f:
        chunk = make_reader(f).get_summary().chunk_indexes[1]
    data = bytearray(log.read_bytes())
    data[chunk.chunk_start_offset + chunk.chunk_length // 2] ^= 0x01
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(bytes(data))
    result = runner.invoke(app, ["inspect", str(bad)])
    assert result.exit_code == 0, result.output
    warnings = [line for line in result.output.splitlines() if line.startswith("avs: warning:")]
    assert len(warnings) == 1 and "chunk 1 (t = " in warnings[0] and "not counted" in warnings[0]
    row = next(line for line in result.output.splitlines() if "/camera/image " in line + " ")
    assert f"{TICKS}" not in row.split()  # the summary section's 40 is not what the file holds


def test_inspect_of_a_ros2_bag_counts_its_storage_and_says_when_the_metadata_disagrees(tmp_path) -> None:
    import shutil

    from avs_cli.logio.sinks import open_sink

    metadata = {"scenario_yaml": resolved_yaml(load_scenario(PAPER, [])), "avs_version": "test"}
    rng = np.random.default_rng(3)
    for folder, count in (("long", 12), ("short", 3)):
        (tmp_path / folder).mkdir()
        with open_sink("rosbag2", tmp_path / folder / "bag", metadata, "mcap") as sink:
            for k in range(count):
                sink.write(build_tick(k, rng, shape=(32, 32)))
    mixed = tmp_path / "long" / "bag"
    shutil.copy(tmp_path / "short" / "bag" / "metadata.yaml", mixed / "metadata.yaml")
    result = runner.invoke(app, ["inspect", str(mixed)])
    assert result.exit_code == 0, result.output
    warnings = [line for line in result.output.splitlines() if line.startswith("avs: warning:")]
    expected = "/camera/image: the bag's metadata says 3 messages, its storage holds 12"
    assert any(expected in w for w in warnings), result.output
    row = next(line for line in result.output.splitlines() if "/camera/image " in line + " ")
    assert "12" in row.split()
