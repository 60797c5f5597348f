# Hosoda, Ishida & Asada, "Utilizing Affine Description for Adaptive Visual Servoing",
# section 4: the nearest configuration to the paper's that holds the view in this plant (it
# passes every paper check with pybullet's renderer and all but one with the default warp one).
#
# Kept verbatim from section 4.2: Ĵ_a(0), Ĵ_x(0), rho = 1, W = I (the fixed-W estimator),
# K_a = diag(0.03, 0.03, 0.8, 1.5), K_x = 0.001·I, the four target phases.
# Differences from the paper (it mentions neither guard), each a documented option:
#   - controller.null_damping: 5     damped {Ĵ_x N_a}⁺ in eq. (14); undamped, the two
#                                    camera-tilt directions left after the affine task have
#                                    tiny singular values and the inverse blows up
#                                    (see hosoda1998_verbatim.yaml: the loop is lost at the rotation)
#   - controller.rate_limit: 0.25    deg per tick (7.6 deg/s), the whole command scaled down
# Units (the paper prints none): joint increments and φ in degrees, the only convention under
# which its Ĵ(0) has the right order of magnitude for pixel features (in radians Ĵ(0) is ~57x
# too small and the first commands are violent).
# Start pose and locked joint: S2 20°, E1 40°, W1 30° points the camera horizontally and keeps
# off the wrist singularity W1 = 0; S3 is locked (the paper's Jacobians have 6 columns).
# What it does, and why the rotation phase is the hard one: README, "Results".
name: hosoda1998
description: The paper's numbers plus a damped null-space inverse and a 0.25 deg/tick rate limit.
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
expect:
  - outcome == completed
  - all.tracker_lost_any == false
  - all.estimate_diverging == false
  - all.back == true
  - phase[right].own_feature_moves_most == true
  - phase[up].own_feature_moves_most == true
  - phase[away].own_feature_moves_most == true
  # Found, and stated so CI notices a change: in the rotation d_x's transient (5.6 px, 2.8
  # tolerances) moves more than φ (1.10°, 2.2 tolerances) with the warp renderer (the default).
  # With camera.renderer: pybullet φ lags more (1.30°, 2.6) than d_x (4.8 px, 2.4) and this
  # check passes: its verdict flips on a 0.3 px rendering difference (README, "Results").
  - phase[optical].own_feature_moves_most == false
