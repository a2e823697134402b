# @package _global_
# Large scenes: the rotational constants of eq. (20) and the link gain k_2j of eq. (24) over
# 64-robot swarms in two forests and two mazes (the scenes of docs/large_swarms.md's table),
# under two readings of the shared obstacle term of eq. (11): `mean` (the calibrated default)
# and `neighbourhood` (each robot shares the obstacle forces of the robots linked to it). The
# scenes run on the neighbour lists (sim.neighbours=auto picks them at this size), 600 s
# simulated. 14 feasible points (c1 < c2) x 4 scenes x 2 readings = 112 variants, one compiled
# program per reading; the heatmaps show escape and formation error over (c1, c2) per reading,
# over the four scenes and both k_2j; final distance to the target shows progress where none
# arrives. 1 h 16 min on a loaded 2-core CPU, most of it neighbour-list overflow reruns under
# neighbourhood (docs/large_swarms.md).
#   swarm-sweep sweep=large_scenes
sweep:
  name: large_scenes
  description: c1 x c2 x k_2j over 64-robot forests and mazes, mean vs neighbourhood sharing
  space:
    sampler: grid
    axes:
      - {name: gains.c1, low: 0.0, high: 1.4, num: 3}
      - {name: gains.c2, low: 0.5, high: 2.5, num: 3}
      - {name: gains.k_2j, low: 0.6, high: 1.8, num: 2}
  scenarios:
    - {name: forest, family: forest, count: 2, seed: 0, n_robots: 64, n_obstacles: 0, size: [800.0, 500.0], rotation: random}
    - {name: maze, family: maze, count: 2, seed: 0, n_robots: 64, n_obstacles: 0, maze_cells: [3, 3], maze_cell: 200.0}
  readings:
    - {name: mean, overrides: {obstacle_sum: mean}}
    - {name: neighbourhood, overrides: {obstacle_sum: neighbourhood}}
# "reached" asks for every robot within metric.goal_radius of the target: 25 (the 4-robot
# default) cannot hold a 64-robot lattice at r0 = 20 (its corners are 99 from its centre), so
# here it is 120, a disc that holds the whole formation packed at r0.
metric:
  goal_radius: 120.0
sim:
  n_steps: 12000
execution:
  chunk_size: 64
