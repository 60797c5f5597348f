"""The warp renderer against pybullet's tiny renderer: images, tracked points, summary metrics.

    python benchmarks/renderer_validation.py [SCENARIO] [--duration S] [--skip-runs]

1. **Lockstep** (one closed loop, driven by the pybullet images as ``avs run`` with
   ``camera.renderer: pybullet``): at every tick both renderers image the same true poses; each
   image stream is tracked by its own tracker (registered on its own first image, the scenario's
   tracker settings). Prints the pixel statistics (mean |difference| in the marker regions,
   within 2 radii of each projected marker centre, and elsewhere; the share of pixels that
   differ), the largest difference in px between the two streams' tracked points over the run,
   each stream's largest distance to the true projection of the marker centres (the tracked
   points carry the template's registration offset, so this is measured as the change since
   tick 0), and the time per render.
2. **Full runs** (unless ``--skip-runs``): ``avs run`` of the scenario with each renderer; per
   phase peak errors and peak point error, and the wall time.

Noise is left at the scenario's value in the full runs; the lockstep compares noiseless images
(noise is added after rendering, the same way for both, so it says nothing about the renderers).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from avs_cli.core import tracker as trk
from avs_cli.core.step import initial_state, servo_step
from avs_cli.experiment import build, plant
from avs_cli.experiment.run import run_scenario
from avs_cli.experiment.scenario import load_scenario, scenario_from_mapping
from avs_cli.sim.world import World


def _scenario(path: Path, duration: float | None, renderer: str):
    full = load_scenario(path, [f"camera.renderer={renderer}"])
    raw = full.model_dump(mode="json", by_alias=True)
    if duration is not None:
        raw["duration_s"] = duration
        raw["target"]["motions"] = [m for m in raw["target"]["motions"] if m["end_s"] <= duration]
    return scenario_from_mapping(raw, str(path))


def lockstep(path: Path, duration: float | None) -> dict:
    s = _scenario(path, duration, "pybullet")
    params = build.servo_params(s)
    rad_per_unit = build.joint_unit_in_rad(s.units.joint)
    with World(plant.sim_config(s)) as world:
        yy, xx = np.mgrid[0 : s.camera.height_px, 0 : s.camera.width_px]
        image_pb = world.render_pybullet()
        image_w = world.render_warp()
        assert image_w is not None
        state = initial_state(image_pb, params)
        tracker_w = trk.register(image_w, trk.detect_markers(image_w, params.tracker), params.tracker)
        _, first_w, _, _ = trk.track(tracker_w, image_w, params.tracker)
        first_pb = state.points_desired
        true0 = world.project_markers()
        worst_between = worst_pb = worst_w = 0.0
        worst_tick = 0
        diff_marker: list[float] = []
        diff_other: list[float] = []
        share_differs: list[float] = []
        t_pb: list[float] = []
        t_w: list[float] = []
        lost = 0
        radius_px = s.target.marker_radius_m * world.intrinsics()[1, 1] / s.target.distance_m
        for k in range(s.n_ticks):
            state, step = servo_step(state, image_pb, params)
            tracker_w, points_w, _, lost_w = trk.track(tracker_w, image_w, params.tracker)
            lost += int(np.any(step.tracker_lost)) + int(np.any(lost_w))
            true = world.project_markers()
            between = float(np.max(np.linalg.norm(step.points - points_w, axis=1)))
            if between > worst_between:
                worst_between, worst_tick = between, k
            # tracked motion since tick 0 against the true motion of the marker centres
            worst_pb = max(worst_pb, float(np.max(np.linalg.norm((step.points - first_pb) - (true - true0), axis=1))))
            worst_w = max(worst_w, float(np.max(np.linalg.norm((points_w - first_w) - (true - true0), axis=1))))
            if k % 10 == 0:
                near = np.zeros(image_pb.shape, bool)
                for col, row in true:
                    near |= (xx - col) ** 2 + (yy - row) ** 2 <= (2.0 * radius_px) ** 2
                d = np.abs(image_pb.astype(np.int16) - image_w.astype(np.int16))
                diff_marker.append(float(d[near].mean()))
                diff_other.append(float(d[~near].mean()))
                share_differs.append(float(np.mean(d > 0)))
            world.command(step.command_applied * rad_per_unit)
            world.advance()
            t0 = time.perf_counter()
            image_pb = world.render_pybullet()
            t1 = time.perf_counter()
            warped = world.render_warp()
            t2 = time.perf_counter()
            assert warped is not None
            image_w = warped
            t_pb.append(t1 - t0)
            t_w.append(t2 - t1)
    return {
        "ticks": s.n_ticks,
        "image": f"{s.camera.width_px}x{s.camera.height_px}",
        "max_tracked_difference_px": worst_between,
        "max_tracked_difference_at_s": worst_tick * s.period_s,
        "max_tracking_error_pybullet_px": worst_pb,
        "max_tracking_error_warp_px": worst_w,
        "mean_abs_diff_marker_regions": float(np.mean(diff_marker)),
        "mean_abs_diff_elsewhere": float(np.mean(diff_other)),
        "share_of_pixels_differing": float(np.mean(share_differs)),
        "render_ms_pybullet_median": 1e3 * float(np.median(t_pb)),
        "render_ms_warp_median": 1e3 * float(np.median(t_w)),
        "ticks_with_a_lost_template": lost,
    }


def full_runs(path: Path, duration: float | None) -> dict:
    out: dict = {}
    with tempfile.TemporaryDirectory() as tmp:
        for renderer in ("pybullet", "warp"):
            s = _scenario(path, duration, renderer)
            t0 = time.perf_counter()
            result = run_scenario(s, Path(tmp) / renderer, figures=False)
            wall = time.perf_counter() - t0
            summary = result.summary
            phases = [
                {
                    "name": p["name"],
                    "peak": p.get("peak"),
                    "peak_point_error_px": p.get("peak_point_error_px"),
                    "back": p.get("back"),
                }
                for p in summary.get("phases", [])
            ]
            out[renderer] = {
                "outcome": summary.get("outcome"),
                "wall_s": wall,
                "phases": phases,
                "expectations_pass": summary.get("expectations_pass"),
            }
    return out


def _fmt_peak(peak: dict | None) -> str:
    if not peak:
        return "-"
    return ", ".join(f"{k} {v:.3g}" for k, v in peak.items())


def main(argv: list[str]) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("scenario", nargs="?", default="scenarios/hosoda1998.yaml", type=Path)
    parser.add_argument("--duration", type=float, default=None)
    parser.add_argument("--skip-runs", action="store_true")
    parser.add_argument("--json", type=Path, default=None)
    args = parser.parse_args(argv)
    report = {"lockstep": lockstep(args.scenario, args.duration)}
    ls = report["lockstep"]
    print(f"lockstep ({ls['ticks']} ticks, {ls['image']}, both renderers at the same poses):")
    print(f"  largest difference between the tracked points: {ls['max_tracked_difference_px']:.3f} px "
          f"(at {ls['max_tracked_difference_at_s']:.2f} s)")
    print(f"  largest tracked-motion error vs the true projection: pybullet "
          f"{ls['max_tracking_error_pybullet_px']:.3f} px, warp {ls['max_tracking_error_warp_px']:.3f} px")
    print(f"  mean |grey difference|: marker regions {ls['mean_abs_diff_marker_regions']:.2f}, "
          f"elsewhere {ls['mean_abs_diff_elsewhere']:.3f}; "
          f"pixels differing {100 * ls['share_of_pixels_differing']:.2f} %")
    print(f"  render ms (median): pybullet {ls['render_ms_pybullet_median']:.2f}, "
          f"warp {ls['render_ms_warp_median']:.3f}")
    print(f"  ticks with a lost template (either stream): {ls['ticks_with_a_lost_template']}")
    if not args.skip_runs:
        report["runs"] = full_runs(args.scenario, args.duration)
        for renderer, r in report["runs"].items():
            print(f"full run, renderer {renderer}: {r['outcome']}, {r['wall_s']:.1f} s wall, "
                  f"expectations pass: {r['expectations_pass']}")
            for p in r["phases"]:
                ppe = p["peak_point_error_px"]
                print(f"  {p['name']:<28} peak {_fmt_peak(p['peak'])}; peak point error "
                      f"{'-' if ppe is None or (isinstance(ppe, float) and math.isnan(ppe)) else f'{ppe:.2f}'} px")
    if args.json:
        args.json.write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main(sys.argv[1:])
