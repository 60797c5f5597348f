# Fault scenario (issue 11): The camera skips 5 % of the frames (no image, no command), whole run.
# The paper's 84 s path and the numbers of scenarios/hosoda1998.yaml (copied, so that
# this file is the whole experiment), the recovery defaults, and the faults below.
name: faults_drop_frames_skip
description: "The camera skips 5 % of the frames (no image reaches the servo, which sends no command), whole run."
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
estimator: {kind: fixed, rho_a: 1.0, rho_x: 1.0, W0: 1.0}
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
  rate_limit: 0.25
# What the paper's Figures 9-12 show, as checks (avs run exits 1 when one fails): the run ends
# with no lost template and no diverging estimate, every phase ends with the view back within
# the tolerances (|d| < 2 px, |λ - 1| < 0.01, |φ| < 0.5°, points within 5 px over the phase's
# last second), and each motion moves its own feature most (peaks normalised by the tolerances).
faults:
  - {kind: drop_frames, rate: 0.05, mode: skip}
expect:
  - outcome == completed
  - recovery.nonfinite_commands == 0
  - safe_stop.stopped == false
  - robustness.verdict in [tracked, recovered]
