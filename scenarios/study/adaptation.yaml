# Issue 12, item 4: how Ĵ approaches J. RLS and its forgetting factor ρ, the initial weight W0,
# the unit of λ (units.lambda: percent scales that row by 100) and a short deterministic
# excitation before the target moves (the paper's first motion starts at 4 s). Read
# J_a_rel_error, J_x_rel_error, lambda_row_ratio and gain_eig_min per phase (the log's truth).
sweep: study-adaptation
description: RLS and rho, W0, lambda in percent, a short excitation, on the paper path.
base: ../hosoda1998.yaml
set: {camera.noise_std: 2.0, expect: []}   # the paper checks of hosoda1998.yaml are not this study's; see the page
# Found in the full run (results/study/README.md; identical seeds: no camera noise): the
# paper's fixed-W estimator leaves Ĵ_a's λ row 468x the true one at the end; RLS with ρ = 0.99
# brings it to 8x and gives the smallest peak (7.0 px against 9.3); ρ = 0.95 diverges on the
# full path (74 px; the reduced run had found 1.7x); λ in percent: 3.3x but 18.5 px peak.
variants:
  - {label: fixed W (paper), set: {expect: ["phase[4].lambda_row_ratio > 100"]}}
  - {label: rls rho=0.99, set: {estimator.kind: rls, estimator.rho_a: 0.99, estimator.rho_x: 0.99,
                                 expect: ["phase[4].lambda_row_ratio < 20", "all.peak_point_error_px < 12.5"]},
     expect: ["mean(phase[4].lambda_row_ratio) < 10", "mean(all.peak_point_error_px) < 10"]}
  - {label: rls rho=0.95, set: {estimator.kind: rls, estimator.rho_a: 0.95, estimator.rho_x: 0.95,
                                 expect: ["all.peak_point_error_px > 50"]}}
  - {label: W0=10, set: {estimator.W0: 10.0}}
  - {label: lambda percent, set: {units.lambda: percent, expect: ["phase[rest].lambda_row_ratio < 10"]}}
  - {label: excitation 0.05 deg to 3.5 s, set: {controller.excitation: {amplitude_deg: 0.05, until_s: 3.5}}}
  - {label: lambda percent + excitation, set: {units.lambda: percent, controller.excitation: {amplitude_deg: 0.05, until_s: 3.5}}}
seeds: 10
expect:
  - outcome in [completed, diverged]
