# The project's default reading: the one that reproduces Fig. 6 and Fig. 8 (README, docs/readings.md).
name: default
obstacle_sum: sum               # row 2: literal (every robot gets the same obstacle term)
obstacle_damping_sign: 1        # row 3: literal sign; the gain k_ov is 0 by default
rotation: true
rotation_gain_force: per_obstacle   # row 5a: literal
rotation_gain_norm: sum_of_norms    # row 5b: w = (1 + c)(||F_t|| + ||F_op||), nonzero at the balance point
link_kd: zero_at_r0             # row 7: equilibrium at r0, as Sec. III-C describes
link_kd_sign: force
