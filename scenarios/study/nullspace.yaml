# Issue 12, item 3: does eq. (14)'s point task matter? The damping μ of {Ĵ_x N_a}⁺ from 0 to
# large, and eq. (13) (no point task) with the same guards, on the paper's path. Read
# null_share_median (‖u_null‖/‖u‖, the point term's share of the command) and the point errors.
sweep: study-nullspace
description: mu from 0 to 100 for eq14, and eq13, on the paper path.
base: ../hosoda1998.yaml
variants:
  - {label: eq13, set: {controller.law: eq13}}
  - {label: eq14 mu=0, set: {controller.null_damping: 0.0}}
  - {label: eq14 mu=0.5, set: {controller.null_damping: 0.5}}
  - {label: eq14 mu=2, set: {controller.null_damping: 2.0}}
  - {label: eq14 mu=5, set: {controller.null_damping: 5.0}}
  - {label: eq14 mu=20, set: {controller.null_damping: 20.0}}
  - {label: eq14 mu=100, set: {controller.null_damping: 100.0}}
seeds: 10
expect:
  - outcome in [completed, diverged]
