# Robustness table (issue 11): gaussian noise over the whole run.
# A short path at the paper's 512 px, camera and tracker (its first motion, 0.1 m right over
# 1-5 s, 8 s), 10 seeds: see results/faults/README.md. camera.noise_std = 1 makes
# every seed a different run; expect: [] drops the paper run's own expectations.
sweep: faults-noise
description: "gaussian noise over the whole run"
base: ../../hosoda1998.yaml
set:
  duration_s: 8.0
  camera.noise_std: 1.0
  target.motions: [{kind: translate, axis: right, amount: 0.1, start_s: 1.0, end_s: 5.0}]
  expect: []
variants:
  - {label: "std=4", set: {faults: [{kind: noise, model: gaussian, std: 4.0}]}}
  - {label: "std=12", set: {faults: [{kind: noise, model: gaussian, std: 12.0}]}}
  - {label: "std=25", set: {faults: [{kind: noise, model: gaussian, std: 25.0}]}}
seeds: 10
expect:
  - recovery.nonfinite_commands == 0
  - robustness.verdict in [tracked, recovered, stopped]
