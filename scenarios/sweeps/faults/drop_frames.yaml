# Robustness table (issue 11): dropped frames over the whole run, repeated or skipped.
# A short path at the paper's 512 px, camera and tracker (its first motion, 0.1 m right over
# 1-5 s, 8 s), 10 seeds: see results/faults/README.md. camera.noise_std = 1 makes
# every seed a different run; expect: [] drops the paper run's own expectations.
sweep: faults-drop_frames
description: "dropped frames over the whole run: the camera repeats the last frame, or skips (no image)"
base: ../../hosoda1998.yaml
set:
  duration_s: 8.0
  camera.noise_std: 1.0
  target.motions: [{kind: translate, axis: right, amount: 0.1, start_s: 1.0, end_s: 5.0}]
  expect: []
variants:
  - {label: "rate=0.1", set: {faults: [{kind: drop_frames, rate: 0.1}]}}
  - {label: "rate=0.3", set: {faults: [{kind: drop_frames, rate: 0.3}]}}
  - {label: "skip rate=0.1", set: {faults: [{kind: drop_frames, rate: 0.1, mode: skip}]}}
  - {label: "skip rate=0.3", set: {faults: [{kind: drop_frames, rate: 0.3, mode: skip}]}}
seeds: 10
expect:
  - recovery.nonfinite_commands == 0
  - robustness.verdict in [tracked, recovered, stopped]
