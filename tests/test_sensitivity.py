"""Sensitivities by forward-mode autodiff: finite, NaN for piecewise-constant metrics, and equal
to a central finite difference on a short smooth case (float64)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_jax import scenarios as S
from swarm_jax.params import DEFAULT_MODEL, Params, SimOptions, as_arrays, replace_flat
from swarm_jax.search.surrogates import make_evaluate
from swarm_jax.sensitivity import GAIN_NAMES, sensitivities


def _batch(scn, dtype):
    return jax.tree_util.tree_map(
        lambda a: a[None].astype(dtype) if jnp.issubdtype(a.dtype, jnp.floating) else a[None], scn)


def test_every_gain_finite_and_nonsmooth_metrics_nan():
    scn = S.make_batch(S.ScenarioSpec(), seed=0, count=3)
    df = sensitivities(Params(), scn, sim=SimOptions(n_steps=200, metric_every=10),
                       metrics=("final_distance", "formation_error", "soft_target_distance",
                                "soft_collision", "reached", "collisions"))
    assert list(df.columns[3:]) == list(GAIN_NAMES)
    grads = df.loc[df["differentiable"], list(GAIN_NAMES)].to_numpy()
    assert np.isfinite(grads).all()
    assert np.abs(df.loc["final_distance", "gains.k_tp"]) > 0  # the attraction gain matters
    nonsmooth = df.loc[["reached", "collisions"], list(GAIN_NAMES)].to_numpy()
    assert np.isnan(nonsmooth).all()  # never reported as a zero gradient
    assert (df["n_finite"] <= 3).all() and df.loc["final_distance", "n_finite"] == 3


def test_matches_central_finite_difference():
    wrt = ("gains.k_tp", "gains.k_tv", "gains.k_2j", "gains.k_jv", "gains.r0")
    mets = ("final_distance", "formation_error", "soft_target_distance")
    sim = SimOptions(n_steps=300, metric_every=10)
    with jax.enable_x64(True):
        # no obstacle in range: the rotational switch of eq. (20) cannot make the path jump
        scn = _batch(S.from_points([(150, 180), (160, 200), (140, 170), (150, 215)],
                                   [(900, 900)], (280, 180)), jnp.float64)
        df = sensitivities(Params(), scn, sim=sim, metrics=mets, wrt=wrt)
        ev = jax.jit(make_evaluate(DEFAULT_MODEL, sim))
        base = Params()
        for w in wrt:
            x0 = getattr(base.gains, w.split(".")[1])
            h = 1e-5 * max(abs(x0), 1.0)
            up, dn = (ev(as_arrays(replace_flat(base, **{w: x0 + s * h}), jnp.float64), scn)
                      for s in (1, -1))
            for m in mets:
                fd = (float(up[m][0]) - float(dn[m][0])) / (2 * h)
                assert df.loc[m, w] == pytest.approx(fd, rel=1e-4, abs=1e-6), (m, w)


def test_unknown_metric_refused():
    scn = S.make_batch(S.ScenarioSpec(), seed=0, count=1)
    with pytest.raises(ValueError, match="unknown metrics"):
        sensitivities(Params(), scn, metrics=("escape_rate_typo",))
