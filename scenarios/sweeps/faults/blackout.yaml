# Robustness table (issue 11): the whole image covered from 2 s, for 0.3 s or 2.5 s (longer than the monitor's 2 s).
# A short path at the paper's 512 px, camera and tracker (its first motion, 0.1 m right over
# 1-5 s, 8 s), 10 seeds: see results/faults/README.md. camera.noise_std = 1 makes
# every seed a different run; expect: [] drops the paper run's own expectations.
sweep: faults-blackout
description: "the whole image covered from 2 s, for 0.3 s or 2.5 s (longer than the monitor's 2 s)"
base: ../../hosoda1998.yaml
set:
  duration_s: 8.0
  camera.noise_std: 1.0
  target.motions: [{kind: translate, axis: right, amount: 0.1, start_s: 1.0, end_s: 5.0}]
  expect: []
variants:
  - {label: "0.3s", set: {faults: [{kind: occlusion, region_px: [0, 0, 512, 512], start_s: 2.0, end_s: 2.3}]}}
  - {label: "1s", set: {faults: [{kind: occlusion, region_px: [0, 0, 512, 512], start_s: 2.0, end_s: 3.0}]}}
  - {label: "2.5s", set: {faults: [{kind: occlusion, region_px: [0, 0, 512, 512], start_s: 2.0, end_s: 4.5}]}}
seeds: 10
expect:
  - recovery.nonfinite_commands == 0
  - robustness.verdict in [tracked, recovered, stopped]
