# Issue 12, item 7: the seventh joint. The default locks S3 (the paper's Jacobians have six
# columns); arm.locked_joint: none controls all seven, Ĵ(0)'s S3 column starting as S1's (the
# documented rule), with and without a joint-limit-avoidance k_r in the remaining null space.
sweep: study-seventh
description: S3 locked (the paper) against all seven joints, with and without joint-limit avoidance.
base: ../hosoda1998.yaml
set: {camera.noise_std: 2.0, expect: []}   # the paper checks of hosoda1998.yaml are not this study's; see the page
# Found in the full run (results/study/README.md; identical seeds: no camera noise): seven
# joints change little (peak 9.21 against 9.26 px, worst-phase residual ratio 1.49 against
# 1.33); with joint-limit avoidance in the null space the peak is 8.2 px and the worst phase
# 0.90, but the view is not back within the tolerances in every phase (no return time).
variants:
  - {label: S3 locked (paper), set: {expect: ["all.peak_point_error_px < 9.5"]}}
  - {label: seven joints, set: {arm.locked_joint: none, expect: ["all.peak_point_error_px < 16"]},
     expect: ["mean(all.peak_point_error_px) > 9.3"]}   # no better than S3 locked
  - {label: seven joints + limit avoidance, set: {arm.locked_joint: none, controller.k_r: joint_limit_avoidance, controller.k_r_gain: 0.05,
                                                   expect: ["all.peak_point_error_px < 8.5"]},
     expect: ["mean(all.point_residual_ratio) > 1.0"]}   # a lower peak, but the view worse than at rest somewhere
seeds: 10
expect:
  - outcome in [completed, diverged]
