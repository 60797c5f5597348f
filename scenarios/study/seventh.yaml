# Issue 12, item 7: the seventh joint. The default locks S3 (the paper's Jacobians have six
# columns); arm.locked_joint: none controls all seven, Ĵ(0)'s S3 column starting as S1's (the
# documented rule), with and without a joint-limit-avoidance k_r in the remaining null space.
sweep: study-seventh
description: S3 locked (the paper) against all seven joints, with and without joint-limit avoidance.
base: ../hosoda1998.yaml
set: {expect: []}   # the paper checks of hosoda1998.yaml are not this study's; see the page
variants:
  - {label: S3 locked (paper), set: {}}
  - {label: seven joints, set: {arm.locked_joint: none}}
  - {label: seven joints + limit avoidance, set: {arm.locked_joint: none, controller.k_r: joint_limit_avoidance, controller.k_r_gain: 0.05}}
seeds: 10
expect:
  - outcome in [completed, diverged]
