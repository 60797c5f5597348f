# Hosoda, Ishida & Asada, "Utilizing Affine Description for Adaptive Visual Servoing",
# section 4: the paper's numbers, verbatim, and nothing else.
#
# Ĵ_a(0), Ĵ_x(0), rho = 1, W = I, K_a and K_x are copied from section 4.2; the target path is
# the paper's four phases. No damping of the null-space inverse and no rate limit (the paper
# mentions neither). Units (the paper prints none): joint increments and φ in degrees, the
# only convention under which its Ĵ(0) has the right order of magnitude for pixel features
# (in radians Ĵ(0) is ~57x too small and the first commands are violent). See the README for what this run does.
name: hosoda1998_verbatim
description: The paper's experiment with its printed numbers and no added guards.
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
  null_damping: 0.0
  rate_limit: 0.0
# What was found (README, "Results"), stated so that CI notices when a change alters it: the
# paper's numbers alone do not hold the view here. Phase 2 ends with λ not back; at the
# rotation the loop is lost (README, "Results").
expect:
  - phase[up].back == false
  # The divergence monitor (recovery.monitor, on by default) stops the arm at the rotation's
  # start, before a 16.6 deg/tick command is sent. With --set recovery.monitor.enabled=false
  # (the plain loop) all templates are lost at 50.13 s and the arm is driven into its limits.
  - safe_stop.stopped == true
  - safe_stop.reason == command_limit
  - safe_stop.t_s < 52 s
  - recovery.nonfinite_commands == 0
