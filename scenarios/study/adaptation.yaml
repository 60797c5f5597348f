# Issue 12, item 4: how Ĵ approaches J. RLS and its forgetting factor ρ, the initial weight W0,
# the unit of λ (units.lambda: percent scales that row by 100) and a short deterministic
# excitation before the target moves (the paper's first motion starts at 4 s). Read
# J_a_rel_error, J_x_rel_error, lambda_row_ratio and gain_eig_min per phase (the log's truth).
sweep: study-adaptation
description: RLS and rho, W0, lambda in percent, a short excitation, on the paper path.
base: ../hosoda1998.yaml
variants:
  - {label: fixed W (paper), set: {}}
  - {label: rls rho=0.99, set: {estimator.kind: rls, estimator.rho_a: 0.99, estimator.rho_x: 0.99}}
  - {label: rls rho=0.95, set: {estimator.kind: rls, estimator.rho_a: 0.95, estimator.rho_x: 0.95}}
  - {label: W0=10, set: {estimator.W0: 10.0}}
  - {label: lambda percent, set: {units.lambda: percent}}
  - {label: excitation 0.05 deg to 3.5 s, set: {controller.excitation: {amplitude_deg: 0.05, until_s: 3.5}}}
  - {label: lambda percent + excitation, set: {units.lambda: percent, controller.excitation: {amplitude_deg: 0.05, until_s: 3.5}}}
seeds: 10
expect:
  - outcome in [completed, diverged]
