# Robustness table (issue 11): the camera knocked at 2 s about its y axis.
# A short path at the paper's 512 px, camera and tracker (its first motion, 0.1 m right over
# 1-5 s, 8 s), 10 seeds: see results/faults/README.md. camera.noise_std = 1 makes
# every seed a different run; expect: [] drops the paper run's own expectations.
sweep: faults-camera_bump
description: "the camera knocked at 2 s about its y axis"
base: ../../hosoda1998.yaml
set:
  duration_s: 8.0
  camera.noise_std: 1.0
  target.motions: [{kind: translate, axis: right, amount: 0.1, start_s: 1.0, end_s: 5.0}]
  expect: []
variants:
  - {label: "0.3deg", set: {faults: [{kind: camera_bump, rotation_deg: [0.0, 0.3, 0.0], at_s: 2.0}]}}
  - {label: "1deg", set: {faults: [{kind: camera_bump, translation_m: [0.003, 0.0, 0.0], rotation_deg: [0.0, 1.0, 0.0], at_s: 2.0}]}}
  - {label: "3deg", set: {faults: [{kind: camera_bump, translation_m: [0.01, 0.0, 0.0], rotation_deg: [0.0, 3.0, 0.0], at_s: 2.0}]}}
seeds: 10
expect:
  - recovery.nonfinite_commands == 0
  - robustness.verdict in [tracked, recovered, stopped]
