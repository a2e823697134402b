"""The library as researchers build on it, on a tiny scene: ``simulate`` under jit, vmap and
grad; a control law of their own through ``simulate``, the step and a sweep; the paper's law
as the default, the same bits as an explicit one."""

import dataclasses
import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import swarm_jax as sj
from swarm_jax.controller import Controller, control_input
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


def _close(a, b):
    """The same numbers to float32 rounding: the same booleans and counts, floats within a few
    units in the last place of the positions' scale."""
    la, lb = jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)
    assert len(la) == len(lb)
    for x, y in zip(la, lb, strict=True):
        x, y = np.asarray(x), np.asarray(y)
        if x.dtype.kind == "f":
            np.testing.assert_allclose(x, y, rtol=1e-5, atol=1e-4)
        else:
            assert np.array_equal(x, y)


def test_jit_of_simulate_gives_simulates_bits(scn, ref):
    # the project's jit carries the same compiler options as simulate's own program
    _identical(sj_jit(functools.partial(sj.simulate, sim=SIM))(sj.Params(), scn), ref)
    # a plain jax.jit compiles with XLA's defaults: on a CPU with 512-bit vectors (the project
    # prefers them, XLA 256) other vector code rounds some last bits otherwise (measured on an
    # AMD EPYC with AVX-512; the same bits on one without it): the same numbers, to rounding
    _close(jax.jit(functools.partial(sj.simulate, sim=SIM))(sj.Params(), scn), ref)


def test_vmap_of_simulate_equals_the_batched_call(scn):
    c1 = jnp.array([0.5, 0.7, 0.9])

    def one(c):
        return sj.simulate(replace_flat(sj.Params(), **{"gains.c1": c}), scn, sim=SIM)

    batched = sj.simulate(replace_flat(sj.Params(), **{"gains.c1": c1}), scn, sim=SIM)
    # under the project's jit (its compiler options): the batched call's bits
    mapped = sj_jit(jax.vmap(one))(c1)
    _identical(mapped, batched)
    assert mapped[0].final_distance.shape == (3,)
    # a bare vmap compiles simulate's program as a nested jax.jit, with XLA's defaults
    _close(jax.vmap(one)(c1), batched)


def test_grad_of_simulate_matches_finite_differences(scn):
    def final_distance(c1):
        p = replace_flat(sj.Params(), **{"gains.c1": c1})
        return sj.simulate(p, scn, sim=SIM)[0].final_distance

    g = float(jax.grad(final_distance)(0.7))
    h = 1e-2
    fd = float(final_distance(0.7 + h) - final_distance(0.7 - h)) / (2 * h)
    assert np.isfinite(g) and g != 0.0
    np.testing.assert_allclose(g, fd, rtol=0.05)


# --------------------------------------------------------------------------------------------
# Controllers


def scaled_paper_law(k, w, params, own, model):
    """The paper's law written as a user would, times its own param ``own["gain"]``."""
    return own["gain"] * control_input(k, w, params.gains, model)


def plain_law(k, w, params, own, model):
    """The paper's law without the rotational field: plain potential fields."""
    return control_input(k, w, params.gains, dataclasses.replace(model, rotation=False))


SCALED = Controller("scaled_paper", scaled_paper_law)
PLAIN = Controller("plain_potential_fields", plain_law)


def test_paper_law_is_the_default_and_a_users_copy_gives_its_bits(scn, ref):
    _identical(sj.simulate(sj.Params(), scn, sim=SIM, controller=sj.PAPER_CONTROLLER), ref)
    # a gain of 1.0 is an exact product: the user's copy of the law, with its own params,
    # must give the default's bits
    _identical(sj.simulate(sj.Params(), scn, sim=SIM, controller=SCALED, own={"gain": 1.0}),
               ref)
    # its own params reach the law (a small gain: under the clamp |u| <= u_max)
    slow = sj.simulate(sj.Params(), scn, sim=SIM, controller=SCALED, own={"gain": 1e-3})
    assert not np.array_equal(np.asarray(slow[1].px), np.asarray(ref[1].px))


def test_a_custom_law_runs_under_the_same_limits_and_metrics(scn):
    no_rot = dataclasses.replace(sj.DEFAULT_MODEL, rotation=False)
    want = sj.simulate(sj.Params(), scn, no_rot, SIM)
    _identical(sj.simulate(sj.Params(), scn, sim=SIM, controller=PLAIN), want)
    # the limits apply to any law: under a huge gain every robot accelerates at u_max from
    # rest (speed u_max t at the first sample, t = 0.5 s)
    fast = sj.simulate(sj.Params(), scn, sim=SIM, controller=SCALED, own={"gain": 1e3})
    speed = np.hypot(np.asarray(fast[1].vx), np.asarray(fast[1].vy))
    u_max = sj.Params().sim.u_max
    np.testing.assert_allclose(speed[0], u_max * 0.5, rtol=1e-3)
    assert speed.max() <= u_max * 5.0 * (1 + 1e-5)
    with pytest.raises(ValueError, match="controller must be a swarm_jax.controller.Controller"):
        sj.simulate(sj.Params(), scn, sim=SIM, controller=plain_law)


def test_make_swarm_pair_runs_a_custom_law(scn):
    init, step = sj.make_swarm(controller=SCALED)
    state, ref_state = init(sj.Params(), scn), sj.init(scn)
    step, ref_step = jax.jit(step), jax.jit(sj.step)  # both compiled: the same fusions
    for _ in range(3):
        state = step(state, sj.Params(), scn, {"gain": 1.0})
        ref_state = ref_step(ref_state, sj.Params(), scn)
    assert int(state.i) == 3
    np.testing.assert_array_equal(np.asarray(state.p), np.asarray(ref_state.p))
    np.testing.assert_array_equal(np.asarray(state.v), np.asarray(ref_state.v))
