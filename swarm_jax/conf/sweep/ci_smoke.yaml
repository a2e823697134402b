# @package _global_
# CI smoke study: a 3 x 3 grid of (c1, c2) on the paper's U-trap and three random U-traps,
# 400 s of simulated time: the calibrated swarm escapes these traps in 245-320 s, so the map
# shows escapes (every feasible point but c2 = 0.5). About 30 s on a 2-core CPU, most of it
# compiling the one program (a rerun reads it from the compilation cache).
sweep:
  name: ci_smoke
  description: c1 x c2 smoke grid (CI)
  space:
    sampler: grid
    axes:
      - {name: gains.c1, low: 0.0, high: 1.4, num: 3}
      - {name: gains.c2, low: 0.5, high: 2.5, num: 3}
  scenarios:
    - {name: paper_u_trap, family: paper_u_trap}
    - {name: u_trap, family: u_trap, count: 3, seed: 0}
sim:
  n_steps: 8000
execution:
  chunk_size: 16
