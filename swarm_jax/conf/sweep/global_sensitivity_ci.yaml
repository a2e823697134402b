# @package _global_
# CI-sized Saltelli design of the global_sensitivity study (the notebook's default path): the
# same axes, n = 8 base samples (48 points) on the paper's U-trap and three random U-traps:
# 192 variants of 600 s, seconds once compiled. Too small for trustworthy indices (their
# confidence intervals say so); the study is `swarm-sweep sweep=global_sensitivity`.
sweep:
  name: global_sensitivity_ci
  description: Saltelli design over c1, c2 - c1, k_1j, k_2j (CI size)
  space:
    sampler: saltelli
    n: 8
    seed: 0
    axes:
      - {name: gains.c1, low: -0.5, high: 2.0}
      - {name: gains.c2, offset_of: gains.c1, low: 0.6, high: 3.0}
      - {name: gains.k_1j, low: 10.0, high: 250.0, log: true}
      - {name: gains.k_2j, low: 0.3, high: 5.0, log: true}
  scenarios:
    - {name: paper_u_trap, family: paper_u_trap}
    - {name: u_trap, family: u_trap, count: 3, seed: 0}
execution:
  chunk_size: 256
