# Points only: eq. (5) on the four tracked points, same target path and start as
# hosoda1998.yaml, for comparison with the affine controller of eq. (14).
#
# Eq. (5) has one gain matrix K on all 8 point coordinates; the task keeps the view unchanged,
# so x_d is constant and the feed-forward term vanishes; k_r = 0. K = 0.03·I equals the
# paper's translation gain on d; Ĵ_x(0) is the paper's. Same 0.3 deg/tick rate limit.
name: points_only
description: Eq. (5), points only, on the paper's target path.
seed: 0
duration_s: 84.0
period_s: 0.033
units: {joint: deg, angle: deg}
arm:
  # S2 20°, E1 40°, W1 30° points the camera horizontally; W1 = 0 would put E2 and W2 on
  # one axis (a wrist singularity). S3 is locked: the paper's Jacobians have 6 columns.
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
  law: eq5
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
  K_x: 0.03
  null_damping: 5.0
  rate_limit: 0.3
# What was found: eq. (5) holds the view through every motion, but it drifts while the target
# is still (rest phase: 7.5 px by 4 s, from the paper's arbitrary Ĵ_x(0); pybullet's renderer hid
# it, its images do not change below an edge pixel's motion) and has a 10.5 px transient in the
# first motion while Ĵ_x adapts.
expect:
  - outcome == completed
  - all.tracker_lost_any == false
  - phase[rest].back == false
  - phase[rest].peak_point_error_px > 5 px
  - phase[right].back == true
  - phase[up].back == true
  - phase[optical].back == true
  - phase[away].back == true
  - phase[right].peak_point_error_px > 8 px
