"""What each fault costs inside the live loop (issue 11's budget: within 10 % of the tick).

Runs ``avs bench``'s benchmark (the paper's scenario, 512 px, ``--duration`` s of its path) with
no faults and with each fault below, interleaved round by round in this one process, so that a
change of the machine's speed between minutes falls on every variant alike. The fault layer
runs in the loop's render stage (each fault acts from the first image, as the servo's own work
then stays what it is without the fault; the hidden marker from 0.5 s, since the first image
must show all four): a fault's cost is its render stage's median less the
fault-free one's of the same round, and its share is that over the fault-free loop (the sum of
the stages' medians) of that round. Medians over ``--rounds`` rounds.

    python benchmarks/fault_in_loop.py [--rounds 3] [--duration 10] [--camera-noise STD] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
from pathlib import Path

import numpy as np

from avs_cli.cli.bench_cmd import bench_scenario
from avs_cli.experiment.bench import benchmark

FAULTS = {
    "none": "[]",
    "gaussian noise std 6": "[{kind: noise, std: 6}]",
    "salt and pepper 2 %": "[{kind: noise, model: salt_pepper, rate: 0.02}]",
    "lighting gain 1.6 offset -20": "[{kind: lighting, gain: 1.6, offset: -20}]",
    "a hidden marker": "[{kind: occlusion, markers: [1], start_s: 0.5}]",
    "blur 7 px at 30 deg": "[{kind: blur, length_px: 7, angle_deg: 30}]",
    "blur 15 px at 0 deg": "[{kind: blur, length_px: 15, angle_deg: 0}]",
    "blur 15 px at 30 deg": "[{kind: blur, length_px: 15, angle_deg: 30}]",
    "blur 31 px at 30 deg": "[{kind: blur, length_px: 31, angle_deg: 30}]",
    "blur 31 px at 60 deg": "[{kind: blur, length_px: 31, angle_deg: 60}]",
}


def scenario(faults: str, duration_s: float, camera_noise: float):
    overrides = [f"faults={faults}"] + ([f"camera.noise_std={camera_noise}"] if camera_noise else [])
    return bench_scenario(Path("scenarios/hosoda1998.yaml"), overrides, duration_s)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--rounds", type=int, default=3)
    parser.add_argument("--duration", type=float, default=10.0)
    parser.add_argument("--camera-noise", type=float, default=0.0, help="the scenario's camera.noise_std")
    parser.add_argument("--only", nargs="*", choices=[n for n in FAULTS if n != "none"],
                        help="names of FAULTS to run (besides none)")
    parser.add_argument("--json")
    args = parser.parse_args()
    names = ["none"] + [n for n in FAULTS if n != "none" and (not args.only or n in args.only)]
    scenarios = {n: scenario(FAULTS[n], args.duration, args.camera_noise) for n in names}
    load_start = os.getloadavg()
    rows: dict[str, dict[str, list[float]]] = {n: {"extra_ms": [], "share": [], "loop_extra_ms": []} for n in names}
    loops: list[float] = []
    for r in range(args.rounds):
        runs = {n: benchmark(scenarios[n]) for n in names}
        base = runs["none"]
        loops.append(base["loop_ms_sum_of_medians"])
        for n in names:
            extra = runs[n]["median_ms"]["render"] - base["median_ms"]["render"]
            rows[n]["extra_ms"].append(extra)
            rows[n]["share"].append(extra / base["loop_ms_sum_of_medians"])
            rows[n]["loop_extra_ms"].append(runs[n]["loop_ms_sum_of_medians"] - base["loop_ms_sum_of_medians"])
        print(f"round {r + 1}: fault-free tick {base['loop_ms_sum_of_medians']:.2f} ms", flush=True)
    print(f"\n{'fault':30s} {'render stage +ms':>16s} {'share of tick':>13s} {'whole loop +ms':>15s}   per round")
    for n in names[1:]:
        e, s, w = (float(np.median(rows[n][k])) for k in ("extra_ms", "share", "loop_extra_ms"))
        print(f"{n:30s} {e:+16.3f} {100 * s:12.1f}% {w:+15.3f}   "
              f"{', '.join(f'{100 * x:.1f}%' for x in rows[n]['share'])}")
    load_end = os.getloadavg()
    print(f"fault-free tick {min(loops):.2f}-{max(loops):.2f} ms; "
          f"load average (1 min) {load_start[0]:.2f} -> {load_end[0]:.2f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"rows": rows, "fault_free_tick_ms": loops, "camera_noise": args.camera_noise}, f, indent=2)


if __name__ == "__main__":
    main()
