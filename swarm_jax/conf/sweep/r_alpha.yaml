# @package _global_
# How the calibrated outcome depends on the neighbour radius r_alpha (eq. 2), the least
# constrained parameter of the preset (not in Table I): the calibrated reading and limits,
# r_alpha from just above r0 = 20 to 2 r0, on both paper cases from their printed starts and
# from 3 moved copies each (as in the calibration), 600 s simulated. The table of
# docs/calibration.md:
#
#   swarm-sweep sweep=r_alpha hydra.run.dir=outputs/r_alpha
#   python docs/stats.py outputs/r_alpha --r-alpha
#
# 15 values x 8 runs = 120 variants, about a minute on a 2-core CPU.
sweep:
  name: r_alpha
  description: the calibrated preset over the neighbour radius r_alpha (600 s)
  space:
    sampler: grid
    axes:
      - {name: gains.r_alpha, values: [20.2371, 20.5, 21.0, 22.0, 23.0, 24.0, 25.0, 26.0, 27.0,
                                       28.0, 29.0, 30.0, 32.0, 35.0, 40.0]}
  scenarios:
    - {name: paper_u_trap, family: paper_u_trap}
    - {name: paper_u_trap_moved, family: paper_u_trap, count: 3, seed: 1, start_jitter: 2.0}
    - {name: paper_wall, family: paper_wall}
    - {name: paper_wall_moved, family: paper_wall, count: 3, seed: 2, start_jitter: 2.0}
sim:
  n_steps: 12000
execution:
  chunk_size: 128
