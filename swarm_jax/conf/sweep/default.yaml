# @package _global_
# What a bare `swarm-sweep` runs: escape rate and formation error over a 12 x 12 grid of the
# rotational constants (c1, c2) of eq. (20), on the paper's U-trap and 63 random U-traps, under
# the calibrated actuator limits (limits=paper) and without them (limits=none), side by side.
# Infeasible points (c1 >= c2) are counted and left out. About 50 s on a 2-core CPU, 27-29 s
# of it running the one compiled program, 8-10 s compiling it (docs/benchmarks.md).
sweep:
  name: default
  description: escape rate over (c1, c2), paper U-trap + 63 random U-traps, limited and unlimited
  space:
    sampler: grid
    axes:
      - {name: gains.c1, low: -0.9, high: 2.4, num: 12}
      - {name: gains.c2, low: 0.1, high: 3.4, num: 12}
  scenarios:
    - {name: paper_u_trap, family: paper_u_trap}
    - {name: u_trap, family: u_trap, count: 63, seed: 0}
  readings:
    - {name: limited, limits: paper}
    - {name: unlimited, limits: none}
