# Issue 12, item 3: does eq. (14)'s point task matter? The damping μ of {Ĵ_x N_a}⁺ from 0 to
# large, and eq. (13) (no point task) with the same guards, on the paper's path. Read
# null_share_median (‖u_null‖/‖u‖, the point term's share of the command) and the point errors.
sweep: study-nullspace
description: mu from 0 to 100 for eq14, and eq13, on the paper path.
base: ../hosoda1998.yaml
set: {camera.noise_std: 2.0, expect: []}   # the paper checks of hosoda1998.yaml are not this study's; see the page
# Found in the full run (results/study/README.md; identical seeds: no camera noise): the point
# term's share of u falls from 96 % (μ = 0) to nothing (μ ≥ 20), where eq. (14) is eq. (13);
# the paper's μ = 5 leaves it 12 %. The less the point term acts, the smaller the peak point
# error on this path: 26.2 px at μ = 0, 9.3 at μ = 5, 8.4 px for eq. (13) and μ = 100.
variants:
  - {label: eq13, set: {controller.law: eq13, expect: ["study.null_share_median < 0.000001",
                                                        "all.peak_point_error_px < 10.5"]},
     expect: ["mean(all.peak_point_error_px) < 9"]}
  - {label: eq14 mu=0, set: {controller.null_damping: 0.0, expect: ["study.null_share_median > 0.5",
                                                                     "all.peak_point_error_px > 15"]},
     expect: ["mean(all.peak_point_error_px) > 20"]}
  - {label: eq14 mu=0.5, set: {controller.null_damping: 0.5}}
  - {label: eq14 mu=2, set: {controller.null_damping: 2.0}}
  - {label: eq14 mu=5, set: {controller.null_damping: 5.0, expect: ["study.null_share_median < 0.3",
                                                                    "study.null_share_median > 0.02"]},
     expect: ["mean(all.peak_point_error_px) > 9"]}
  - {label: eq14 mu=20, set: {controller.null_damping: 20.0, expect: ["study.null_share_median < 0.05"]}}
  - {label: eq14 mu=100, set: {controller.null_damping: 100.0, expect: ["study.null_share_median < 0.01"]},
     expect: ["mean(all.peak_point_error_px) < 9"]}   # the less the point task acts, the smaller the peak
seeds: 10
expect:
  - outcome in [completed, diverged]
