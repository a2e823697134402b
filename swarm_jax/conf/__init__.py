"""The packaged Hydra configs of the ``swarm-*`` apps (this directory ships in the wheel).

App configs: ``sim.yaml`` (``swarm-sim``), ``swarm_sweep.yaml`` (``swarm-sweep``),
``swarm_search.yaml`` (``swarm-search``), ``search_trial.yaml`` (``swarm-sim`` trial mode for
Hydra's Optuna sweeper). Groups: ``model/`` (readings of the paper), ``gains/``, ``scenario/``,
``sweep/`` (the named studies of ``swarm-sweep sweep=NAME``), ``search/`` (strategies) and
``search_study/``. The apps find them as ``pkg://swarm_jax.conf``; from Python,
:func:`swarm_jax.config.compose` composes an app's config as its command line would (for
``hydra.initialize_config_dir`` use :data:`swarm_jax.config.CONFIG_DIR`, or
``hydra.initialize_config_module("swarm_jax.conf")``).
"""
