"""Search over the gains (issue 4): objectives, strategies, and the surrogates they share.

* :mod:`swarm_jax.search.surrogates`: smooth stand-ins for the piecewise-constant metrics.
* :mod:`swarm_jax.search.objectives`: escape rate, formation error, ..., the scalarised
  objective, the Pareto front.
* :mod:`swarm_jax.search.strategies`: grid refinement, random, Sobol, evolution strategy,
  optax tuning (autodiff and ES gradients), each evaluating a population in one compiled call.
"""
