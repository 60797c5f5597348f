"""Cost of each log format at the paper's 512 x 512 mono8: write, size, read-back, memory.

Run: python benchmarks/log_formats.py [TICKS] [LONG_TICKS]. For each format (MCAP, ROS 2 bag
with MCAP and with sqlite3 storage, ROS 1 bag) it writes TICKS (default 300) synthetic ticks
with render-like images (smooth gradient, four dark discs, grey-level noise std 2) and prints:
per-tick write cost [ms] (median and mean of ``sink.write``, serialisation and compression
included, one core; every topic an ``avs run`` log has: CameraInfo, the arm's eight link
transforms on /tf, the image overlays, the once-per-log /tf_static and /robot_description),
bytes per tick, read-back ticks per second (``read_ticks``, every image touched), and memory
flatness: the resident set size [MiB] after 10 % and after 100 % of a
LONG_TICKS-tick run (default 3000, ~100 s at 30 Hz), each format in a fresh process.
Targets: <= 2 ms per tick written; >= 1,000 ticks/s read back for MCAP; flat memory.
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from avs_cli.core.records import ServoStep
from avs_cli.logio.convert import camera_static_transforms
from avs_cli.logio.reader import read_ticks
from avs_cli.logio.records import CameraModel, FrameTransform, JointState, Scene, Tick, TruthStep
from avs_cli.logio.sinks import open_sink

SHAPE = (512, 512)
PERIOD_NS = 33_000_000
START_NS = 1_700_000_000_000_000_000
#: (label, format, rosbag2 storage, log name)
VARIANTS = (
    ("mcap", "mcap", "mcap", "log.mcap"),
    ("rosbag2 (mcap)", "rosbag2", "mcap", "log_rosbag2"),
    ("rosbag2 (sqlite3)", "rosbag2", "sqlite3", "log_rosbag2"),
    ("rosbag1 (lz4)", "rosbag1", "mcap", "log.bag"),
)
ARM = ("S1", "S2", "S3", "E1", "E2", "W1", "W2")
CONTROLLED = ("S1", "S2", "E1", "E2", "W1", "W2")
METADATA = {"scenario_yaml": "name: benchmark\n", "avs_version": "benchmark"}
LINKS = ("base_link", "S1_link", "S2_link", "S3_link", "E1_link", "E2_link", "W1_link", "W2_link", "flange")
SCENE = Scene(
    camera=CameraModel(
        K=np.array([[703.0, 0.0, 255.5], [0.0, 703.0, 255.5], [0.0, 0.0, 1.0]]),
        width_px=SHAPE[1],
        height_px=SHAPE[0],
    ),
    static_transforms=(
        FrameTransform("world", "base_link", np.eye(4)),
        *camera_static_transforms("flange", np.eye(4)),
    ),
    robot_description="<robot name='pa10'/>" * 200,  # about the URDF's size
    template_px=21,
)


def render_like(rng: np.random.Generator) -> np.ndarray:
    rows, cols = np.mgrid[0 : SHAPE[0], 0 : SHAPE[1]]
    image = 120.0 + 60.0 * cols / SHAPE[1] + 20.0 * rows / SHAPE[0]
    for centre in rng.uniform(0.3, 0.7, size=(4, 2)) * SHAPE:
        image[(rows - centre[0]) ** 2 + (cols - centre[1]) ** 2 < 15.0**2] = 20.0
    image += rng.normal(0.0, 2.0, size=SHAPE)
    return np.clip(image, 0, 255).astype(np.uint8)


def make_ticks(rng: np.random.Generator, images: list[np.ndarray], count: int):
    n, P = len(CONTROLLED), 4
    for k in range(count):
        servo = ServoStep(
            step=k, points=rng.uniform(0, 512, (P, 2)), points_desired=rng.uniform(0, 512, (P, 2)),
            affine=rng.normal(size=4), affine_desired=np.array([0.0, 0.0, 1.0, 0.0]),
            affine_valid=True, J_a_hat=rng.normal(size=(4, n)), J_x_hat=rng.normal(size=(2 * P, n)),
            command=rng.normal(size=n), command_applied=rng.normal(size=n),
            tracker_scores=rng.uniform(0, 30, P), tracker_lost=np.zeros(P, bool),
        )
        truth = TruthStep(k, rng.uniform(0, 512, (P, 2)), rng.normal(size=(4, n)), rng.normal(size=(2 * P, n)))
        yield Tick(
            stamp_ns=START_NS + k * PERIOD_NS, image=images[k % len(images)],
            joints=JointState(ARM, rng.normal(size=7), rng.normal(size=7)),
            w_T_c=np.eye(4), w_T_t=np.eye(4), servo=servo, truth=truth,
            controlled_joints=CONTROLLED, joint_unit="deg", angle_unit="deg",
            transforms=tuple(
                FrameTransform(parent, child, np.eye(4)) for parent, child in zip(LINKS, LINKS[1:])
            ),
        )


def size_of(path: Path) -> int:
    return sum(p.stat().st_size for p in path.rglob("*")) if path.is_dir() else path.stat().st_size


def rss_mib() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096 / 2**20


def measure(fmt: str, storage: str, name: str, count: int, folder: Path) -> dict:
    rng = np.random.default_rng(0)
    images = [render_like(rng) for _ in range(16)]  # the scene changes, as in a run
    ticks = list(make_ticks(rng, images, count))
    path = folder / name
    if path.exists():
        shutil.rmtree(path) if path.is_dir() else path.unlink()
    durations = []
    with open_sink(fmt, path, METADATA, storage, SCENE) as sink:
        for tick in ticks:
            t0 = time.perf_counter()
            sink.write(tick)
            durations.append(time.perf_counter() - t0)
    t0 = time.perf_counter()
    read = sum(int(t.image[0, 0] >= 0) for t in read_ticks(path))
    read_s = time.perf_counter() - t0
    assert read == count
    return {
        "write_ms_median": 1e3 * float(np.median(durations)),
        "write_ms_mean": 1e3 * float(np.mean(durations)),
        "bytes_per_tick": size_of(path) / count,
        "read_ticks_per_s": count / read_s,
    }


def memory(fmt: str, storage: str, name: str, count: int, folder: Path) -> dict:
    rng = np.random.default_rng(1)
    images = [render_like(rng) for _ in range(16)]
    samples = {}
    with open_sink(fmt, folder / name, METADATA, storage, SCENE) as sink:
        for k, tick in enumerate(make_ticks(rng, images, count)):
            sink.write(tick)
            if k + 1 in (count // 10, count):
                samples[k + 1] = rss_mib()
    return {"rss_mib_at_10pct": samples[count // 10], "rss_mib_at_end": samples[count]}


def main() -> None:
    if len(sys.argv) > 1 and sys.argv[1] == "--memory":
        _, _, fmt, storage, name, count, folder = sys.argv
        print(json.dumps(memory(fmt, storage, name, int(count), Path(folder))))
        return
    count = int(sys.argv[1]) if len(sys.argv) > 1 else 300
    long_count = int(sys.argv[2]) if len(sys.argv) > 2 else 3000
    print(f"{count} ticks at {SHAPE[0]}x{SHAPE[1]} mono8; memory over {long_count} ticks")
    header = (f"{'format':<20}{'write ms med':>13}{'mean':>8}{'KiB/tick':>10}{'read ticks/s':>14}"
              f"{'RSS MiB 10%→100%':>20}")
    print(header)
    for label, fmt, storage, name in VARIANTS:
        with tempfile.TemporaryDirectory() as tmp:
            r = measure(fmt, storage, name, count, Path(tmp))
        with tempfile.TemporaryDirectory() as tmp:
            done = subprocess.run(
                [sys.executable, __file__, "--memory", fmt, storage, name, str(long_count), tmp],
                capture_output=True, text=True, check=True,
            )
            m = json.loads(done.stdout)
        print(
            f"{label:<20}{r['write_ms_median']:>13.2f}{r['write_ms_mean']:>8.2f}"
            f"{r['bytes_per_tick'] / 1024:>10.1f}{r['read_ticks_per_s']:>14.0f}"
            f"{m['rss_mib_at_10pct']:>11.0f} → {m['rss_mib_at_end']:.0f}"
        )


if __name__ == "__main__":
    main()
