# affine + points, eq. (14): translation gains K_a[0], K_a[1] = 0.03; scale 0.8, rotation 1.5 and K_x = 0.001 as in the paper
label: eq14 K_a=0.03
controller.law: eq14
controller.K_a: [0.03, 0.03, 0.8, 1.5]
controller.K_x: 0.001
