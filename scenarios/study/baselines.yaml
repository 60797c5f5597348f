# Issue 12, item 2: fair baselines on the paper's path. eq. (5) and eq. (14) from the SAME
# initial guess (Ĵ_a(0) = M Ĵ_x(0), controller.J_a0: from_J_x0), and the calibrated oracle
# (the simulation's true J_x: a ground-truth reference, not an uncalibrated method), each with
# the same rate limit and damping (0.25 deg/tick, μ = 5; μ acts on eq. (14)'s null-space
# inverse only: eq. (5) has none) or none for all.
sweep: study-baselines
description: eq5 vs eq14 from one initial guess, and the oracle, with common or no guards.
base: ../hosoda1998.yaml
set: {camera.noise_std: 2.0, controller.J_a0: from_J_x0, expect: []}   # no paper checks of hosoda1998.yaml: not this study's

variants:
  - {label: eq5 K_x=0.03, set: {controller.law: eq5, controller.K_x: 0.03,
                                 expect: ["all.peak_point_error_px < 12"]},
     expect: ["mean(all.peak_point_error_px) < 11"]}
  - {label: eq14 paper gains, set: {controller.law: eq14, expect: ["all.peak_point_error_px > 7"]},
     # from the equal guess eq14 is seed-fragile even with the guards: some seeds 7 px, others 90
     expect: ["mean(all.peak_point_error_px) > 15", "max(all.peak_point_error_px) > 50"]}
  - {label: oracle K_x=0.1 (ground truth), set: {controller.law: oracle_ibvs, controller.K_x: 0.1,
                                                 expect: ["study.gain_eig_min > 0.99",
                                                          "all.peak_point_error_px > 40"]}}
zip:
  controller.rate_limit: [0.25, 0.0]
  controller.null_damping: [5.0, 0.0]
seeds: 10
# Found in the full run (results/study/README.md; identical seeds: no camera noise): from one
# initial guess and with the same guards, eq. (14) peaks at 7.7 px and eq. (5) at 10.5 px; with
# no guards for anyone eq. (5) is unchanged (its rate limit bound 4 ticks), eq. (14) breaks
# (82 px) and the calibrated oracle does worse than both either way (50 px, 45 px, in the move up).
expect:
  - outcome in [completed, diverged]
