# Robustness table (issue 11): salt-and-pepper noise over the whole run.
# A short path at the paper's 512 px, camera and tracker (its first motion, 0.1 m right over
# 1-5 s, 8 s), 10 seeds: see results/faults/README.md. camera.noise_std = 1 makes
# every seed a different run; expect: [] drops the paper run's own expectations.
sweep: faults-salt_pepper
description: "salt-and-pepper noise over the whole run"
base: ../../hosoda1998.yaml
set:
  duration_s: 8.0
  camera.noise_std: 1.0
  target.motions: [{kind: translate, axis: right, amount: 0.1, start_s: 1.0, end_s: 5.0}]
  expect: []
# Found (results/faults/README.md): up to 5 % every seed is tracked; at 15 % the templates are
# lost and found again in the wrong place, and 7 of 10 seeds end with the view not back and no
# stop (failed), 2 stop safely, 1 recovers. Stated per strength so that CI notices a change.
variants:
  - {label: "rate=0.01", set: {faults: [{kind: noise, model: salt_pepper, rate: 0.01}],
                               expect: ["robustness.verdict in [tracked, recovered, stopped]"]}}
  - {label: "rate=0.05", set: {faults: [{kind: noise, model: salt_pepper, rate: 0.05}],
                               expect: ["robustness.verdict in [tracked, recovered, stopped]"]}}
  - {label: "rate=0.15", set: {faults: [{kind: noise, model: salt_pepper, rate: 0.15}],
                               expect: ["robustness.verdict != tracked"]}}
seeds: 10
expect:
  - recovery.nonfinite_commands == 0
