"""Time one tracker.track call: 4 templates of 21 x 21, ±12 px search windows, 512 x 512 image.

Run: python benchmarks/tracker_speed.py [CALLS]. Prints the median µs per call over CALLS
calls (default 2000) for (a) a tight loop, with the image and the tracker state hot in the
caches, and (b) the same with a 16 MB memory sweep (``junk += 1``) before each call, which
evicts the caches as the ~10 ms pybullet render of the live loop does. The sweep is not timed.
Each row is timed for both searches of the tracker, the compiled one (``avs_cli/core/_sad.c``,
where it is built) and numpy's, alternated three times, and printed as the median of those
three medians with their ratio. Also prints the load average, since the machine may be shared.

``python benchmarks/tracker_speed.py --log LOG [--against DIR] [--repeats N]`` times instead
the frames a run recorded: every 5th of LOG's first 1500 ticks, each tracked from the state
the run had there (the tracker's own, replayed), µs per ``track`` call as the median of 7
passes. With ``--against DIR`` (a folder holding another ``avs_cli``, e.g. ``git archive REV
avs_cli | tar -x -C DIR``, with its compiled ``_sad`` copied in) it alternates fresh
interpreters of this tree and of DIR's, N rounds (default 3), and prints both and their ratio;
``--against numpy`` times this tree's compiled search and its numpy search instead.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

import cv2
import numpy as np

from avs_cli.core import tracker
from avs_cli.core.tracker import TrackerConfig, detect_markers, register, track

SIZE = 512
#: marker centres (column, row) [px], a square slightly rotated, as in the tests
CENTRES = np.array([[150.3, 140.6], [362.7, 151.2], [351.4, 365.9], [139.8, 352.25]])
DISC_RADIUS_PX = 8
SWEEP_BYTES = 16 * 2**20


def rendered_like(centres: np.ndarray, seed: int) -> np.ndarray:
    """Grey 512 x 512 image: smooth texture, dark anti-aliased discs at ``centres``, noise."""
    rng = np.random.default_rng(seed)
    texture = cv2.GaussianBlur(rng.integers(0, 256, (SIZE, SIZE), dtype=np.uint8), (0, 0), 3.0)
    image = cv2.normalize(texture, None, 120, 255, cv2.NORM_MINMAX)
    for col, row in centres:
        cv2.circle(image, (round(col * 16), round(row * 16)), DISC_RADIUS_PX * 16, 0, -1,
                   cv2.LINE_AA, shift=4)
    noise = rng.integers(-4, 5, image.shape)
    return np.clip(image.astype(int) + noise, 0, 255).astype(np.uint8)


def median_us(calls: int, sweep: bool) -> float:
    """Median µs of ``track`` over ``calls`` calls on frames that move by a few px."""
    config = TrackerConfig()
    first = rendered_like(CENTRES, seed=0)
    state = register(first, detect_markers(first, config), config)
    frames = [rendered_like(CENTRES + [dx, dy], seed=1 + k)
              for k, (dx, dy) in enumerate([(0.0, 0.0), (1.4, -0.6), (2.7, 0.9), (1.1, 2.2)])]
    junk = np.zeros(SWEEP_BYTES // 8, np.int64)
    times = np.empty(calls)
    for k in range(calls):
        if sweep:
            junk += 1
        image = frames[k % len(frames)]
        t0 = time.perf_counter()
        state, _, _, _ = track(state, image, config)
        times[k] = time.perf_counter() - t0
    return 1e6 * float(np.median(times))


def timed(search: str, calls: int, sweep: bool) -> float:
    """:func:`median_us` with the named search (numpy's: the compiled one taken away)."""
    compiled = tracker._sad
    if search == "numpy":
        tracker._sad = None
    try:
        return median_us(calls, sweep)
    finally:
        tracker._sad = compiled


def main(calls: int) -> None:
    print(f"load average before: {os.getloadavg()}")
    searches = ("compiled", "numpy") if tracker._sad is not None else ("numpy",)
    if len(searches) == 1:
        print("the compiled search is not built here: numpy's only")
    for search in searches:
        timed(search, 200, sweep=False)  # warm-up: imports, first allocations
    for label, sweep in (("(a) tight loop:             ", False), ("(b) 16 MB sweep before each:", True)):
        rounds: dict[str, list[float]] = {search: [] for search in searches}
        for _ in range(3):
            for search in searches:
                rounds[search].append(timed(search, calls, sweep))
        medians = {search: float(np.median(times)) for search, times in rounds.items()}
        row = ", ".join(f"{search} {us:7.1f} µs" for search, us in medians.items())
        ratio = f"; compiled / numpy {medians['compiled'] / medians['numpy']:.2f}" if len(searches) == 2 else ""
        print(f"{label} {row} per track call (median of 3 x {calls}){ratio}")
    print(f"load average after: {os.getloadavg()}")


def recorded_us(log: Path) -> float:
    """Median of 7 passes, µs per ``track`` call, over the recorded frames (module docstring)."""
    from avs_cli.core.step import initial_state, track_image
    from avs_cli.experiment import build
    from avs_cli.experiment.reprocess import recorded_scenario
    from avs_cli.logio.frames import read_servo_frames

    params = build.servo_params(recorded_scenario(log)[1])
    frames = []
    for k, frame in enumerate(read_servo_frames(log)):
        if k >= 1500:
            break
        if k % 5 == 0:
            frames.append(np.array(frame.image))
    state = initial_state(frames[0], params).tracker
    calls = []
    for image in frames:
        calls.append((state, image))
        state = track_image(state, image, params).tracker
    passes = []
    for _ in range(8):  # the first is a warm-up
        t0 = time.perf_counter()
        for tracker_state, image in calls:
            track(tracker_state, image, params.tracker)
        passes.append(1e6 * (time.perf_counter() - t0) / len(calls))
    return statistics.median(passes[1:])


def recorded_both(log: Path) -> str:
    """:func:`recorded_us` for the compiled search (where built) and for numpy's."""
    rows = []
    if tracker._sad is not None:
        rows.append(f"compiled {recorded_us(log):.1f} µs")
    compiled, tracker._sad = tracker._sad, None
    try:
        rows.append(f"numpy {recorded_us(log):.1f} µs")
    finally:
        tracker._sad = compiled
    return ", ".join(rows)


def recorded_main(log: Path, against: Path | None, repeats: int) -> None:
    if against is None:
        print(f"recorded frames of {log}: {recorded_us(log):.1f} µs per track call")
        return
    if against == Path("numpy"):  # this tree's two searches
        print(f"recorded frames of {log}: {recorded_both(log)} per track call")
        return
    trees = {"this tree": None, str(against): against}
    results: dict[str, list[float]] = {name: [] for name in trees}
    for _ in range(repeats):
        for name, tree in trees.items():
            env = dict(os.environ)
            if tree is not None:
                env["PYTHONPATH"] = os.pathsep.join([str(tree), *filter(None, [env.get("PYTHONPATH")])])
            out = subprocess.run([sys.executable, __file__, "--log", str(log)], env=env, check=True,
                                 capture_output=True, text=True).stdout
            results[name].append(float(out.split(":")[-1].split()[0]))
    medians = {name: statistics.median(v) for name, v in results.items()}
    ratio = statistics.median(a / b for a, b in zip(*results.values()))
    print(f"recorded frames of {log}, {repeats} alternated rounds: "
          + ", ".join(f"{name} {us:.1f} µs" for name, us in medians.items())
          + f" per track call; this tree / other {ratio:.2f}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("calls", nargs="?", type=int, default=2000)
    parser.add_argument("--log", type=Path)
    parser.add_argument("--against", type=Path)
    parser.add_argument("--repeats", type=int, default=3)
    args = parser.parse_args()
    if args.log is not None:
        from avs_cli.errors import AvsError

        try:
            recorded_main(args.log, args.against, args.repeats)
        except AvsError as error:  # a missing or unreadable log: one line
            print(f"tracker_speed: error: {error}", file=sys.stderr)
            sys.exit(2)
    else:
        main(args.calls)
