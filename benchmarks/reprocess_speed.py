"""Time the offline side on the paper run at 512 x 512: re-runs, many gain sets, start-up, replay.

Run: python benchmarks/reprocess_speed.py [LOG] [--repeats N]. Without LOG it first records the
paper run (scenarios/hosoda1998.yaml, 84 s, 2545 ticks) into a temporary folder. Every row is
the median of N runs (default 3), ratios are measured in the same run. Rows (issue 9 targets):

- decoding the frames a re-run needs (image + /avs/step), ms per frame;
- one re-run in-process (avs reprocess without log or figure), ms per frame (<= 0.33 ms);
  and where its time goes (decode, tracker, features + estimator + controller, the rest);
- reprocess_many over K = 1 and K = 100 gain sets (avs compare --offline's engine) and the
  ratio K = 100 / one re-run (<= 3);
- ``avs reprocess LOG --no-log`` as a subprocess, wall clock incl. start-up, as a multiple of
  real time (>= 50x);
- ``avs --help`` as a subprocess (<= 0.3 s);
- ``avs replay LOG --rrd F`` as a subprocess (<= 3 s).
"""

from __future__ import annotations

import argparse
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
    one = median_s(lambda: reprocess(log, out_dir=out / f"a{next(counter)}", write_log=False, figure=False), repeats)
    per_frame("decode only", median_s(lambda: sum(1 for _ in read_servo_frames(log)), repeats))
    per_frame("re-run in-process (no log, no figure)", one, "(target <= 0.33 ms/frame)")
    for name, seconds in stages(log).items():
        per_frame(f"  of which {name}", seconds)
    k1 = median_s(lambda: reprocess_many(log, gain_sets(1)), repeats)
    k100 = median_s(lambda: reprocess_many(log, gain_sets(100)), repeats)
    per_frame("reprocess_many K = 1", k1)
    per_frame("reprocess_many K = 100 (stacked)", k100)
    print(f"{'K = 100 / K = 1':>52}: {k100 / k1:7.2f}x")
    print(f"{'K = 100 / one re-run':>52}: {k100 / one:7.2f}x  (target <= 3)")
    cli = median_s(lambda: run(["reprocess", str(log), "--no-log", "-q", "--out", str(out / f"c{next(counter)}")]),
                   repeats)
    print(f"{'avs reprocess LOG --no-log (subprocess)':>52}: {cli:7.2f} s {real_s / cli:7.1f}x real time  "
          "(target >= 50x)")
    help_s = median_s(lambda: run(["--help"]), repeats)
    print(f"{'avs --help (subprocess)':>52}: {help_s:7.2f} s  (target <= 0.3 s)")
    replay = median_s(lambda: run(["replay", str(log), "--rrd", str(out / f"r{next(counter)}.rrd")]), repeats)
    print(f"{'avs replay LOG --rrd F (subprocess)':>52}: {replay:7.2f} s  (target <= 3 s)")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("log", nargs="?", type=Path)
    parser.add_argument("--repeats", type=int, default=3)
    options = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        source = options.log
        if source is None:
            from avs_cli.experiment.run import run_scenario
            from avs_cli.experiment.scenario import load_scenario

            print("recording the paper run (about a minute) ...")
            source = run_scenario(load_scenario(PAPER), Path(tmp) / "paper", figures=False).log_path
        main(source, Path(tmp), options.repeats)
