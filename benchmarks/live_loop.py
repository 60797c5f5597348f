"""The live closed loop's speed with each renderer: per-stage medians and the user's wall clock.

    python benchmarks/live_loop.py [SCENARIO] [--repeats 3] [--renderers pybullet warp] [--no-run]

For each renderer: ``avs bench SCENARIO --duration D`` (D = the scenario's whole duration)
``--repeats`` times in fresh processes, then the median over the repeats of each stage's
per-tick median; and ``avs run SCENARIO`` timed as a user sees it (wall clock of the whole
process, start-up, figures and summary included), as a multiple of real time. Prints one table;
the figures are medians of the repeats with their range.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml

STAGES = ("render", "physics", "tracker", "features+estimator+controller", "servo", "truth", "logging")


def _avs() -> str:
    return str(Path(sys.executable).with_name("avs"))


def bench_once(scenario: Path, duration: float, renderer: str) -> dict:
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "bench.json"
        subprocess.run(
            [_avs(), "bench", str(scenario), "--duration", str(duration), "--set", f"camera.renderer={renderer}",
             "--json", str(out)],
            check=True, capture_output=True,
        )
        return json.loads(out.read_text())


def run_once(scenario: Path, renderer: str) -> float:
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        done = subprocess.run(
            [_avs(), "run", str(scenario), "--set", f"camera.renderer={renderer}",
             "--out", str(Path(tmp) / "run"), "-q"],
            capture_output=True,
        )
        wall = time.perf_counter() - t0
        # exit code 1: the run completed and an expectation of its expect: block failed
        if done.returncode not in (0, 1):
            raise RuntimeError(f"avs run failed ({done.returncode}): {done.stderr.decode()[-500:]}")
        return wall


def _fmt(values: list[float], digits: int = 2) -> str:
    return f"{np.median(values):.{digits}f} ({min(values):.{digits}f}–{max(values):.{digits}f})"


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="scenarios/hosoda1998.yaml", type=Path)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--renderers", nargs="+", default=["pybullet", "warp"])
    parser.add_argument("--no-run", action="store_true", help="skip the avs run wall-clock rows")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    duration = float(yaml.safe_load(args.scenario.read_text())["duration_s"])
    report: dict = {}
    for renderer in args.renderers:
        benches = []
        for i in range(args.repeats):
            benches.append(bench_once(args.scenario, duration, renderer))
            print(f"{renderer} bench {i + 1}: whole tick {benches[-1]['loop_ms_sum_of_medians']:.2f} ms", flush=True)
        row = {stage: [b["median_ms"][stage] for b in benches] for stage in STAGES}
        row["whole tick"] = [b["loop_ms_sum_of_medians"] for b in benches]
        row["bench wall, x real time"] = [b["real_time_factor"] for b in benches]
        if not args.no_run:
            walls = []
            for i in range(args.repeats):
                walls.append(run_once(args.scenario, renderer))
                print(f"{renderer} avs run {i + 1}: {walls[-1]:.1f} s", flush=True)
            row["avs run wall s"] = walls
            row["avs run x real time"] = [duration / w for w in walls]
        report[renderer] = row
    print(f"{args.scenario} ({duration:g} s simulated), medians of {args.repeats} (range)")
    names = list(next(iter(report.values())))
    print(f"{'row':<32}" + "".join(f"{r:>26}" for r in report))
    for name in names:
        digits = 3 if name in STAGES else 2
        print(f"{name:<32}" + "".join(f"{_fmt(report[r][name], digits):>26}" for r in report))
    if args.json:
        args.json.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main(sys.argv[1:])
