# The --setup file of `avs reprocess BAG --image-topic T --joint-topic J --setup THIS.yaml`:
# what a bag avs did not write cannot say. Documented in docs/foreign-bags.md.
# Example: a 6-joint arm with an eye-in-hand camera, recorded with four dark markers in view.

# The controlled joints, as named in the bag's sensor_msgs/JointState, in the column order of
# J hat and of u. Joints in the messages but not here (a gripper, a locked joint) are ignored.
joints: [shoulder_pan, shoulder_lift, elbow, wrist_1, wrist_2, wrist_3]

# Unit of u and of J hat(0)'s columns (JointState positions are radians; converted once).
units: {joint: deg, angle: deg}

# Where the templates are cut in the first image, (column, row) [px], pixel centres at
# integers. Omit it to detect tracker.n_markers dark markers in the first image instead.
initial_points:
  - [210.0, 180.0]
  - [300.0, 182.0]
  - [298.0, 270.0]
  - [208.0, 268.0]

# x_d, the desired points [px]. Omit it to keep the first view (x_d = the first points).
# points_desired: [[212.0, 181.0], [302.0, 181.0], [302.0, 271.0], [212.0, 271.0]]

tracker: {template_px: 21, search_px: 12, lost_score: 40}   # as in a scenario
features: {origin: desired_centroid}
estimator: {kind: fixed, rho_a: 1.0, rho_x: 1.0, W0: 1.0}   # eq. (4)

controller:
  law: eq14
  J_a0:                     # J_a hat(0): 4 x (number of joints)
    - [ 5,  0,  0, 5,  0, 1]
    - [ 0, -5, -1, 1, -5, 1]
    - [ 1,  1,  1, 1,  0, 2]
    - [-5,  1,  1, 1,  1, 1]
  J_x0:                     # J_x hat(0): 2P x (number of joints), P = 4 points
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
