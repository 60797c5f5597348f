"""What the fault layer and the recovery checks cost per tick (issue 11), at the paper's 512 px.

1. The camera: ``World.render`` alone against the fault layer's ``observe`` with each fault
   kind active (its cost is the difference), and the no-fault path of the run driver.
2. The servo step (``servo_step``) over the same rendered images with the recovery defaults
   against every part off (nothing goes wrong in these images, so this is the price of the
   checks that look at every tick).

Medians over ``--repeats`` runs of ``--ticks`` ticks each (default 3 x 200), in CPU time of
this process (``time.process_time``), which other processes on a shared machine disturb less.

    python benchmarks/fault_layer.py [--ticks N] [--repeats R] [--json FILE]
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace

import numpy as np

from avs_cli.core.monitor import MonitorConfig
from avs_cli.core.recovery import RecoveryConfig
from avs_cli.core.step import initial_state, servo_step
from avs_cli.experiment import build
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
    "drop_frames 5 %": F.DropFrames(ALWAYS, rate=0.05),
    "latency 2 frames": F.Latency(ALWAYS, frames=2),
}


def per_tick_ms(fn, ticks: int) -> float:
    # CPU time of this process: on a shared machine, wall clock measures the other processes too
    start = time.process_time()
    for k in range(ticks):
        fn(k)
    return 1e3 * (time.process_time() - start) / ticks


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--ticks", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--json")
    args = parser.parse_args()
    scenario = load_scenario("scenarios/hosoda1998.yaml")
    results: dict[str, list[float]] = {}
    with World(build.sim_config(scenario)) as world:
        for _ in range(args.repeats):
            results.setdefault("render alone", []).append(per_tick_ms(lambda k: world.render(), args.ticks))
            for name, fault in KINDS.items():
                injector = F.FaultInjector((fault,), 0, scenario.period_s)
                results.setdefault(name, []).append(
                    per_tick_ms(lambda k, inj=injector: inj.observe(k, world, world.render), args.ticks))
        images = [world.render() for _ in range(args.ticks)]
    params_on = build.servo_params(scenario)
    params_off = replace(params_on, recovery=RecoveryConfig(), monitor=MonitorConfig())
    for label, params in (("servo step, recovery defaults", params_on), ("servo step, recovery off", params_off)):
        for _ in range(args.repeats):
            box = [initial_state(images[0], params)]

            def step(k, box=box, params=params):
                box[0], _ = servo_step(box[0], images[k], params)

            results.setdefault(label, []).append(per_tick_ms(step, args.ticks))
    medians = {k: float(np.median(v)) for k, v in results.items()}
    render = medians["render alone"]
    print(f"{'':32s} {'ms/tick (median)':>17s} {'over render':>12s}  runs")
    for k, v in medians.items():
        extra = f"{v - render:+.3f}" if k in KINDS else ""
        print(f"{k:32s} {v:17.3f} {extra:>12s}  {', '.join(f'{x:.3f}' for x in results[k])}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"medians_ms": medians, "runs_ms": results}, f, indent=2)


if __name__ == "__main__":
    main()
