# swarm-sim: one scenario, its metrics and figures.
#   swarm-sim scenario=paper_u_trap gains.c1=0.5 model=paper_literal
defaults:
  - sim_schema
  - model: paper_calibrated
  - gains: paper
  - limits: paper          # actuator limits: paper (calibrated) | none
  - scenario: paper_u_trap
  - override hydra/help: swarm_jax
  - override hydra/job_logging: swarm_jax   # no third-party INFO on the terminal
  - _self_

sim:
  dt: 0.05            # s; Table I gives none (reading 9)
  n_steps: 12000      # 600 s: under the limits the wall case takes about 430 s
  integrator: semi_implicit_euler   # or rk4
  metric_every: 10    # formation / reaching metrics sampled every 10 steps (0.5 s)
  record_every: 20    # trajectory sample every 20 steps (1 s) for the figures
  dtype: float32

animate: false        # true: also write animation.gif
snapshots: 5          # formation snapshots drawn on the trajectory figure
progress: auto        # bar over the simulated time on a terminal: auto (runs of at least a
                      # million robot-steps; a run with a bar compiles its program every time,
                      # the compilation cache keeps none with its callback) | true | false

hydra:
  run:
    dir: outputs/sim/${scenario.name}/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
  help:
    app_name: swarm-sim
    header: |-
      swarm-sim: simulate one scenario of the swarm (attraction to the target, repulsive and
      rotational obstacle fields, link forces), print its metrics and write metrics.json,
      trajectory.png and distances.png (animation.gif with animate=true) and the stored run
      trajectory.nc (swarm-replay RUN_DIR redraws the figures from it) into the run directory.

        swarm-sim scenario=paper_wall model=paper_literal gains.c1=0.5 animate=true
        swarm-sim sim.n_steps=2000 hydra.run.dir=out/run1
        swarm-sim --config-name=search_trial --help    # the trial mode for Hydra's Optuna sweeper

      Bad values are refused before anything compiles: one line on stderr, exit status 2.
