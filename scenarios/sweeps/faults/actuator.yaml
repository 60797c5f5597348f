# Robustness table (issue 11): joint E2 stuck from 2 s, or its increments at half gain.
# A short path at 160 px (the paper's first motion, 0.1 m right over 1-5 s, 8 s), so that
# the table fits the machine: see results/faults/README.md. camera.noise_std = 1 makes
# every seed a different run; expect: [] drops the paper run's own expectations.
sweep: faults-actuator
description: "joint E2 stuck from 2 s, or its increments at half gain"
base: ../../hosoda1998.yaml
set:
  duration_s: 8.0
  camera.width_px: 160
  camera.height_px: 160
  camera.noise_std: 1.0
  tracker.template_px: 11
  tracker.search_px: 6
  tracker.min_marker_area_px: 4
  target.motions: [{kind: translate, axis: right, amount: 0.1, start_s: 1.0, end_s: 5.0}]
  expect: []
variants:
  - {label: "stuck1s", set: {faults: [{kind: actuator, joint: E2, stuck: true, start_s: 2.0, end_s: 3.0}]}}
  - {label: "gain0.5", set: {faults: [{kind: actuator, joint: E2, gain: 0.5, start_s: 2.0, end_s: 6.0}]}}
seeds: 3
expect:
  - recovery.nonfinite_commands == 0
  - robustness.verdict in [tracked, recovered, stopped]
