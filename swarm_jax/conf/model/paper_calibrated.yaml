# The reading calibrated to the paper's figures (swarm-calibrate, docs/calibration.md), run under
# limits=paper: the project's default (swarm_jax.params.PAPER_CALIBRATED). Departures from the
# literal text are marked (docs/readings.md).
name: paper_calibrated
obstacle_sum: mean                # reading 2: eq. (11) sums over all robots k; here their mean  [departs]
                                  #   (sum | mean | own | neighbourhood: the mean over each robot's linked robots and itself)
obstacle_damping_sign: 1          # reading 3: "+ k_kv^o c (v_k - v_o)" as printed
rotation: true
rotation_gain_force: per_obstacle # reading 5a: F_op of eq. (19) is the one obstacle's force
rotation_gain_norm: vector_sum    # reading 5b: w = (1 + c) ||F_t + F_op||
link_kd: zero_at_r0               # reading 7: k_d = -k_1j / r0, equilibrium at r0 as Sec. III-C says  [departs]
link_kd_sign: force               # reading 7: +k_d as in eq. (24)
