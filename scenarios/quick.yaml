# quick: a first try in a few seconds - small images, one move right (`avs run scenarios/quick.yaml`).
# The same as what `avs new NAME` writes; every field: README, "Scenario reference".
# Units are in the names; joint increments and phi in degrees (units: below).
name: quick
description: A first try - one 0.1 m move right on 160x160 images, 6 s simulated.
seed: 0                     # seeds the only randomness: camera noise
duration_s: 6.0             # simulated time [s]; every motion must end by then
period_s: 0.033             # control (and camera) period [s]
units: {joint: deg, angle: deg}
arm:
  # start angles [deg] of the PA-10's S1 S2 S3 E1 E2 W1 W2: the camera looks horizontally
  start_deg: {S1: 0.0, S2: 20.0, S3: 0.0, E1: 40.0, E2: 0.0, W1: 30.0, W2: 0.0}
  locked_joint: S3          # held still; the other six are controlled (J has 6 columns)
camera: {width_px: 160, height_px: 160, fov_deg: 40.0}   # small images run fast
tracker: {template_px: 11, search_px: 6, min_marker_area_px: 4}  # sized for 160 px
target:
  distance_m: 2.0           # the planar target with four dark markers, in front of the camera
  motions:                  # there and back; axes in the initial camera frame
    - {kind: translate, axis: right, amount: 0.1, start_s: 1.0, end_s: 4.0}   # [m], [s]
features: {origin: desired_centroid}  # measure X and X_d from the desired points' centroid
estimator: {kind: fixed, rho_a: 1.0, rho_x: 1.0, W0: 1.0}  # eq. (4) with fixed W_i
controller:
  law: eq14                 # affine features first, the points in their null space
  J_a0:                     # J_a hat(0): 4 x 6, the paper's initial guess
    - [ 5,  0,  0, 5,  0, 1]
    - [ 0, -5, -1, 1, -5, 1]
    - [ 1,  1,  1, 1,  0, 2]
    - [-5,  1,  1, 1,  1, 1]
  J_x0:                     # J_x hat(0): 8 x 6 (four points, x and y)
    - [1,  0,  0, 1,  0, 1]
    - [0, -1, -1, 1, -1, 1]
    - [2,  0,  0, 1,  0, 2]
    - [0, -2, -1, 1, -1, 2]
    - [3,  0,  0, 1,  0, 1]
    - [0, -3, -1, 3, -1, 1]
    - [4,  0,  0, 4,  0, 1]
    - [0, -4, -1, 1, -4, 1]
  K_a: [0.03, 0.03, 0.8, 1.5]   # gains on d_x, d_y, lambda, phi
  K_x: 0.001                # gain on the points (eq. 14's null-space term)
  null_damping: 5.0         # mu of the damped {J_x N_a}+ (0: the paper's plain inverse)
  rate_limit: 0.25          # largest |u_j| per tick [deg]; 0 = none
log: {format: mcap}         # mcap, rosbag2 (storage mcap or sqlite3) or rosbag1
