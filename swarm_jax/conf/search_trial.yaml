# swarm-sim in trial mode: score the gains on a search study's training scenarios and return
# the scalarised objective to Hydra's sweeper (docs/search.md). With the Optuna sweeper (TPE;
# pip install "swarm_jax[search]"), the search space given as overrides of the swept keys:
#   swarm-sim --config-name=search_trial --multirun hydra/sweeper=optuna hydra.sweeper.n_trials=128 \
#       hydra.sweeper.direction=minimize hydra.sweeper.sampler.seed=0 \
#       'gains.c1=interval(-0.95,3.8)' 'gains.c2=interval(0.05,4.8)'
defaults:
  - search_trial_schema
  - model: paper_calibrated
  - gains: paper
  - limits: paper          # actuator limits: paper (calibrated) | none
  - search_study: u_trap_c1c2
  - override hydra/help: swarm_jax
  - override hydra/job_logging: swarm_jax   # no third-party INFO on the terminal
  - _self_

infeasible_value: 10.0    # returned for points breaking c1 < c2 (the objective is <= 2.1)

hydra:
  run:
    dir: outputs/search_trial/${study}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: multirun/search_trial/${study}/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra.job.num}
  job:
    chdir: false
  help:
    app_name: swarm-sim --config-name=search_trial
    header: |-
      swarm-sim in trial mode: score the gains on the training scenarios of a search study
      (search_study=NAME) and return the scalarised objective to a Hydra sweeper; a point that
      breaks the parameter rules (c1 < c2, ...) scores infeasible_value without simulating.
      Each trial writes trial.json into its job directory. With the Optuna sweeper (TPE;
      pip install "swarm_jax[search]"):

        swarm-sim --config-name=search_trial --multirun hydra/sweeper=optuna hydra.sweeper.n_trials=128 \
            hydra.sweeper.direction=minimize hydra.sweeper.sampler.seed=0 \
            'gains.c1=interval(-0.95,3.8)' 'gains.c2=interval(0.05,4.8)'
