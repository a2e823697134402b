"""Sensitivities by forward-mode autodiff: finite, NaN for piecewise-constant metrics, and equal
to a central finite difference on a short smooth case (float64)."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_jax import scenarios as S
from swarm_jax.params import Params, SimOptions, replace_flat
from swarm_jax.search.surrogates import DIFFERENTIABLE
from swarm_jax.sensitivity import GAIN_NAMES, sensitivities


def _batch(scn, dtype):
    return jax.tree_util.tree_map(
        lambda a: a[None].astype(dtype) if jnp.issubdtype(a.dtype, jnp.floating) else a[None], scn)


# One forward-mode program for the two tests below, compiled once (about 20 s): the same
# metrics, horizon and batch shape (7 scenarios, 4 robots, 10 obstacle slots), so the second
# test reuses the first one's. 10 obstacle slots rather than a U-trap's 16 make it compile in
# about half the time (compile time grows steeply with obstacles).
SHARED_SIM = SimOptions(n_steps=200, metric_every=10)
SHARED_METRICS = DIFFERENTIABLE + ("reached", "collisions", "links_time")
N_SHARED = 7


def test_every_gain_finite_and_nonsmooth_metrics_nan():
    # random U-traps in 10 obstacle slots (a longer wall loses its last obstacles): finite
    # derivatives do not need the whole trap
    scn = S.make_batch(S.ScenarioSpec(n_obstacles=10), seed=0, count=N_SHARED)
    df = sensitivities(Params(), scn, sim=SHARED_SIM, metrics=SHARED_METRICS)
    assert list(df.columns[3:]) == list(GAIN_NAMES)
    smooth = ["final_distance", "formation_error", "soft_target_distance", "soft_collision"]
    assert df.loc[smooth, "differentiable"].all()
    grads = df.loc[smooth, list(GAIN_NAMES)].to_numpy()
    assert np.isfinite(grads).all()
    assert np.abs(df.loc["final_distance", "gains.k_tp"]) > 0  # the attraction gain matters
    nonsmooth = df.loc[["reached", "collisions"], list(GAIN_NAMES)].to_numpy()
    assert np.isnan(nonsmooth).all()  # never reported as a zero gradient
    assert (df["n_finite"] <= N_SHARED).all() and df.loc["final_distance", "n_finite"] == N_SHARED


def test_matches_central_finite_difference():
    wrt = ("gains.k_tp", "gains.k_tv", "gains.k_2j", "gains.k_jv", "gains.r0")
    mets = ("final_distance", "formation_error", "soft_target_distance")
    sim = SimOptions(n_steps=300, metric_every=10)
    with jax.enable_x64(True):
        # no obstacle in range: the rotational switch of eq. (20) cannot make the path jump
        scn = _batch(S.from_points([(150, 180), (160, 200), (140, 170), (150, 215)],
                                   [(900, 900)], (280, 180)), jnp.float64)
        df = sensitivities(Params(), scn, sim=sim, metrics=mets, wrt=wrt)
        base = Params()
        for w in wrt:
            x0 = getattr(base.gains, w.split(".")[1])
            h = 1e-5 * max(abs(x0), 1.0)
            # the metrics at x0 +- h: the "value" column, the plain rollout forward mode
            # carries along, from the program already compiled above (not one of its own)
            up, dn = (sensitivities(replace_flat(base, **{w: x0 + s * h}), scn, sim=sim,
                                    metrics=mets, wrt=wrt)["value"] for s in (1, -1))
            for m in mets:
                fd = (float(up[m]) - float(dn[m])) / (2 * h)
                assert df.loc[m, w] == pytest.approx(fd, rel=1e-4, abs=1e-6), (m, w)


def test_unknown_metric_refused():
    # a scene from points: refused before any compute, so no need to compile the generator
    scn = S.from_points([(150, 180), (160, 200)], [(900, 900)], (280, 180))
    with pytest.raises(ValueError, match="unknown metrics"):
        sensitivities(Params(), scn, metrics=("escape_rate_typo",))


def _degenerate_starts():
    """Starts at every singularity of the force laws and metrics: a robot on an obstacle, two
    robots on each other, a robot on the target, a robot 1e-7 from an obstacle, and robots at
    exactly r_beta from an obstacle, r_tau from the target and r0 from each other."""
    g = Params().gains
    obst = [(100.0, 100.0), (160.0, 100.0)]
    target = (300.0, 100.0)
    return [
        S.from_points([(100, 100), (60, 60), (60, 80), (40, 60)], obst, target),
        S.from_points([(50, 50), (50, 50), (70, 50), (50, 70)], obst, target),
        S.from_points([(300, 100), (280, 100), (280, 120), (300, 120)], obst, target),
        S.from_points([(100 + 1e-7, 100), (60, 60), (60, 80), (40, 60)], obst, target),
        S.from_points([(100 - g.r_beta, 100), (300 - g.r_tau, 100), (20, 20),
                       (20 + g.r0, 20)], obst, target),
    ]


def test_differentiable_metrics_have_finite_derivatives_at_every_singularity():
    """Every metric listed as differentiable has finite derivatives (forward mode, every
    gain) at the paper cases and at degenerate starts; the others are NaN by definition.
    (A swarm at rest for its first step, a zero displacement, once made the path length's
    derivative NaN: the square root of zero.)"""
    scns = S.stack([sj_paper() for sj_paper in (S.paper_u_trap, S.paper_wall)]
                   + _degenerate_starts())
    assert S.batch_size(scns) == N_SHARED and scns.n_obstacles == 10  # the shared program
    df = sensitivities(Params(), scns, sim=SHARED_SIM, metrics=SHARED_METRICS)
    grads = df.loc[list(DIFFERENTIABLE), list(GAIN_NAMES)].to_numpy()
    assert np.isfinite(grads).all(), df.loc[list(DIFFERENTIABLE)][~np.isfinite(grads).all(1)]
    assert df.loc[list(DIFFERENTIABLE), "differentiable"].all()
    assert np.isnan(df.loc[["reached", "collisions", "links_time"], list(GAIN_NAMES)]
                    .to_numpy()).all()
    # the derivatives say something: the attraction gain moves the path length
    assert df.loc["path_length", "gains.k_tp"] != 0
