"""``simulate`` under JAX's transformations: jit, vmap and grad, on a tiny scene."""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import swarm_jax as sj
from swarm_jax.params import replace_flat
from swarm_jax.rollout import jit as sj_jit

SIM = sj.SimOptions(n_steps=100, metric_every=10, record_every=10)


@pytest.fixture(scope="module")
def scn():
    return sj.from_points([(0, 0), (5, 0), (0, 5)], [(20, 2), (20, 8)], (60, 10))


@pytest.fixture(scope="module")
def ref(scn):
    return sj.simulate(sj.Params(), scn, sim=SIM)


def _identical(a, b):
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    assert len(la) == len(lb)
    for x, y in zip(la, lb, strict=True):
        x, y = np.asarray(x), np.asarray(y)
        assert np.array_equal(x, y, equal_nan=x.dtype.kind == "f")


def test_jit_of_simulate_gives_simulates_bits(scn, ref):
    # the project's jit carries the same compiler options as simulate's own program
    _identical(sj_jit(functools.partial(sj.simulate, sim=SIM))(sj.Params(), scn), ref)
    # a plain jax.jit compiles without them (other vector widths could round otherwise; on
    # this one-swarm program they did not: same bits, checked as such)
    _identical(jax.jit(functools.partial(sj.simulate, sim=SIM))(sj.Params(), scn), ref)


def test_vmap_of_simulate_equals_the_batched_call(scn):
    c1 = jnp.array([0.5, 0.7, 0.9])
    mapped = jax.vmap(
        lambda c: sj.simulate(replace_flat(sj.Params(), **{"gains.c1": c}), scn, sim=SIM))(c1)
    batched = sj.simulate(replace_flat(sj.Params(), **{"gains.c1": c1}), scn, sim=SIM)
    _identical(mapped, batched)
    assert mapped[0].final_distance.shape == (3,)


def test_grad_of_simulate_matches_finite_differences(scn):
    def final_distance(c1):
        p = replace_flat(sj.Params(), **{"gains.c1": c1})
        return sj.simulate(p, scn, sim=SIM)[0].final_distance

    g = float(jax.grad(final_distance)(0.7))
    h = 1e-2
    fd = float(final_distance(0.7 + h) - final_distance(0.7 - h)) / (2 * h)
    assert np.isfinite(g) and g != 0.0
    np.testing.assert_allclose(g, fd, rtol=0.05)
