# swarm-search: tune gains on training scenarios, report on held-out ones (docs/search.md).
#   swarm-search                                  # Sobol, the u_trap_c1c2 study
#   swarm-search search=es budget=256 search_study=link_gains
defaults:
  - search_schema
  - model: paper_calibrated
  - gains: paper          # the base point: every gain not searched keeps this value
  - limits: paper          # actuator limits: paper (calibrated) | none
  - search: sobol         # grid | random | sobol | es | evosax | optax | es_grad
  - search_study: u_trap_c1c2
  - override hydra/help: swarm_jax
  - override hydra/job_logging: swarm_jax   # no third-party INFO on the terminal
  - _self_

budget: 128               # evaluations: one point run over every training scenario
memory_limit_gb: null     # null: a quarter of the physical memory
front_top: 5              # Pareto points (best objective first) also run on the held-out set
plots: true
progress: true            # a bar of the evaluations done

hydra:
  run:
    dir: outputs/search/${study}/${search.name}/${now:%Y-%m-%d_%H-%M-%S}
  job:
    chdir: false
  help:
    app_name: swarm-search
    header: |-
      swarm-search: tune gains (search_study=NAME: the searched axes, training and held-out
      scenarios) with a strategy (search=NAME), then report the best points on the held-out
      scenarios. Writes evaluations.parquet, pareto.csv/png, convergence.csv/png, heldout.csv,
      summary.json and gains/best.yaml (a gains config) into the run directory.

        swarm-search search=es budget=256
        swarm-search search_study=link_gains search=grid search.grid_num=4
        swarm-sim 'hydra.searchpath=[file:///abs/run_dir]' gains=best    # use the best gains
