# Issue 12, item 5: every comparison over seeds, camera noise σ = 0, 2, 5 grey levels and a
# tracking latency of 0 and 1 frames (the faults layer's latency), points only (eq. 5) against
# the paper's eq. (14), on the paper's path. Tables: mean ± std and the worst seed (avs study).
sweep: study-statistics
description: eq5 vs eq14 over 10 seeds, noise 0/2/5 and latency 0/1 frames.
base: ../hosoda1998.yaml
set: {expect: []}   # the paper checks of hosoda1998.yaml are not this study's; see the page
# Found in the full run (results/study/README.md): eq. (14)'s peak point error does not move
# with camera noise (9.26 px at σ = 0, 9.26 ± 0.003 at σ = 2, 9.27 ± 0.008 at σ = 5) while
# eq. (5)'s grows (10.5, 11.2 ± 2.3, 14.8 ± 3.9 px; worst seed 19 px); one frame of latency
# hurts both, eq. (5) more (σ = 2: 62.9 ± 43 px, worst 124, against 40.3 ± 15, worst 58).
variants:
  - {label: eq5 K_x=0.03, set: {controller.law: eq5, controller.K_x: 0.03,
                                 expect: ["all.peak_point_error_px < 130"]},
     expect: ["mean(all.peak_point_error_px) < 65"]}
  - {label: eq14 paper, set: {controller.law: eq14, expect: ["all.peak_point_error_px < 80"]},
     expect: ["mean(all.peak_point_error_px) < 45"]}
grid:
  camera.noise_std: [0.0, 2.0, 5.0]
  faults:
    - []
    - [{kind: latency, frames: 1}]
seeds: 10
expect:
  - outcome in [completed, diverged]
