"""Time one simulation tick at the paper's 512 x 512: render + command + advance (+ truth).

Run: python benchmarks/sim_timing.py [ticks]. Prints medians in milliseconds. The budget is
<= 16 ms per 33 ms tick on one core for the whole loop, so the simulation should stay well
below it.
"""

from __future__ import annotations

import statistics
import sys
import time

import numpy as np

from avs_cli.sim import Motion, SimConfig, TargetConfig, World


def main(ticks: int = 50) -> None:
    right = Motion("translate", (1.0, 0.0, 0.0), 0.25, 0.0, 2.0)
    config = SimConfig(target=TargetConfig(motions=(right,)))
    rng = np.random.default_rng(0)
    timings: dict[str, list[float]] = {
        "render": [],
        "command+advance": [],
        "truth (7 projections)": [],
    }
    with World(config) as world:
        world.render()  # warm-up
        for _ in range(ticks):
            t0 = time.perf_counter()
            world.render()
            t1 = time.perf_counter()
            world.command(rng.uniform(-1e-3, 1e-3, size=6))
            world.advance()
            t2 = time.perf_counter()
            q = world.controlled_positions_rad()
            world.project_markers()
            for i in range(6):
                dq = np.zeros(6)
                dq[i] = 1e-4
                world.project_markers(q + dq)
            t3 = time.perf_counter()
            timings["render"].append(t1 - t0)
            timings["command+advance"].append(t2 - t1)
            timings["truth (7 projections)"].append(t3 - t2)
    total = [sum(parts) for parts in zip(*timings.values())]
    for name, values in {**timings, "total": total}.items():
        median_ms, max_ms = 1e3 * statistics.median(values), 1e3 * max(values)
        print(f"{name:>24}: median {median_ms:6.2f} ms, max {max_ms:6.2f} ms")


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 50)
