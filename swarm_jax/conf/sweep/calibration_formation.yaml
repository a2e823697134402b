# @package _global_
# The calibration rerun with the formation's connectivity after it first forms as a criterion
# and both readings of Fig. 8's "towards the left" scored (docs/calibration.md):
#
#   swarm-calibrate sweep=calibration_formation calibration.refine_rounds=0 \
#       calibration.left=figure hydra.run.dir=outputs/calibration_formation
#
# A refinement round the contenders of the full calibration (sweep=calibration, 110 592
# variants, 47 min): the readings that can still win on the tie rule (the link force zero at
# r0, the only link reading that keeps a formation, with at most one other departure from the
# text) and the two best of the coarse grid with two other departures, on the axes that can
# matter: the limits round (2, 0.25), r_alpha from the calibrated 20.2371 to 26 (the wall's
# formation breaks only near r0) and k_ov 0 or 0.5 (a departure: Table I has none). The same
# starts as the full calibration: printed and 3 moved copies per case, 600 s simulated.
# 8 readings x 108 points x 8 runs = 6 912 variants.
sweep:
  name: calibration_formation
  description: contenders x limits x r_alpha x k_ov on the paper cases, formation kept (600 s)
  space:
    sampler: grid
    axes:
      - {name: sim.v_max, values: [1.7818, 2.0, 2.5198]}
      - {name: sim.u_max, values: [0.1768, 0.25, 0.3536]}
      - {name: gains.r_alpha, values: [20.2371, 20.5, 21.0, 22.0, 24.0, 26.0]}
      - {name: gains.k_ov, values: [0.0, 0.5]}
  scenarios:
    - {name: paper_u_trap, family: paper_u_trap}
    - {name: paper_u_trap_moved, family: paper_u_trap, count: 3, seed: 1, start_jitter: 2.0}
    - {name: paper_wall, family: paper_wall}
    - {name: paper_wall_moved, family: paper_wall, count: 3, seed: 2, start_jitter: 2.0}
  reading_grid: {}
  readings:
    # one departure: the link force zero at r0 (reading 7), the rest literal
    - {name: sum/per_obstacle/vector_sum/zero_at_r0/force/1, overrides: {obstacle_sum: sum, rotation_gain_force: per_obstacle, rotation_gain_norm: vector_sum, link_kd: zero_at_r0, link_kd_sign: force, obstacle_damping_sign: 1}}
    # two: and one other switch (the preset's reading is the second)
    - {name: mean/per_obstacle/vector_sum/zero_at_r0/force/1, overrides: {obstacle_sum: mean, rotation_gain_force: per_obstacle, rotation_gain_norm: vector_sum, link_kd: zero_at_r0, link_kd_sign: force, obstacle_damping_sign: 1}}
    - {name: own/per_obstacle/vector_sum/zero_at_r0/force/1, overrides: {obstacle_sum: own, rotation_gain_force: per_obstacle, rotation_gain_norm: vector_sum, link_kd: zero_at_r0, link_kd_sign: force, obstacle_damping_sign: 1}}
    - {name: sum/sum_sensed/vector_sum/zero_at_r0/force/1, overrides: {obstacle_sum: sum, rotation_gain_force: sum_sensed, rotation_gain_norm: vector_sum, link_kd: zero_at_r0, link_kd_sign: force, obstacle_damping_sign: 1}}
    - {name: sum/per_obstacle/sum_of_norms/zero_at_r0/force/1, overrides: {obstacle_sum: sum, rotation_gain_force: per_obstacle, rotation_gain_norm: sum_of_norms, link_kd: zero_at_r0, link_kd_sign: force, obstacle_damping_sign: 1}}
    - {name: sum/per_obstacle/vector_sum/zero_at_r0/potential/1, overrides: {obstacle_sum: sum, rotation_gain_force: per_obstacle, rotation_gain_norm: vector_sum, link_kd: zero_at_r0, link_kd_sign: potential, obstacle_damping_sign: 1}}
    # three: ranks 2 and 6 of the full calibration's coarse grid
    - {name: mean/per_obstacle/vector_sum/zero_at_r0/potential/1, overrides: {obstacle_sum: mean, rotation_gain_force: per_obstacle, rotation_gain_norm: vector_sum, link_kd: zero_at_r0, link_kd_sign: potential, obstacle_damping_sign: 1}}
    - {name: sum/sum_sensed/vector_sum/zero_at_r0/potential/1, overrides: {obstacle_sum: sum, rotation_gain_force: sum_sensed, rotation_gain_norm: vector_sum, link_kd: zero_at_r0, link_kd_sign: potential, obstacle_damping_sign: 1}}
sim:
  n_steps: 12000
  v_max: .inf
  u_max: .inf
execution:
  chunk_size: 864      # one chunk per reading (108 points x 8 runs)
