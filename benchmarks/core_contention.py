"""What two processes side by side cost each other on this machine, before any of our code.

    python benchmarks/core_contention.py [--rounds 5] [--iterations 20000000]

Each round times one pure Python loop alone, then two copies of it at once in two fresh
interpreters, and prints the slower copy's time over the lone one's. On a machine whose cores
do not slow each other that ratio is 1.0; above it, it bounds what ``--jobs 2`` can gain over
``--jobs 1`` for any batch: 8 runs on 2 workers take at least ratio / 2 of their serial time,
before the fixed time of a command (start-up, the workers' import, the sweep figures). Prints
the median ratio and its range, and the load average before and after (the machine may be shared).
This is a benchmark, not a test: nothing here asserts.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys

LOOP = ("import time\nt = time.perf_counter()\nx = 0\nfor i in range({n}): x += i * i % 7\n"
        "print(time.perf_counter() - t)")


def timed(copies: int, iterations: int) -> list[float]:
    """Seconds of each of ``copies`` loops started together in fresh interpreters."""
    code = LOOP.format(n=iterations)
    children = [subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE, text=True)
                for _ in range(copies)]
    return [float(child.communicate()[0]) for child in children]


def main(rounds: int, iterations: int) -> None:
    print(f"load average before: {os.getloadavg()}")
    ratios = []
    for k in range(rounds):
        alone = timed(1, iterations)[0]
        pair = timed(2, iterations)
        ratios.append(max(pair) / alone)
        print(f"round {k + 1}: alone {alone:.2f} s, side by side {pair[0]:.2f} and {pair[1]:.2f} s: "
              f"{ratios[-1]:.2f}")
    print(f"two processes side by side / one alone: median {statistics.median(ratios):.2f} "
          f"({min(ratios):.2f}-{max(ratios):.2f}, {rounds} rounds); the --jobs 2 / --jobs 1 floor for an "
          f"even batch: {statistics.median(ratios) / 2:.2f}")
    print(f"load average after: {os.getloadavg()}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--iterations", type=int, default=20_000_000)
    args = parser.parse_args()
    main(args.rounds, args.iterations)
