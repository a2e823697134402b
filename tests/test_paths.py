"""The pair path (``swarm_jax.paths``): one interface, a dense and a neighbour-list
implementation, chosen by ``sim.neighbours``. (Their numbers against each other:
``tests/test_neighbours.py``.)"""

import jax.numpy as jnp
import numpy as np
import pytest

from swarm_jax import neighbours as N
from swarm_jax import paths
from swarm_jax import scenarios as S
from swarm_jax.controller import Kinematics
from swarm_jax.params import DEFAULT_MODEL, Params, SimOptions, as_arrays
from swarm_jax.swarm import minor, world

METHODS = ("init", "init_metrics", "refresh", "advance", "sample", "slow", "overflow")


@pytest.fixture(scope="module")
def setup():
    scn = S.paper_u_trap()
    p = as_arrays(Params())
    k = Kinematics(minor(scn.robot_x + 1j * scn.robot_y), jnp.zeros(4, jnp.complex64))
    return scn, p, k, world(scn)


def test_each_sim_neighbours_names_its_path_and_both_have_one_interface(setup):
    scn, p, _, w0 = setup
    assert paths.PATHS == {"dense": paths.Dense, "auto": paths.Dense, "cells": paths.Lists}
    for cls in (paths.Dense, paths.Lists):
        assert all(callable(getattr(cls, m)) for m in METHODS)
    sim = N.resolve(SimOptions(neighbours="cells"), scn, p)
    assert isinstance(paths.pair_path(DEFAULT_MODEL, sim, p, w0), paths.Lists)
    assert isinstance(paths.pair_path(DEFAULT_MODEL, SimOptions(), p, w0), paths.Dense)
    with pytest.raises(ValueError, match="needs sim.capacities"):
        paths.pair_path(DEFAULT_MODEL, SimOptions(neighbours="cells"), p, w0)


def test_the_dense_path_carries_nothing_and_the_lists_carry_their_overflow(setup):
    scn, p, k, w0 = setup
    dense = paths.Dense(DEFAULT_MODEL, SimOptions(), p, w0)
    near = dense.init(k)
    assert near is None and dense.refresh(near, k, 0.0) is None and dense.overflow(near) is None
    k1, near = dense.advance(k, jnp.int32(0), 0.0, near)
    assert near is None and np.asarray(k1.p != k.p).all()  # every robot moved
    lists = paths.Lists(DEFAULT_MODEL, N.resolve(SimOptions(neighbours="cells"), scn, p), p, w0)
    near = lists.init(k)
    assert int(lists.overflow(near)) == 0  # sized from this scenario: nothing outgrown
    k2, _ = lists.advance(k, jnp.int32(0), jnp.float32(0.0), lists.refresh(near, k, 0.0))
    # the same step over the lists: the same state within float rounding (other sum order)
    np.testing.assert_allclose(np.asarray(k2.p), np.asarray(k1.p), rtol=1e-6)
    ms_d, ms_l = dense.init_metrics(k, w0), lists.init_metrics(k, w0)
    assert ms_d.ref_d.shape == (4, 4) and ms_l.ref_d.shape[0] == lists.caps.robot_slots
