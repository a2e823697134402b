"""Local sensitivity by autodiff: d(metric)/d(gain) at a point, averaged over scenarios.

    from swarm_jax.sensitivity import sensitivities
    df = sensitivities(Params(), scenarios.make_batch(ScenarioSpec(), seed=0, count=16),
                       sim=SimOptions(n_steps=2000))
    df.loc["formation_error", "gains.k_2j"]     # d mean formation error / d k_2j

Derivatives are forward mode (``jax.jacfwd``) through the ``lax.scan`` of the rollout: the cost is
about ``1 + len(wrt)`` rollouts and memory does not grow with the number of steps.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cache

import jax
import jax.numpy as jnp
import numpy as np
import pandas as pd

from swarm_jax import names as N
from swarm_jax.params import (
    DEFAULT_MODEL,
    Gains,
    ModelOptions,
    Params,
    SimOptions,
    as_arrays,
    flat_params,
    replace_flat,
    validate_params,
)
from swarm_jax.rollout import jit
from swarm_jax.scenarios import Scenario
from swarm_jax.search.surrogates import (
    ALL_OUTPUTS,
    DEFAULT_SMOOTH,
    DIFFERENTIABLE,
    finite_mean,
    make_evaluate,
)

#: Every controller gain, as dotted names (the default ``wrt``).
GAIN_NAMES: tuple[str, ...] = tuple(N.join("gains", f) for f in Gains.__dataclass_fields__)

DEFAULT_METRICS: tuple[str, ...] = (
    "final_distance", "formation_error", "shape_distortion", "min_pair_distance",
    "min_obstacle_clearance", "path_length", "soft_target_distance", "soft_collision",
    "reached", "collisions", "time_to_target",
)


def _jacobian(params: Params, scn: Scenario, x: jax.Array, model: ModelOptions,
              sim: SimOptions, names: tuple[str, ...], wrt: tuple[str, ...], smooth: float):
    evaluate = make_evaluate(model, sim, smooth)

    def means(x):
        out = evaluate(replace_flat(params, **dict(zip(wrt, x, strict=True))), scn)
        ok = ~out["nonfinite"]
        pairs = [finite_mean(out[k], ok) for k in names]
        value = jnp.stack([m for m, _ in pairs])
        return value, (value, jnp.stack([n for _, n in pairs]))

    jac, (value, count) = jax.jacfwd(means, has_aux=True)(x)
    return value, count, jac


@cache
def _jacobian_fn():
    return jit(_jacobian, static_argnames=("model", "sim", "names", "wrt", "smooth"))


def sensitivities(params: Params, scenarios: Scenario, model: ModelOptions = DEFAULT_MODEL,
                  sim: SimOptions | None = None,
                  metrics: Sequence[str] = DEFAULT_METRICS,
                  smooth: float = DEFAULT_SMOOTH,
                  wrt: Sequence[str] = GAIN_NAMES) -> pd.DataFrame:
    """Derivatives of the scenario-averaged metrics with respect to the gains at ``params``.

    Args:
        params: the point (scalar leaves), validated first.
        scenarios: a batch, leaves ``(S, n)`` (a single scenario is taken as a batch of one).
        model, sim: static options (``sim`` default: ``SimOptions()``, 12 000 steps of 0.05 s).
        metrics: names from :data:`swarm_jax.metrics.METRIC_NAMES` or the surrogates
            ``soft_target_distance``, ``soft_collision`` (:mod:`swarm_jax.search.surrogates`).
        smooth: softening length of the surrogates (distance units).
        wrt: dotted parameter names to differentiate by (default every gain).

    Returns:
        DataFrame, one row per metric (index ``metric``), columns ``value`` (the mean over the
        scenarios where the metric is finite and the rollout did not diverge), ``n_finite``
        (how many scenarios that mean covers), ``differentiable`` (bool) and one column per name
        in ``wrt`` holding ``d value / d name``. Piecewise-constant metrics (``reached``,
        ``collisions``, ``time_to_target``, ...: zero derivative almost everywhere) get NaN
        derivatives, never 0; use their surrogates instead.
    """
    sim = SimOptions() if sim is None else sim
    metrics = tuple(metrics)
    unknown = [m for m in metrics if m not in ALL_OUTPUTS]
    if unknown:
        raise ValueError(f"unknown metrics {unknown}; known: {list(ALL_OUTPUTS)}")
    wrt = tuple(wrt)
    validate_params(params)
    if scenarios.robot_x.ndim == 1:
        scenarios = jax.tree_util.tree_map(lambda a: a[None], scenarios)
    dtype = scenarios.robot_x.dtype
    p = as_arrays(params, dtype)
    flat = flat_params(p)  # every parameter by its dotted name, as arrays of the dtype
    try:
        x = jnp.stack([flat[k] for k in wrt])
    except KeyError as e:
        raise ValueError(f"unknown parameter {e.args[0]!r} in wrt; known: {list(flat)}") from None
    value, count, jac = _jacobian_fn()(p, scenarios, x, model, sim, metrics, wrt, float(smooth))
    jac = np.array(jac, dtype=float)
    diff = np.array([m in DIFFERENTIABLE for m in metrics])
    jac[~diff] = np.nan
    df = pd.DataFrame(jac, index=pd.Index(metrics, name="metric"), columns=list(wrt))
    df.insert(0, "differentiable", diff)
    df.insert(0, "n_finite", np.asarray(count, dtype=int))
    df.insert(0, "value", np.asarray(value, dtype=float))
    return df
