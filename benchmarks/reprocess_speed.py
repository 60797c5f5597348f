"""Time the offline side on the paper run at 512 x 512: re-runs, many gain sets, start-up, replay.

Run: python benchmarks/reprocess_speed.py [LOG] [--repeats N]. Without LOG it first records the
paper run (scenarios/hosoda1998.yaml, 84 s, 2545 ticks) into a temporary folder. Every row is
the median of N runs (default 3), ratios are measured in the same run. Rows (issue 9 targets):

- decoding the frames a re-run needs (image + /avs/step), ms per frame;
- one re-run in-process (avs reprocess without log or figure), ms per frame (<= 0.33 ms);
  and where its time goes (decode, tracker, features + estimator + controller, the rest);
- reprocess_many over K = 1 and K = 100 gain sets (avs compare --offline's engine) and the
  ratio K = 100 / one re-run (<= 3), the three timed round by round and the ratios the medians
  of the per-round ones (a change of the machine's speed between them skewed them once: 3.45x
  where the rounds a minute later gave 2.5x);
- ``avs reprocess LOG --no-log`` as a subprocess, wall clock incl. start-up, as a multiple of
  real time (>= 50x);
- ``avs --help`` as a subprocess (<= 0.3 s);
- ``avs replay LOG --rrd F`` as a subprocess (<= 3 s).

With ``--reads`` it measures only the log-reading side, each row in fresh processes, as wall
clock and CPU time (``time.process_time``; a subprocess's user + system time), medians of N,
with the load average before and after: ``read_ticks``, ``read_recorded_ticks`` and
``read_servo_frames`` over LOG and over copies of its ticks written as a ROS 2 bag (MCAP and
sqlite3 storage) and a ROS 1 bag, then ``avs replay LOG --rrd F`` and ``avs reprocess LOG
--no-log``. ``--against DIR`` runs every row also with the ``avs_cli`` package in DIR (e.g.
``git archive REV avs_cli | tar -x -C DIR``) first on ``PYTHONPATH``, alternating with this
tree round by round, and prints both and their ratio.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from avs_cli.core.step import initial_state, servo_update, track_image
from avs_cli.experiment import build
from avs_cli.experiment.reprocess import recorded_scenario, reprocess, reprocess_many
from avs_cli.logio.frames import read_servo_frames

PAPER = Path(__file__).resolve().parents[1] / "scenarios" / "hosoda1998.yaml"
AVS = Path(sys.executable).with_name("avs")


def gain_sets(k: int) -> list[list[str]]:
    """K gain sets: the paper's K_a scaled by factors log-spaced over 0.3x..3x."""
    base = np.array([0.03, 0.03, 0.8, 1.5])
    return [[f"controller.K_a={list(map(float, base * f))}"] for f in np.geomspace(0.3, 3.0, k)]


