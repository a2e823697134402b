# @package _global_
# Morris screening of the global_sensitivity study's factors (same axes, scenarios, reading):
# n = 32 one-at-a-time trajectories (SALib.sample.morris) on a 4-level grid, n (D + 1) = 160
# points, 10,240 variants (under 2 minutes on a loaded 2-core CPU). Analysed by
# swarm_jax.global_sensitivity.morris_indices (docs/sensitivity.md).
sweep:
  name: global_sensitivity_morris
  description: Morris design over c1, c2 - c1, k_1j, k_2j; paper U-trap + 63 random U-traps
  space:
    sampler: morris
    n: 32
    levels: 4
    seed: 0
    axes:
      - {name: gains.c1, low: -0.5, high: 2.0}
      - {name: gains.c2, offset_of: gains.c1, low: 0.6, high: 3.0}
      - {name: gains.k_1j, low: 10.0, high: 250.0, log: true}
      - {name: gains.k_2j, low: 0.3, high: 5.0, log: true}
  scenarios:
    - {name: paper_u_trap, family: paper_u_trap}
    - {name: u_trap, family: u_trap, count: 63, seed: 0}
