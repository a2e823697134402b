# swarm-calibrate: the calibration study (sweep/calibration.yaml), ranked against what the paper
# reports, refined, the winner's robustness and its Figs. 6-8 (docs/calibration.md).
defaults:
  - calibrate_schema
  - model: paper_literal   # the base; the study sets every switch
  - gains: paper
  - limits: none           # the study sweeps the limits
  - _self_
  - sweep: calibration
  - override hydra/help: swarm_jax
  - override hydra/job_logging: swarm_jax   # no third-party INFO on the terminal

sim:
  dt: 0.05
  n_steps: 12000       # 600 s: a limited swarm is slower than an unlimited one
  integrator: semi_implicit_euler
  metric_every: 10
  record_every: 0
  dtype: float32

execution:
  chunk_size: 768      # one chunk per reading (96 points x 8 runs)
  cpu_devices: ${swarm_jax.cores:}
  progress: true
  compilation_cache: ${oc.env:SWARM_JAX_COMPILATION_CACHE,'~/.cache/swarm_jax/xla'}

shard:
  index: 0
  count: 1

calibration:
  top: 15
  robustness: true
  copies: 64
  jitter: 2.0
  seed: 0
  tolerance: 0.05      # scores closer than this are ties: the least departure from the text wins
  refine_rounds: 1     # then a finer grid round the best point, for the best readings; more
                       # rounds (e.g. 3) go on while the best lies on the edge of the grid
  refine_readings: 3
  left: turn           # the reading of Fig. 8's "towards the left" that scores: turn (the
                       # heading turns counter-clockwise) | figure (moving to the figure's -x);
                       # both are computed and reported (docs/calibration.md)

hydra:
  run:
    dir: outputs/calibration/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
  output_subdir: null  # as swarm-sweep: .hydra/ is written once the directory is accepted
  help:
    app_name: swarm-calibrate
    header: |-
      swarm-calibrate: which reading of the paper and which actuator limits reproduce its
      figures? Runs every reading switch x v_max x u_max x r_alpha x k_ov on both paper cases
      (printed and perturbed starts), ranks them against the paper, refines round the best,
      reruns the winner (other steps, RK4, float64, new starts) and draws its Figs. 6-8.
      Resumable: the same command into the same hydra.run.dir computes only what is missing.

        swarm-calibrate                                  # about 7 min on a 2-core CPU
        swarm-calibrate sweep=calibration_formation calibration.refine_rounds=0   # minutes
