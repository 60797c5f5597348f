# Robustness table (issue 11): joint E2 stuck from 2 s, or its increments at half gain.
# A short path at the paper's 512 px, camera and tracker (its first motion, 0.1 m right over
# 1-5 s, 8 s), 10 seeds: see results/faults/README.md. camera.noise_std = 1 makes
# every seed a different run; expect: [] drops the paper run's own expectations.
sweep: faults-actuator
description: "joint E2 stuck from 2 s, or its increments at half gain"
base: ../../hosoda1998.yaml
set:
  duration_s: 8.0
  camera.noise_std: 1.0
  target.motions: [{kind: translate, axis: right, amount: 0.1, start_s: 1.0, end_s: 5.0}]
  expect: []
variants:
  - {label: "stuck1s", set: {faults: [{kind: actuator, joint: E2, stuck: true, start_s: 2.0, end_s: 3.0}]}}
  - {label: "gain0.5", set: {faults: [{kind: actuator, joint: E2, gain: 0.5, start_s: 2.0, end_s: 6.0}]}}
  - {label: "offset0.02", set: {faults: [{kind: actuator, joint: E2, offset: 0.02, start_s: 2.0, end_s: 3.0}]}}
seeds: 10
expect:
  - recovery.nonfinite_commands == 0
  - robustness.verdict in [tracked, recovered, stopped]
