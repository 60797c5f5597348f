# points only, eq. (5): one per-tick gain K_x for every image coordinate
label: eq5 K_x=0.3
controller.law: eq5
controller.K_x: 0.3
