"""What the blur fault costs per 512 x 512 uint8 image, against filtering with its kernel.

For each length and angle, the median ms per call of ``Blur.apply`` (a box filter when the
line is one row or column, else the plan of shifted sums) and of
``cv2.filter2D(image, -1, Blur.kernel(), borderType=cv2.BORDER_REPLICATE)``, which it equals
up to 1 grey level, over ``--calls`` alternating calls each (default 100, wall time, ``time.perf_counter``:
the tick's budget is wall time; the fault layer may take 10 % of the ~3.8 ms tick). Also
prints the load average at the start and the end, since the machine may be shared.

    python benchmarks/blur_speed.py [--calls N]
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Callable

import cv2
import numpy as np

from avs_cli.sim import faults as F

SIZE = 512
LENGTHS_PX = (7, 11, 15, 21, 31)
ANGLES_DEG = (0.0, 15.0, 30.0, 45.0, 60.0, 90.0)
ALWAYS = F.Window(0.0, 1e9)


def median_ms(new: Callable[[], object], old: Callable[[], object], calls: int) -> tuple[float, float]:
    """Median wall ms of ``new()`` and of ``old()`` over ``calls`` calls each, after one untimed
    call of each; the calls alternate, so that both see the same load."""
    new()
    old()
    new_s, old_s = [], []
    for _ in range(calls):
        for fn, times in ((new, new_s), (old, old_s)):
            start = time.perf_counter()
            fn()
            times.append(time.perf_counter() - start)
    return 1e3 * float(np.median(new_s)), 1e3 * float(np.median(old_s))


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--calls", type=int, default=100)
    args = parser.parse_args()
    image = np.random.default_rng(0).integers(0, 256, (SIZE, SIZE), dtype=np.uint8)
    print(f"load average at start: {os.getloadavg()}")
    print(f"median ms per {SIZE} x {SIZE} image (apply / filter2D), {args.calls} calls each")
    print("length px | " + " | ".join(f"{a:>11.0f} deg" for a in ANGLES_DEG))
    worst_ms = 0.0
    for length_px in LENGTHS_PX:
        cells = []
        for angle_deg in ANGLES_DEG:
            blur = F.Blur(ALWAYS, length_px=length_px, angle_deg=angle_deg)
            kernel = blur.kernel()
            new_ms, old_ms = median_ms(
                lambda b=blur: b.apply(image),
                lambda k=kernel: cv2.filter2D(image, -1, k, borderType=cv2.BORDER_REPLICATE), args.calls)
            worst_ms = max(worst_ms, new_ms)
            cells.append(f"{new_ms:5.3f} / {old_ms:5.3f}")
        print(f"{length_px:9d} | " + " | ".join(cells))
    print(f"slowest apply: {worst_ms:.3f} ms")
    print(f"load average at end: {os.getloadavg()}")


if __name__ == "__main__":
    main()
