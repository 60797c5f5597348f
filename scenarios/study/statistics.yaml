# Issue 12, item 5: every comparison over seeds, camera noise σ = 0, 2, 5 grey levels and a
# tracking latency of 0 and 1 frames (the faults layer's latency), points only (eq. 5) against
# the paper's eq. (14), on the paper's path. Tables: mean ± std and the worst seed (avs study).
sweep: study-statistics
description: eq5 vs eq14 over 10 seeds, noise 0/2/5 and latency 0/1 frames.
base: ../hosoda1998.yaml
set: {expect: []}   # the paper checks of hosoda1998.yaml are not this study's; see the page
variants:
  - {label: eq5 K_x=0.03, set: {controller.law: eq5, controller.K_x: 0.03}}
  - {label: eq14 paper, set: {controller.law: eq14}}
grid:
  camera.noise_std: [0.0, 2.0, 5.0]
  faults:
    - []
    - [{kind: latency, frames: 1}]
seeds: 10
expect:
  - outcome in [completed, diverged]
