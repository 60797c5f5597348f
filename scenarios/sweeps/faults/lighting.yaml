# Robustness table (issue 11): a grey-level offset from 2 s to 4 s, ramped over 0.3 s.
# A short path at the paper's 512 px, camera and tracker (its first motion, 0.1 m right over
# 1-5 s, 8 s), 10 seeds: see results/faults/README.md. camera.noise_std = 1 makes
# every seed a different run; expect: [] drops the paper run's own expectations.
sweep: faults-lighting
description: "a grey-level offset from 2 s to 4 s, ramped over 0.3 s"
base: ../../hosoda1998.yaml
set:
  duration_s: 8.0
  camera.noise_std: 1.0
  target.motions: [{kind: translate, axis: right, amount: 0.1, start_s: 1.0, end_s: 5.0}]
  expect: []
variants:
  - {label: "offset=20", set: {faults: [{kind: lighting, offset: 20.0, start_s: 2.0, end_s: 4.0, ramp_s: 0.3}]}}
  - {label: "offset=40", set: {faults: [{kind: lighting, offset: 40.0, start_s: 2.0, end_s: 4.0, ramp_s: 0.3}]}}
  - {label: "offset=90", set: {faults: [{kind: lighting, offset: 90.0, start_s: 2.0, end_s: 4.0, ramp_s: 0.3}]}}
seeds: 10
expect:
  - recovery.nonfinite_commands == 0
  - robustness.verdict in [tracked, recovered, stopped]
