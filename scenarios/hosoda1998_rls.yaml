# The paper's experiment with the other estimator the paper names: eq. (4) with W_i a
# covariance and rho_i = 0.99 a forgetting factor (recursive least squares; "when rho is in
# (0, 1] and W_i is a covariance matrix, the estimator is the least-mean-square method").
# Everything else as hosoda1998.yaml (damped null space, mu = 5), with a 0.3 deg/tick rate limit.
# The fixed-W estimator with rho = 1 corrects Ĵ by only |u|^2/(1+|u|^2) ~ 1 % per tick at
# 0.1 deg commands, so Ĵ_a's roll column is still the paper's arbitrary one when the rotation
# phase begins; RLS learns it during phases 1-2 and the rotation no longer drags d_x.
# rho = 0.99 is a narrow choice here: 0.995 adapts too slowly, 0.98 let ‖Ĵ‖ grow 40x.
name: hosoda1998_rls
description: The paper's gains with a recursive-least-squares estimator (forgetting factor 0.99).
seed: 0
duration_s: 84.0
period_s: 0.033
units: {joint: deg, angle: deg}
arm:
  start_deg: {S1: 0.0, S2: 20.0, S3: 0.0, E1: 40.0, E2: 0.0, W1: 30.0, W2: 0.0}
  locked_joint: S3
camera: {width_px: 512, height_px: 512, fov_deg: 40.0}
target:
  distance_m: 2.0
  motions:
    - {kind: translate, axis: right, amount: 0.25, start_s: 4.0, end_s: 17.0}
    - {kind: translate, axis: up, amount: 0.20, start_s: 27.0, end_s: 36.0}
    - {kind: rotate, axis: optical, amount: 10.0, start_s: 46.0, end_s: 52.0}
    - {kind: translate, axis: away, amount: 0.10, start_s: 62.0, end_s: 74.0}
features: {origin: desired_centroid}
estimator: {kind: rls, rho_a: 0.99, rho_x: 0.99, W0: 1.0}
controller:
  law: eq14
  J_a0:
    - [ 5,  0,  0, 5,  0, 1]
    - [ 0, -5, -1, 1, -5, 1]
    - [ 1,  1,  1, 1,  0, 2]
    - [-5,  1,  1, 1,  1, 1]
  J_x0:
    - [1,  0,  0, 1,  0, 1]
    - [0, -1, -1, 1, -1, 1]
    - [2,  0,  0, 1,  0, 2]
    - [0, -2, -1, 1, -1, 2]
    - [3,  0,  0, 1,  0, 1]
    - [0, -3, -1, 3, -1, 1]
    - [4,  0,  0, 4,  0, 1]
    - [0, -4, -1, 1, -4, 1]
  K_a: [0.03, 0.03, 0.8, 1.5]
  K_x: 0.001
  null_damping: 5.0
  rate_limit: 0.3
# What was found (README, "Results"), stated so that CI notices when a change alters it: RLS
# holds the view through every phase, and fails only phase 4's "own feature moves most" check
# because it holds λ within 0.001 (a tenth of its tolerance), so φ noise is the largest
# normalised error.
expect:
  - outcome == completed
  - all.tracker_lost_any == false
  - all.estimate_diverging == false
  - all.back == true
  - phase[away].own_feature_moves_most == false
  - phase[away].peak.lambda < 0.002
