# @package _global_
# Global sensitivity (Sobol' indices) of the escape rate and the formation error to the
# rotational constants of eq. (20) and the link gains of eq. (24): a Saltelli design
# (SALib.sample.sobol, first and total order) of n = 128 base samples over D = 4 factors,
# n (D + 2) = 768 points, on the default study's scenarios (the paper's U-trap and 63 random
# U-traps) under the default reading and limits: 49,152 variants, about 11 minutes on a loaded
# 2-core CPU. c2 is sampled as c1 + delta (offset_of), so that every point keeps c1 < c2
# (eq. 20); its indices are those of delta = c2 - c1. Analysed by swarm_jax.global_sensitivity
# (notebooks/sensitivity_maps.ipynb, docs/sensitivity.md).
sweep:
  name: global_sensitivity
  description: Saltelli design over c1, c2 - c1, k_1j, k_2j; paper U-trap + 63 random U-traps
  space:
    sampler: saltelli
    n: 128
    seed: 0
    axes:
      - {name: gains.c1, low: -0.5, high: 2.0}
      - {name: gains.c2, offset_of: gains.c1, low: 0.6, high: 3.0}
      - {name: gains.k_1j, low: 10.0, high: 250.0, log: true}
      - {name: gains.k_2j, low: 0.3, high: 5.0, log: true}
  scenarios:
    - {name: paper_u_trap, family: paper_u_trap}
    - {name: u_trap, family: u_trap, count: 63, seed: 0}
