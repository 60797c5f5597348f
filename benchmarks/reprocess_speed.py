"""Time the offline re-run (avs reprocess) on the paper run at 512 x 512.

Run: python benchmarks/reprocess_speed.py [LOG]. Without LOG it first records the paper run
(scenarios/hosoda1998.yaml, 84 s, 2545 ticks) into a temporary folder. Prints milliseconds per
recorded frame (decoding included) for: decoding alone; one re-run through servo_step (no
output log); the same writing reprocess.mcap (the recorded messages copied, the re-run's
steps on /reprocess/step) and diff.png; and reprocess_many over K = 1, 10, 100 gain sets
(decoded and tracked once). Target: <= 0.66 ms per frame for one re-run (>= 50x real time at
the paper's 33 ms period) on one core.
"""

from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from avs_cli.experiment.reprocess import reprocess, reprocess_many
from avs_cli.experiment.run import run_scenario
from avs_cli.experiment.scenario import load_scenario
from avs_cli.logio.reader import read_ticks

PAPER = Path(__file__).resolve().parents[1] / "scenarios" / "hosoda1998.yaml"
PERIOD_MS = 33.0


def gain_sets(k: int) -> list[list[str]]:
    """K gain sets: the paper's K_a scaled by factors log-spaced over 0.3x..3x."""
    base = np.array([0.03, 0.03, 0.8, 1.5])
    return [[f"controller.K_a={list(map(float, base * f))}"] for f in np.geomspace(0.3, 3.0, k)]


def timed(fn) -> float:
    t0 = time.perf_counter()
    fn()
    return time.perf_counter() - t0


def main(log: Path, out: Path) -> None:
    frames = sum(1 for _ in read_ticks(log))
    print(f"{log.name}: {frames} recorded frames")
    rows = {
        "decode only": timed(lambda: sum(1 for _ in read_ticks(log))),
        "reprocess (servo_step, diff.json, no log)": timed(
            lambda: reprocess(log, out_dir=out / "a", write_log=False, figure=False)),
        "reprocess + reprocess.mcap + diff.png": timed(lambda: reprocess(log, out_dir=out / "b")),
    }
    for k in (1, 10, 100):
        rows[f"reprocess_many K = {k}"] = timed(lambda k=k: reprocess_many(log, gain_sets(k)))
    for name, seconds in rows.items():
        ms = 1e3 * seconds / frames
        print(f"{name:>44}: {seconds:7.2f} s  {ms:7.3f} ms/frame  {PERIOD_MS / ms:6.1f}x real time")


if __name__ == "__main__":
    with tempfile.TemporaryDirectory() as tmp:
        if len(sys.argv) > 1:
            source = Path(sys.argv[1])
        else:
            print("recording the paper run (about a minute) ...")
            source = run_scenario(load_scenario(PAPER), Path(tmp) / "paper", figures=False).log_path
        main(source, Path(tmp))
