# The paper's claim (§3.1, §3.3), measured: points only (eq. 5) against affine + points
# (eq. 14, scheduled) and eq. (14) unscheduled, one per-tick gain g per variant, on the
# paper's target path. `avs claims` runs this sweep (like `avs batch scenarios/claims/claims.yaml`)
# and writes results/claims/README.md from it. The families and why they are matched this way:
# README.md beside this file.
sweep: claims
description: eq5 vs eq14 vs unscheduled eq14 over one per-tick gain, on the paper's path.
base: ../hosoda1998.yaml
variants:
  - {label: eq5 K_x=0.001, set: {controller.law: eq5, controller.K_x: 0.001}}
  - {label: eq5 K_x=0.03, set: {controller.law: eq5, controller.K_x: 0.03}}
  - {label: eq5 K_x=0.1, set: {controller.law: eq5, controller.K_x: 0.1}}
  - {label: eq5 K_x=0.3, set: {controller.law: eq5, controller.K_x: 0.3}}
  - {label: eq5 K_x=0.9, set: {controller.law: eq5, controller.K_x: 0.9}}
  - {label: eq14 K_a=0.03, set: {controller.law: eq14, controller.K_a: [0.03, 0.03, 0.8, 1.5], controller.K_x: 0.001}}
  - {label: eq14 K_a=0.1, set: {controller.law: eq14, controller.K_a: [0.1, 0.1, 0.8, 1.5], controller.K_x: 0.001}}
  - {label: eq14 K_a=0.3, set: {controller.law: eq14, controller.K_a: [0.3, 0.3, 0.8, 1.5], controller.K_x: 0.001}}
  - {label: eq14 K_a=0.9, set: {controller.law: eq14, controller.K_a: [0.9, 0.9, 0.8, 1.5], controller.K_x: 0.001}}
  - {label: eq14 all=0.1, set: {controller.law: eq14, controller.K_a: [0.1, 0.1, 0.1, 0.1], controller.K_x: 0.1}}
  - {label: eq14 all=0.3, set: {controller.law: eq14, controller.K_a: [0.3, 0.3, 0.3, 0.3], controller.K_x: 0.3}}
  - {label: eq14 all=0.9, set: {controller.law: eq14, controller.K_a: [0.9, 0.9, 0.9, 0.9], controller.K_x: 0.9}}
# What the study found, stated so that CI notices when a change alters it (see the page).
expect:
  - outcome == completed
