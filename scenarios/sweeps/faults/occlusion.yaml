# Robustness table (issue 11): a marker hidden from 2 s, for 0.5 s or 2 s.
# A short path at the paper's 512 px, camera and tracker (its first motion, 0.1 m right over
# 1-5 s, 8 s), 10 seeds: see results/faults/README.md. camera.noise_std = 1 makes
# every seed a different run; expect: [] drops the paper run's own expectations.
sweep: faults-occlusion
description: "a marker hidden from 2 s, for 0.5 s or 2 s"
base: ../../hosoda1998.yaml
set:
  duration_s: 8.0
  camera.noise_std: 1.0
  target.motions: [{kind: translate, axis: right, amount: 0.1, start_s: 1.0, end_s: 5.0}]
  expect: []
variants:
  - {label: "0.5s", set: {faults: [{kind: occlusion, markers: [1], start_s: 2.0, end_s: 2.5}]}}
  - {label: "2s", set: {faults: [{kind: occlusion, markers: [1], start_s: 2.0, end_s: 4.0}]}}
  - {label: "two-2s", set: {faults: [{kind: occlusion, markers: [1, 2], start_s: 2.0, end_s: 4.0}]}}
seeds: 10
expect:
  - recovery.nonfinite_commands == 0
  - robustness.verdict in [tracked, recovered, stopped]
