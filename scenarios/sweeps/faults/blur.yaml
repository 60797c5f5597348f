# Robustness table (issue 11): motion blur along the rows from 2 s to 4 s.
# A short path at the paper's 512 px, camera and tracker (its first motion, 0.1 m right over
# 1-5 s, 8 s), 10 seeds: see results/faults/README.md. camera.noise_std = 1 makes
# every seed a different run; expect: [] drops the paper run's own expectations.
sweep: faults-blur
description: "motion blur along the rows from 2 s to 4 s"
base: ../../hosoda1998.yaml
set:
  duration_s: 8.0
  camera.noise_std: 1.0
  target.motions: [{kind: translate, axis: right, amount: 0.1, start_s: 1.0, end_s: 5.0}]
  expect: []
variants:
  - {label: "5px", set: {faults: [{kind: blur, length_px: 5, start_s: 2.0, end_s: 4.0}]}}
  - {label: "15px", set: {faults: [{kind: blur, length_px: 15, start_s: 2.0, end_s: 4.0}]}}
  - {label: "35px", set: {faults: [{kind: blur, length_px: 35, start_s: 2.0, end_s: 4.0}]}}
seeds: 10
expect:
  - recovery.nonfinite_commands == 0
  - robustness.verdict in [tracked, recovered, stopped]
