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
  - {label: eq14 scheduled, set: {controller.K_a: [0.03, 0.03, 0.8, 1.5], controller.K_x: 0.001,
                                   expect: ["all.point_residual_ratio > 0.7"]}}
  - {label: eq14 unscheduled, set: {controller.K_a: [0.1, 0.1, 0.1, 0.1], controller.K_x: 0.1}}
  - {label: eq14 scheduled equal-init, set: {controller.J_a0: from_J_x0}}
  - {label: eq5 K_x=0.03, set: {controller.law: eq5, controller.K_x: 0.03}}
  - {label: oracle K_x=0.1 (ground truth), set: {controller.law: oracle_ibvs, controller.K_x: 0.1,
                                                 expect: ["study.gain_eig_min > 0.99"]}}
seeds: 10
# Findings below are from the reduced run (avs study --reduced, see results/study/README.md);
# the full run must confirm them (the nightly experiments workflow repeats it).
# A tilt reads in x_a as a λ change (the view shrinks) and leaves an aspect (x, y tilts) or a
# shear (the diagonal tilt) that x_a cannot see; no controller removes it (peak ≈ uncompensated).
expect:
  - outcome == completed
  - phase[1].uncompensated.lambda > 0.01
  - phase[1].uncompensated.aspect > 0.01
  - phase[1].peak.aspect > 0.02
  - phase[2].peak.aspect > 0.02
  - phase[3].peak.shear > 0.02
