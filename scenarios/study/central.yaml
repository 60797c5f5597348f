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
variants:
  - {label: eq14 scheduled, set: {controller.K_a: [0.03, 0.03, 0.8, 1.5], controller.K_x: 0.001}}
  - {label: eq14 unscheduled, set: {controller.K_a: [0.1, 0.1, 0.1, 0.1], controller.K_x: 0.1}}
  - {label: eq14 scheduled equal-init, set: {controller.J_a0: from_J_x0}}
  - {label: eq5 K_x=0.03, set: {controller.law: eq5, controller.K_x: 0.03}}
  - {label: oracle K_x=0.1 (ground truth), set: {controller.law: oracle_ibvs, controller.K_x: 0.1}}
seeds: 10
expect:
  - outcome == completed
