"""The speed benchmark of ``avs bench``: ms per control tick by stage, medians.

Stages of the live loop: render (pybullet tiny renderer + grey conversion), physics (motor
command + substeps + target motion), servo (the whole ``servo_step``: tracker → features →
estimator → controller), truth (finite-difference true Jacobians, log only), logging (MCAP
serialisation + zstd). The tracker's share of the servo step is timed separately on the
same recorded images (a tight loop: warmer caches than in the live loop), and
features+estimator+controller is servo minus tracker.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np

from avs_cli.core import tracker as trk
from avs_cli.core.step import initial_state
from avs_cli.experiment import build
from avs_cli.experiment.run import StageTimer, run_scenario
from avs_cli.experiment.scenario import Scenario
from avs_cli.logio.reader import read_ticks


def benchmark(scenario: Scenario) -> dict:
    timer = StageTimer()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        result = run_scenario(scenario, Path(tmp), timer=timer, figures=False)
        wall = time.perf_counter() - t0
        images = [tick.image for tick in read_ticks(result.log_path)]
        log_bytes = result.log_path.stat().st_size
    params = build.servo_params(scenario)
    state = initial_state(images[0], params).tracker
    tracker_s = []
    for image in images:
        t = time.perf_counter()
        state, *_ = trk.track(state, image, params.tracker)
        tracker_s.append(time.perf_counter() - t)
    med = timer.median_ms()
    mean = timer.mean_ms()
    med["tracker"] = 1e3 * float(np.median(tracker_s))
    mean["tracker"] = 1e3 * float(np.mean(tracker_s))
    med["features+estimator+controller"] = max(0.0, med["servo"] - med["tracker"])
    mean["features+estimator+controller"] = max(0.0, mean["servo"] - mean["tracker"])
    loop_ms = sum(med[k] for k in ("render", "physics", "servo", "truth", "logging"))
    loop_mean_ms = sum(mean[k] for k in ("render", "physics", "servo", "truth", "logging"))
    ticks = len(images)
    return {
        "scenario": scenario.name,
        "image": f"{scenario.camera.width_px}x{scenario.camera.height_px}",
        "ticks": ticks,
        "median_ms": med,
        "mean_ms": mean,
        "loop_ms_sum_of_medians": loop_ms,
        "loop_ms_sum_of_means": loop_mean_ms,
        "wall_s": wall,
        "real_time_factor": ticks * scenario.period_s / wall,
        "real_time_factor_from_medians": 1e3 * scenario.period_s / loop_ms,
        "log_bytes_per_tick": log_bytes / max(ticks, 1),
    }