def median_s(fn: Callable[[], object], repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def run(args: list[str]) -> None:
    subprocess.run([str(AVS), *args], check=True, capture_output=True)


def stages(log: Path) -> dict[str, float]:
    """Seconds per stage of one re-run (decode, tracker, the rest of the servo step)."""
    _, scenario = recorded_scenario(log)
    params = build.servo_params(scenario)
    decode = track = update = 0.0
    state = None
    applied = None
    frames = iter(read_servo_frames(log))
    while True:
        t0 = time.perf_counter()
        frame = next(frames, None)
        t1 = time.perf_counter()
        decode += t1 - t0
        if frame is None:
            break
        if state is None:
            state = initial_state(np.asarray(frame.image), params)
        t1 = time.perf_counter()
        tracked = track_image(state.tracker, frame.image, params)
        t2 = time.perf_counter()
        state, _ = servo_update(state, tracked, params, applied)
        t3 = time.perf_counter()
        track += t2 - t1
        update += t3 - t2
        applied = frame.servo.command_applied
    return {"decode (image + /avs/step)": decode, "tracker": track, "features + estimator + controller": update}


def main(log: Path, out: Path, repeats: int) -> None:
    frames = sum(1 for _ in read_servo_frames(log))
    _, scenario = recorded_scenario(log)
    period_ms = 1e3 * scenario.period_s
    real_s = frames * scenario.period_s
    print(f"{log.name}: {frames} recorded frames ({real_s:.1f} s simulated); medians of {repeats}")

    def per_frame(name: str, seconds: float, target: str = "") -> None:
        ms = 1e3 * seconds / frames
        print(f"{name:>52}: {seconds:7.2f} s {ms:7.3f} ms/frame {period_ms / ms:7.1f}x real time  {target}")

    counter = iter(range(10**6))
    # the one re-run and the K = 1 and K = 100 re-runs round by round, so that a change of the
    # machine's speed hits all three alike; the ratios are the medians of the per-round ratios
    rounds: dict[str, list[float]] = {"one": [], "k1": [], "k100": []}
    for _ in range(repeats):
        for name, fn in (("one", lambda: reprocess(log, out_dir=out / f"a{next(counter)}", write_log=False,
                                                   figure=False)),
                         ("k1", lambda: reprocess_many(log, gain_sets(1))),
                         ("k100", lambda: reprocess_many(log, gain_sets(100)))):
            rounds[name].append(median_s(fn, 1))
    one, k1, k100 = (statistics.median(rounds[name]) for name in ("one", "k1", "k100"))
    per_frame("decode only", median_s(lambda: sum(1 for _ in read_servo_frames(log)), repeats))
    per_frame("re-run in-process (no log, no figure)", one, "(target <= 0.33 ms/frame)")
    for name, seconds in stages(log).items():
        per_frame(f"  of which {name}", seconds)
    per_frame("reprocess_many K = 1", k1)
    per_frame("reprocess_many K = 100 (stacked)", k100)

    def ratio(a: str, b: str) -> str:
        per_round = [x / y for x, y in zip(rounds[a], rounds[b])]
        return f"{statistics.median(per_round):7.2f}x (per round {min(per_round):.2f}-{max(per_round):.2f})"

    print(f"{'K = 100 / K = 1':>52}: {ratio('k100', 'k1')}")
    print(f"{'K = 100 / one re-run':>52}: {ratio('k100', 'one')}  (target <= 3)")
    cli = median_s(lambda: run(["reprocess", str(log), "--no-log", "-q", "--out", str(out / f"c{next(counter)}")]),
                   repeats)
    print(f"{'avs reprocess LOG --no-log (subprocess)':>52}: {cli:7.2f} s {real_s / cli:7.1f}x real time  "
          "(target >= 50x)")
    help_s = median_s(lambda: run(["--help"]), repeats)
    print(f"{'avs --help (subprocess)':>52}: {help_s:7.2f} s  (target <= 0.3 s)")
    replay = median_s(lambda: run(["replay", str(log), "--rrd", str(out / f"r{next(counter)}.rrd")]), repeats)
    print(f"{'avs replay LOG --rrd F (subprocess)':>52}: {replay:7.2f} s  (target <= 3 s)")


# -- --reads: the log-reading side, this tree against another ----------------------------

#: The readers timed by --reads, by name.
READERS = ("read_ticks", "read_recorded_ticks", "read_servo_frames")
#: (label, format, rosbag2 storage, name) of the copies of LOG the readers are timed on too.
COPIES = (("ROS 2 bag (mcap)", "rosbag2", "mcap", "copy_rosbag2"),
          ("ROS 2 bag (sqlite3)", "rosbag2", "sqlite3", "copy_rosbag2_sqlite3"),
          ("ROS 1 bag", "rosbag1", "mcap", "copy.bag"))


def write_copies(log: Path, folder: Path) -> dict[str, Path]:
    """LOG's ticks written by this tree's sinks in every other format (without the scene)."""
    from avs_cli.logio.reader import read_metadata, read_ticks
    from avs_cli.logio.sinks import open_sink

    metadata = read_metadata(log)
    paths = {"MCAP (the log)": log}
    for label, fmt, storage, name in COPIES:
        paths[label] = folder / name
        with open_sink(fmt, paths[label], metadata, storage) as sink:  # type: ignore[arg-type]
            for tick in read_ticks(log):
                sink.write(tick)
    return paths


def one_read(reader_name: str, path: Path) -> None:
    """(inner) Print [ticks, wall s, CPU s] of one pass of ``reader_name`` over ``path``."""
    from avs_cli.logio import frames, reader

    fn = getattr(frames if reader_name == "read_servo_frames" else reader, reader_name)
    wall, cpu = time.perf_counter(), time.process_time()
    ticks = sum(1 for _ in fn(path))
    print(json.dumps([ticks, time.perf_counter() - wall, time.process_time() - cpu]))


def in_tree(tree: Path | None, args: list[str]) -> tuple[str, float, float]:
    """Run ``args`` with ``tree``'s avs_cli first on the path (None: this tree); (stdout, wall
    s, the child's CPU s)."""
    env = dict(os.environ)
    if tree is not None:
        env["PYTHONPATH"] = os.pathsep.join([str(tree), env.get("PYTHONPATH", "")])
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    done = subprocess.run(args, check=True, capture_output=True, text=True, env=env, cwd=tempfile.gettempdir())
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return done.stdout, wall, cpu


def reads_main(log: Path, out: Path, repeats: int, against: Path | None) -> None:
    trees: dict[str, Path | None] = {"this tree": None}
    if against is not None:
        trees = {"against": against.resolve(), "this tree": None}
    load = os.getloadavg()
    print(f"{log.name}; medians of {repeats} fresh processes per row; load average {load[0]:.2f} {load[1]:.2f}")
    paths = write_copies(log, out)
    script = str(Path(__file__).resolve())
    counter = iter(range(10**6))
    rows: list[tuple[str, list[str] | Callable[[], list[str]]]] = []
    for label, path in paths.items():
        for name in READERS:
            rows.append((f"{name} {label}", [sys.executable, script, "--one-read", name, str(path)]))
    rows.append(("avs replay LOG --rrd F",
                 lambda: [str(AVS), "replay", str(log), "--rrd", str(out / f"r{next(counter)}.rrd")]))
    rows.append(("avs reprocess LOG --no-log",
                 lambda: [str(AVS), "reprocess", str(log), "--no-log", "-q", "--out", str(out / f"p{next(counter)}")]))
    print(f"{'row':>40} " + " ".join(f"{tree:>32}" for tree in trees) + ("     ratio" if against else ""))
    for row, command in rows:
        walls: dict[str, list[float]] = {tree: [] for tree in trees}
        cpus: dict[str, list[float]] = {tree: [] for tree in trees}
        ticks = 0
        for _ in range(repeats):
            for tree_name, tree in trees.items():  # alternating, round by round
                args = command() if callable(command) else command
                stdout, wall, cpu = in_tree(tree, args)
                if args[1] == script:  # the inner reader's own clocks, without start-up
                    ticks, wall, cpu = json.loads(stdout.splitlines()[-1])
                walls[tree_name].append(wall)
                cpus[tree_name].append(cpu)
        cells = []
        for tree_name in trees:
            wall, cpu = statistics.median(walls[tree_name]), statistics.median(cpus[tree_name])
            rate = f" {ticks / wall:6.0f}/s" if ticks else " " * 9
            cells.append(f"{wall:6.3f} s (CPU {cpu:6.3f} s){rate}")
        ratio = ""
        if against is not None:
            ratio = f"  {statistics.median(walls['this tree']) / statistics.median(walls['against']):5.2f}x"
        print(f"{row:>40} " + " ".join(f"{cell:>32}" for cell in cells) + ratio)
    load = os.getloadavg()
    print(f"load average at the end {load[0]:.2f} {load[1]:.2f}")


if __name__ == "__main__":
    if sys.argv[1:2] == ["--one-read"]:
        one_read(sys.argv[2], Path(sys.argv[3]))
        sys.exit(0)
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("log", nargs="?", type=Path)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--reads", action="store_true", help="only the log-reading rows (see the docstring)")
    parser.add_argument("--against", type=Path, help="with --reads: a folder holding another avs_cli to compare")
    options = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        source = options.log
        if source is None:
            from avs_cli.experiment.run import run_scenario
            from avs_cli.experiment.scenario import load_scenario

            print("recording the paper run (about a minute) ...")
            source = run_scenario(load_scenario(PAPER), Path(tmp) / "paper", figures=False).log_path
        if options.reads:
            reads_main(source, Path(tmp), options.repeats, options.against)
        else:
            main(source, Path(tmp), options.repeats)
