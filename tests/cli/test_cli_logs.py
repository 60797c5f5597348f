"""avs inspect / recover / replay on logs of every format, a killed run, and bad input."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from mcap.reader import make_reader
from testkit import one_line_error
from typer.testing import CliRunner

from avs_cli.cli import app
from avs_cli.experiment.scenario import load_scenario, resolved_yaml
from avs_cli.logio.reader import is_truncated, read_ticks
from avs_cli.logio.sinks import open_sink

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "logio"))
from logio_factories import build_tick  # noqa: E402

runner = CliRunner()
ROOT = Path(__file__).resolve().parents[2]
PAPER = ROOT / "scenarios" / "hosoda1998.yaml"
TICKS = 30
PERIOD_S = 0.033
FORMATS = {"mcap": "log.mcap", "rosbag2": "log_rosbag2", "rosbag1": "log.bag"}




@pytest.fixture(scope="module")
def logs(tmp_path_factory, short_overrides) -> dict[str, Path]:
    """One synthetic 30-tick log per format, carrying a real (short) scenario."""
    yaml_text = resolved_yaml(load_scenario(PAPER, short_overrides))
    metadata = {"scenario_yaml": yaml_text, "avs_version": "test"}
    rng = np.random.default_rng(5)
    ticks = [build_tick(k, rng, shape=(64, 64)) for k in range(TICKS)]
    folder = tmp_path_factory.mktemp("cli_logs")
    paths = {}
    for fmt, name in FORMATS.items():
        paths[fmt] = folder / name
        with open_sink(fmt, paths[fmt], metadata) as sink:
            for tick in ticks:
                sink.write(tick)
    paths["scenario"] = folder / "scenario.yaml"
    paths["scenario"].write_text(yaml_text)
    return paths


@pytest.mark.parametrize("fmt", FORMATS)
def test_inspect_shows_format_topics_rates_scenario_and_a_complete_ending(logs, fmt):
    result = runner.invoke(app, ["inspect", str(logs[fmt])])
    assert result.exit_code == 0, result.output
    text = " ".join(result.output.split())
    assert f": {fmt}, 0.957 s simulated" in text
    assert "/camera/image" in text and "/truth/step" in text and "30.30" in text
    assert "scenario hosoda1998" in text and "law = eq14" in text and "K_a = [0.03, 0.03, 0.8, 1.5]" in text
    assert "run ended: ended early (30 of 182 ticks" in text  # synthetic: fewer than 6 s


@pytest.mark.parametrize("fmt", FORMATS)
def test_inspect_scenario_prints_the_embedded_yaml_so_it_can_be_run_again(logs, fmt, tmp_path):
    result = runner.invoke(app, ["inspect", str(logs[fmt]), "--scenario"])
    assert result.exit_code == 0, result.output
    assert result.output == logs["scenario"].read_text()
    (tmp_path / "again.yaml").write_text(result.output)
    assert resolved_yaml(load_scenario(tmp_path / "again.yaml")) == result.output


@pytest.mark.parametrize("fmt", FORMATS)
def test_replay_plots_writes_the_summary_figures_from_any_format(logs, fmt, tmp_path):
    result = runner.invoke(app, ["replay", str(logs[fmt]), "--plots", str(tmp_path / "fig")])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "fig" / "affine.png").stat().st_size > 10_000
    assert (tmp_path / "fig" / "points.png").stat().st_size > 10_000


def rrd_contents(path: Path) -> dict[str, list[int]]:
    """Entity path → its sim_time stamps [ns] in a rerun recording."""
    from rerun.chunk import RrdReader

    out: dict[str, list[int]] = {}
    for chunk in RrdReader(path).stream():
        if "sim_time" in chunk.timeline_names:
            times = chunk.to_record_batch().column("sim_time").cast("int64").to_pylist()
            out.setdefault(chunk.entity_path, []).extend(times)
    return out


def test_replay_rrd_records_every_entity_over_the_selected_simulated_time(logs, tmp_path):
    pytest.importorskip("rerun", reason="rerun-sdk not installed (a dependency of avs)")
    rrd = tmp_path / "run.rrd"
    result = runner.invoke(
        app, ["replay", str(logs["rosbag1"]), "--rrd", str(rrd), "--start", "0.1", "--end", "0.5"]
    )
    assert result.exit_code == 0, result.output
    contents = rrd_contents(rrd)
    for entity in (
        "/world/camera/image", "/world/camera/image/tracked", "/world/camera/image/templates",
        "/features/d_x", "/features/phi", "/features/desired/lambda", "/errors/point_1",
        "/command/recorded/S1", "/command/applied/W2", "/jacobian/J_a_hat", "/jacobian/J_x_true",
        "/jacobian/error/J_a", "/world/camera", "/world/target", "/joints/S3",
    ):
        assert entity in contents, entity
    # ticks 4..15 (0.132 .. 0.495 s from the first tick), timeline from the first selected tick
    times = sorted(contents["/world/camera/image"])
    assert len(times) == 12
    assert times[0] == 0 and times[-1] == pytest.approx(11 * PERIOD_S * 1e9)


def test_replay_topics_selects_what_is_recorded(logs, tmp_path):
    pytest.importorskip("rerun", reason="rerun-sdk not installed (a dependency of avs)")
    rrd = tmp_path / "images.rrd"
    result = runner.invoke(app, ["replay", str(logs["mcap"]), "--rrd", str(rrd), "--topics", "/camera/image"])
    assert result.exit_code == 0, result.output
    assert set(rrd_contents(rrd)) == {"/world/camera/image"}


@pytest.fixture(scope="module")
def cut_log(tmp_path_factory, logs) -> Path:
    """A 2-chunk MCAP (40 ticks of 256x256 noise) cut in its second chunk: a killed run."""
    folder = tmp_path_factory.mktemp("cut")
    rng = np.random.default_rng(6)
    metadata = {"scenario_yaml": logs["scenario"].read_text()}
    with open_sink("mcap", folder / "full.mcap", metadata) as sink:
        for k in range(40):
            sink.write(build_tick(k, rng, shape=(256, 256), noise_image=True))
    cut = folder / "cut.mcap"
    cut.write_bytes((folder / "full.mcap").read_bytes()[: 1_600_000])
    return cut


def test_inspect_says_a_log_without_footer_is_truncated_and_recover_completes_it(cut_log, tmp_path):
    cut = cut_log
    result = runner.invoke(app, ["inspect", str(cut)])
    assert result.exit_code == 0, result.output
    text = " ".join(result.output.split())
    assert "run ended: truncated" in text and "avs recover" in text
    fixed = tmp_path / "fixed.mcap"
    result = runner.invoke(app, ["recover", str(cut), "--out", str(fixed)])
    assert result.exit_code == 0, result.output
    assert not is_truncated(fixed)
    with open(fixed, "rb") as f:
        summary = make_reader(f).get_summary()
    assert summary is not None and summary.statistics is not None
    assert len(list(read_ticks(fixed))) == len(list(read_ticks(cut))) > 0


def no_avs_topics(folder: Path) -> Path:
    from mcap.writer import Writer

    path = folder / "other.mcap"
    with open(path, "wb") as f:
        writer = Writer(f)
        writer.start()
        schema = writer.register_schema("x", "jsonschema", b"{}")
        channel = writer.register_channel("/other", "json", schema)
        writer.add_message(channel, 1, b"{}", 1)
        writer.finish()
    return path


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda d: d / "missing.mcap", "no such log"),
        (lambda d: (d / "notes.txt").write_text("hello") and d / "notes.txt", "is not an MCAP file or a ROS bag"),
        (lambda d: (d / "empty.mcap").write_bytes(b"") or d / "empty.mcap", "is empty"),
        (lambda d: (d / "plain").mkdir() or d / "plain", "not a ROS 2 bag"),
        (no_avs_topics, "none of the avs topics"),
    ],
    ids=["missing", "other kind", "empty", "plain folder", "no avs topics"],
)
@pytest.mark.parametrize("command", [["inspect"], ["replay", "--plots", "figs"]])
def test_bad_input_is_one_line_and_exit_2(tmp_path, make, message, command):
    path = make(tmp_path)
    args = [command[0], str(path), *command[1:]]
    assert message in one_line_error(runner.invoke(app, args))


def test_replay_without_an_output_is_one_line_and_exit_2(logs):
    assert "nothing to do" in one_line_error(runner.invoke(app, ["replay", str(logs["mcap"])]))


def test_replay_of_an_unknown_topic_is_one_line_and_exit_2(logs, tmp_path):
    line = one_line_error(
        runner.invoke(app, ["replay", str(logs["mcap"]), "--plots", str(tmp_path), "--topics", "/nope"])
    )
    assert "unknown topic(s) /nope" in line


def test_a_log_cut_before_its_first_chunk_is_one_line_and_exit_2(cut_log, tmp_path):
    early = tmp_path / "early.mcap"
    early.write_bytes(cut_log.read_bytes()[:5000])
    assert "before its first complete chunk" in one_line_error(runner.invoke(app, ["inspect", str(early)]))


def test_recover_refuses_to_overwrite_its_input(cut_log):
    cut = cut_log
    assert "overwrite its input" in one_line_error(runner.invoke(app, ["recover", str(cut), "--out", str(cut)]))


@pytest.mark.parametrize(("fmt", "fixed_name"), [("mcap", "fixed.mcap"), ("rosbag1", "fixed.bag")])
def test_a_run_killed_half_way_can_be_inspected_replayed_and_recovered(tmp_path, short_overrides, fmt, fixed_name):
    out = tmp_path / "killed"
    overrides = [o for o in short_overrides if not o.startswith("duration_s")] + ["duration_s=60"]
    args = [sys.executable, "-c", "from avs_cli.cli import main; main()", "run", str(PAPER),
            "--quiet", "--no-figures", "--out", str(out), "--log-format", fmt]
    for o in overrides:
        args += ["--set", o]
    process = subprocess.Popen(args, cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    log = out / FORMATS[fmt]
    try:
        deadline = time.monotonic() + 40.0
        # a few 1 MiB chunks (compressed) on disk: ~80 ticks at 160x160
        while time.monotonic() < deadline and (not log.exists() or log.stat().st_size < 250_000):
            assert process.poll() is None, "the run ended before it could be killed"
            time.sleep(0.05)
    finally:
        os.kill(process.pid, signal.SIGKILL)
        process.wait()
    assert is_truncated(log)
    result = runner.invoke(app, ["inspect", str(log)])
    assert result.exit_code == 0, result.output
    assert "run ended: truncated" in " ".join(result.output.split())
    result = runner.invoke(app, ["replay", str(log), "--plots", str(tmp_path / "figs")])
    assert result.exit_code == 0, result.output
    assert (tmp_path / "figs" / "affine.png").exists()
    fixed = tmp_path / fixed_name
    result = runner.invoke(app, ["recover", str(log), "--out", str(fixed)])
    assert result.exit_code == 0, result.output
    assert not is_truncated(fixed)
    assert len(list(read_ticks(fixed))) == len(list(read_ticks(log))) > 40


@pytest.mark.parametrize(("fmt", "storage"), [("rosbag2", "sqlite3"), ("rosbag1", None)])
def test_run_writes_the_log_format_it_is_asked_for(tmp_path, short_overrides, fmt, storage):
    overrides = [o for o in short_overrides if not o.startswith(("duration_s", "target.motions"))]
    overrides += ["duration_s=0.5", "target.motions=[]"]
    args = ["run", str(PAPER), "--quiet", "--no-figures", "--out", str(tmp_path), "--log-format", fmt]
    args += ["--storage", storage] if storage else []
    for o in overrides:
        args += ["--set", o]
    result = runner.invoke(app, args)
    assert result.exit_code == 0, result.output
    log = tmp_path / FORMATS[fmt]
    assert len(list(read_ticks(log))) == 15
    if storage:
        assert list(log.glob("*.db3"))


def _free_port() -> int:
    import socket

    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_replay_serve_serves_a_web_viewer_on_localhost_until_interrupted(logs):
    pytest.importorskip("rerun", reason="rerun-sdk not installed (a dependency of avs)")
    import urllib.request

    web, grpc = _free_port(), _free_port()
    proc = subprocess.Popen(
        [sys.executable, "-c", "from avs_cli.cli import main; main()", "replay", str(logs["mcap"]),
         "--serve", "--web-port", str(web), "--grpc-port", str(grpc)],
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )
    try:
        deadline = time.monotonic() + 60
        lines = []
        while time.monotonic() < deadline:
            line = proc.stdout.readline()
            lines.append(line)
            if "logged" in line or not line:
                break
        assert any(f"127.0.0.1:{web}" in line for line in lines), lines
        with urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=10) as answer:
            assert answer.status == 200
    finally:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(timeout=20)
        except subprocess.TimeoutExpired:
            proc.kill()
    assert proc.returncode == 0
