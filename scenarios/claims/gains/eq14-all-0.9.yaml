# affine + points, eq. (14), NO gain scheduling: the same per-tick gain 0.9 on every affine
# feature (d_x, d_y, λ, φ) and on the point coordinates (K_x), i.e. the distortional
# directions are driven as fast as translation. The ablation of the paper's claim.
label: eq14 all=0.9
controller.law: eq14
controller.K_a: [0.9, 0.9, 0.9, 0.9]
controller.K_x: 0.9
