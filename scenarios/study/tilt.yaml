# The paper's central case (§3.1, Fig. 3 (c)): the target rotates about axes IN the image
# plane (tilts), which the affine description turns into a scale/shear/aspect change that the
# controller should treat slowly (§3.3: K_a large for (a), (b), K_x small for the rest).
# The paper's numbers (hosoda1998.yaml), three tilts there and back:
#   about the image x axis (axis right), about the image y axis (axis down), and about the
#   diagonal [1, 1, 0] (both at once). The target rotates about its own centre.
# The study sweep central.yaml runs this with and without the paper's gain scheduling.
name: study-tilt
description: The paper's setup; the target tilts 20 deg about the image x, y and diagonal axes.
seed: 0
duration_s: 42.0
period_s: 0.033
units: {joint: deg, angle: deg}
arm:
  start_deg: {S1: 0.0, S2: 20.0, S3: 0.0, E1: 40.0, E2: 0.0, W1: 30.0, W2: 0.0}
  locked_joint: S3
camera: {width_px: 512, height_px: 512, fov_deg: 40.0}
target:
  distance_m: 2.0
  motions:
    - {kind: rotate, axis: [1, 0, 0], amount: 20.0, start_s: 4.0, end_s: 12.0}
    - {kind: rotate, axis: [0, 1, 0], amount: 20.0, start_s: 16.0, end_s: 24.0}
    - {kind: rotate, axis: [1, 1, 0], amount: 20.0, start_s: 28.0, end_s: 36.0}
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
expect:
  - outcome == completed
