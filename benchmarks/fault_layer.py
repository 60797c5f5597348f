"""What the fault layer and the recovery checks cost per tick (issue 11), at the paper's 512 px.

1. The camera: ``World.render`` alone against the fault layer's ``observe`` with each fault
   kind active (its cost is the difference), and the no-fault path of the run driver.
2. The servo step (``servo_step``) over the same rendered images with the recovery defaults
   against every part off (nothing goes wrong in these images, so this is the price of the
   checks that look at every tick).

Medians over ``--repeats`` runs of ``--ticks`` ticks each (default 5 x 200), in CPU time of
this process (``time.process_time``), which other processes on a shared machine disturb less,
and in wall time (``time.perf_counter``), which is what the tick's budget is: OpenCV runs some
filters on two threads, so their CPU time is more than their wall time. Each injector sees one
tick before it is timed: what a fault does once per run (a noise fault draws its bank) is
reported apart, as "first tick". The load average at the start and the end is printed too.

With ``--camera-noise STD`` every image also gets the camera's own noise, after the faults, as
a run adds it ("render alone" then includes it).

    python benchmarks/fault_layer.py [--ticks N] [--repeats R] [--camera-noise STD] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import os
import time
from dataclasses import replace

import numpy as np

from avs_cli.core.monitor import MonitorConfig
from avs_cli.core.recovery import RecoveryConfig
from avs_cli.core.step import initial_state, servo_step
from avs_cli.experiment import build, plant
from avs_cli.experiment.run import CameraNoise
from avs_cli.experiment.scenario import load_scenario
from avs_cli.sim import faults as F
from avs_cli.sim.world import World

ALWAYS = F.Window(0.0, 1e9)
KINDS = {
    "occlusion (a marker)": F.Occlusion(ALWAYS, markers=(1,)),
    "occlusion (a region)": F.Occlusion(ALWAYS, region_px=(200, 180, 80, 80)),
    "noise gaussian std 6": F.Noise(ALWAYS, std=6.0),
    "noise salt_pepper 2 %": F.Noise(ALWAYS, model="salt_pepper", rate=0.02),
    "lighting gain 1.6 offset -20": F.Lighting(ALWAYS, gain=1.6, offset=-20.0),
    "blur 7 px": F.Blur(ALWAYS, length_px=7),
    "blur 15 px": F.Blur(ALWAYS, length_px=15),
    "blur 7 px at 30 deg": F.Blur(ALWAYS, length_px=7, angle_deg=30.0),
    "blur 15 px at 30 deg": F.Blur(ALWAYS, length_px=15, angle_deg=30.0),
    "blur 31 px at 30 deg": F.Blur(ALWAYS, length_px=31, angle_deg=30.0),
    "blur 31 px at 60 deg": F.Blur(ALWAYS, length_px=31, angle_deg=60.0),
    "drop_frames 5 %": F.DropFrames(ALWAYS, rate=0.05),
    "latency 2 frames": F.Latency(ALWAYS, frames=2),
}


def timed(fn, ticks: int) -> tuple[float, float]:
    """(CPU, wall) ms per call of ``fn(k)`` over ``ticks`` calls (CPU time of this process: on
    a shared machine, wall clock measures the other processes too)."""
    cpu0, wall0 = time.process_time(), time.perf_counter()
    for k in range(ticks):
        fn(k)
    return 1e3 * (time.process_time() - cpu0) / ticks, 1e3 * (time.perf_counter() - wall0) / ticks


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--ticks", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--json")
    parser.add_argument("--camera-noise", type=float, default=0.0,
                        help="the scenario's camera.noise_std, added after the faults as a run adds it")
    args = parser.parse_args()
    sensor = CameraNoise(args.camera_noise, 0).apply if args.camera_noise > 0 else None
    scenario = load_scenario("scenarios/hosoda1998.yaml")
    load_start = os.getloadavg()
    results: dict[str, list[float]] = {}
    wall: dict[str, list[float]] = {}
    first_tick: dict[str, list[float]] = {}
    with World(plant.sim_config(scenario)) as world:
        for _ in range(args.repeats):
            cpu, w = timed(lambda k: world.render() if sensor is None else sensor(world.render()), args.ticks)
            results.setdefault("render alone", []).append(cpu)
            wall.setdefault("render alone", []).append(w)
            for name, fault in KINDS.items():
                injector = F.FaultInjector((fault,), 0, scenario.period_s)
                first_tick.setdefault(name, []).append(
                    timed(lambda k, inj=injector: inj.observe(k, world, world.render, sensor), 1)[1])
                cpu, w = timed(lambda k, inj=injector: inj.observe(k + 1, world, world.render, sensor), args.ticks)
                results.setdefault(name, []).append(cpu)
                wall.setdefault(name, []).append(w)
        images = [world.render() for _ in range(args.ticks)]
    params_on = build.servo_params(scenario)
    params_off = replace(params_on, recovery=RecoveryConfig(), monitor=MonitorConfig())
    for label, params in (("servo step, recovery defaults", params_on), ("servo step, recovery off", params_off)):
        for _ in range(args.repeats):
            box = [initial_state(images[0], params)]

            def step(k, box=box, params=params):
                box[0], _ = servo_step(box[0], images[k], params)

            cpu, w = timed(step, args.ticks)
            results.setdefault(label, []).append(cpu)
            wall.setdefault(label, []).append(w)
    medians = {k: float(np.median(v)) for k, v in results.items()}
    wall_medians = {k: float(np.median(v)) for k, v in wall.items()}
    first = {k: float(np.median(v)) for k, v in first_tick.items()}
    render, render_wall = medians["render alone"], wall_medians["render alone"]
    print(f"{'':30s} {'CPU ms/tick':>11s} {'over render':>11s} {'wall ms/tick':>12s} {'over render':>11s}"
          f" {'first tick':>10s}  CPU runs")
    for k, v in medians.items():
        extra = f"{v - render:+.3f}" if k in KINDS else ""
        w = wall_medians.get(k)
        w_text = f"{w:12.3f}" if w is not None else f"{'':12s}"
        w_extra = f"{w - render_wall:+.3f}" if k in KINDS and w is not None else ""
        once = f"{first[k]:.1f} ms" if k in first else ""
        print(f"{k:30s} {v:11.3f} {extra:>11s} {w_text} {w_extra:>11s} {once:>10s}  "
              f"{', '.join(f'{x:.3f}' for x in results[k])}")
    load_end = os.getloadavg()
    print(f"load average (1, 5, 15 min): start {load_start[0]:.2f} {load_start[1]:.2f} {load_start[2]:.2f}, "
          f"end {load_end[0]:.2f} {load_end[1]:.2f} {load_end[2]:.2f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"medians_ms": medians, "runs_ms": results, "wall_medians_ms": wall_medians,
                       "wall_runs_ms": wall, "first_tick_wall_ms": first,
                       "load_average": {"start": load_start, "end": load_end}}, f, indent=2)


if __name__ == "__main__":
    main()
