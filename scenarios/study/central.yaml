# Issue 12, item 1: the central case. tilt.yaml (three tilts) with the paper's gain scheduling
# (K_a = diag(0.03, 0.03, 0.8, 1.5) on the affine features, K_x = 0.001 on the points: fast
# for translation/scale/rotation, slow for the rest) against no scheduling (one gain for every
# feature) and against the baselines, every family with the same rate limit and damping.
# Read: phase[k].uncompensated.* (what the view does with the arm still), phase[k].peak.shear
# and .aspect (the parts of A that x_a leaves out), point_residual_ratio (0 perfect, 1 = the arm
# did nothing), gain_eig_min. Results: results/study/README.md (avs study).
sweep: study-central
description: The tilts with and without the paper's gain scheduling, and the baselines.
base: tilt.yaml
set: {camera.noise_std: 2.0}   # seeds differ by their camera noise; without it, ten seeds are ten copies
variants:
  - {label: eq14 scheduled, set: {controller.K_a: [0.03, 0.03, 0.8, 1.5], controller.K_x: 0.001,
                                   expect: ["all.point_residual_ratio > 1.1"]}}
  - {label: eq14 unscheduled, set: {controller.K_a: [0.1, 0.1, 0.1, 0.1], controller.K_x: 0.1,
                                     expect: ["all.point_residual_ratio < 1.1"]}}
  - {label: eq14 scheduled equal-init, set: {controller.J_a0: from_J_x0},
     expect: ["mean(all.point_residual_ratio) > 1.0"]}   # no better than an arm at rest, and seed-dependent
  - {label: eq5 K_x=0.03, set: {controller.law: eq5, controller.K_x: 0.03,
                                 expect: ["all.point_residual_ratio > 2.0"]}}
  - {label: oracle K_x=0.1 (ground truth), set: {controller.law: oracle_ibvs, controller.K_x: 0.1,
                                                 expect: ["study.gain_eig_min > 0.99",
                                                          "all.peak_point_error_px < 5.5"]}}
seeds: 10
# Found in the full run (results/study/README.md; the nightly experiments workflow repeats it;
# the seeds give identical runs here: without camera noise the simulation is deterministic):
# a 20° tilt moves the points by only 3.9 px (6.2 px diagonal) and reads in x_a as a λ change
# plus an aspect (x, y tilts) or a shear (diagonal) of ~0.03 that x_a cannot see and no
# controller removes (peak ≈ uncompensated). The paper's scheduling leaves the points worse
# than an arm at rest (residual ratio 1.25 worst tilt), unscheduled 1.01, equal-init 0.96,
# eq. (5) 2.71, the ground-truth oracle 1.17 (peak 5.0 px).
expect:
  - outcome == completed
  - phase[1].uncompensated.lambda > 0.01
  - phase[1].uncompensated.aspect > 0.01
  - phase[1].peak.aspect > 0.02
  - phase[2].peak.aspect > 0.02
  - phase[3].peak.shear > 0.02
