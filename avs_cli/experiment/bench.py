"""The speed benchmark of ``avs bench``: ms per control tick by stage, medians and means.

Stages of the live loop: render (``camera.renderer``: pybullet's tiny renderer + grey
conversion, or the warp of the target's texture), physics (motor command + substeps + target
motion), servo (the whole ``servo_step``: tracker → features → estimator → controller), truth
(the true Jacobians in closed form, log only), logging (MCAP serialisation + zstd). The servo
step is timed in its two halves (``track_image``, then ``servo_update``: the composition
``servo_step`` is made of), so tracker and
features+estimator+controller are measured in the live loop itself.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from avs_cli.experiment.run import StageTimer, run_scenario
from avs_cli.experiment.scenario import Scenario


def benchmark(scenario: Scenario) -> dict:
    timer = StageTimer()
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        result = run_scenario(scenario, Path(tmp), timer=timer, figures=False)
        wall = time.perf_counter() - t0
        path = result.log_path
        files = [p for p in path.rglob("*") if p.is_file()] if path.is_dir() else [path]
        log_bytes = sum(p.stat().st_size for p in files)
    med = timer.median_ms()
    mean = timer.mean_ms()
    # servo - tracker of the medians (the median of the difference is not kept per tick)
    med["features+estimator+controller"] = med["servo"] - med["tracker"]
    mean["features+estimator+controller"] = mean["servo"] - mean["tracker"]
    loop_ms = sum(med[k] for k in ("render", "physics", "servo", "truth", "logging"))
    loop_mean_ms = sum(mean[k] for k in ("render", "physics", "servo", "truth", "logging"))
    ticks = len(result.trace.t_s)
    return {
        "scenario": scenario.name,
        "image": f"{scenario.camera.width_px}x{scenario.camera.height_px}",
        "renderer": scenario.camera.renderer,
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
