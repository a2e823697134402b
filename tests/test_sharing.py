"""The ``neighbourhood`` reading of the shared obstacle term (eq. 11): robot i gets the mean of
the per-robot obstacle forces over the robots linked to it (eq. 22, within ``r_alpha``), itself
included. Pinned on two hand-built scenes, one evaluation of the law, on the dense path and on
the neighbour path (one compiled program for every check)."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from swarm_jax import neighbours as N
from swarm_jax.controller import Kinematics, World, control_input, obstacle_term, target_term
from swarm_jax.params import DEFAULT_MODEL, Capacities, Params, as_arrays

SKIN = 6.0
OWN = dataclasses.replace(DEFAULT_MODEL, obstacle_sum="own")
MEAN = DEFAULT_MODEL
HOOD = dataclasses.replace(DEFAULT_MODEL, obstacle_sum="neighbourhood")

# Variant 0: a chain. r_alpha = 22 links 0-1 (15 apart), 1-2 (15), 2-3 (21); 1-3 are 25.8
# apart (beyond r_alpha, within r_alpha + skin: in robot 1's slots, yet no neighbour), 0-2 30;
# robot 4 alone; robot 5 padded, 7 from robots 0 and 1.
CHAIN = [(0, 0), (15, 0), (30, 0), (30, 21), (120, 0), (5, 5)]
CHAIN_MASK = [True, True, True, True, True, False]
#: the neighbourhood of each robot of the chain (the padded one has none)
CHAIN_HOODS = [{0, 1}, {0, 1, 2}, {1, 2, 3}, {2, 3}, {4}, set()]
# Variant 1: four robots all linked (sides 15, diagonals 21.2), two padded ones beside them.
SQUARE = [(0, 0), (15, 0), (0, 15), (15, 15), (7, 7), (100, 100)]
SQUARE_MASK = [True, True, True, True, False, False]
OBSTACLES = [
    [(-8, -12), (18, -14), (40, 10), (26, 35), (125, -18), (110, 20)],
    [(-10, -10), (30, 5), (5, 30), (20, -12), (-12, 20), (7, 7)],
]
OBSTACLE_MASK = [[True] * 6, [True] * 5 + [False]]


def _scene():
    """Kinematics, World (B = (2,)) and batched Params of the two variants."""
    f = jnp.float32
    rob = np.asarray([CHAIN, SQUARE], np.float32)  # (B, n, 2)
    obs = np.asarray(OBSTACLES, np.float32)
    rng = np.random.default_rng(0)
    v = rng.normal(size=rob.shape).astype(np.float32)
    t = lambda a: jnp.asarray(np.moveaxis(np.asarray(a), 0, -1))  # noqa: E731  (B, x) -> (x, B)
    k = Kinematics(jax.lax.complex(t(rob[..., 0]), t(rob[..., 1])),
                   jax.lax.complex(t(v[..., 0]), t(v[..., 1])))
    zeros = jnp.zeros((obs.shape[1], 2), f)
    w = World(ox=t(obs[..., 0]), oy=t(obs[..., 1]), ovx=zeros, ovy=zeros,
              omask=t(OBSTACLE_MASK), c_or=jnp.ones((obs.shape[1], 2), f),
              tx=jnp.asarray([300.0, 300.0], f), ty=jnp.asarray([0.0, 50.0], f),
              tvx=jnp.zeros(2, f), tvy=jnp.zeros(2, f), rmask=t([CHAIN_MASK, SQUARE_MASK]))
    p = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (2,)), as_arrays(Params()))
    return k, w, p


@pytest.fixture(scope="module")
def terms():
    """The obstacle term of the own, mean and neighbourhood readings, and the control input of
    the neighbourhood reading, on both paths: numpy arrays ``(n, 2)``."""
    k, w, p = _scene()
    n, m = k.p.shape[0], w.ox.shape[0]
    caps = Capacities(obstacle_candidates=m, obstacle_slots=m, robot_candidates=n,
                      robot_slots=n - 1)

    def run(k, w, p):
        near = N.init(k, w, p, caps, SKIN)
        obstacles, robots = N.obstacle_slots(near, 0.0), N.robot_slots(near, k, w)
        _, field_t = target_term(k, w, p.gains)
        out = {}
        for name, model in (("own", OWN), ("mean", MEAN), ("hood", HOOD)):
            out[name] = obstacle_term(k, w, p.gains, field_t, model)
            out[name + "_cells"] = obstacle_term(k, w, p.gains, field_t, model, obstacles,
                                                 robots)
        out["u"] = control_input(k, w, p.gains, HOOD)
        out["u_cells"] = control_input(k, w, p.gains, HOOD, obstacles, robots)
        return out, near.overflow, near.lists.robot

    out, overflow, slots = jax.jit(run)(k, w, p)
    assert not np.asarray(overflow).any()
    out = {name: np.asarray(a) for name, a in out.items()}
    out["slots"] = np.asarray(slots)
    return out


def test_neighbourhood_is_the_mean_over_the_linked_robots_and_itself(terms):
    """Chain: each robot's term is the mean of the own-reading forces over exactly the robots
    within r_alpha of it and itself, divided by that count (not by the swarm's 5 robots, not by
    the number of listed slots); a lone robot keeps its own force; padded robots neither
    contribute nor get a term."""
    own, hood = terms["own"][:, 0], terms["hood"][:, 0]
    assert np.all(np.abs(own[:5]) > 1e-2), own  # every active robot feels an obstacle
    for i, members in enumerate(CHAIN_HOODS):
        want = own[sorted(members)].astype(np.complex128).mean() if members else 0.0
        np.testing.assert_allclose(hood[i], want, rtol=1e-6, atol=1e-7, err_msg=f"robot {i}")
    # the fixture's cases hold: robot 3 is in robot 1's slots (within r_alpha + skin), but not
    # in its neighbourhood, and robot 4 keeps exactly its own force (a mean over itself)
    assert 3 in set(terms["slots"][:, 1, 0])
    assert abs(hood[1] - own[[0, 1, 2, 3]].mean()) > 1e-3
    assert hood[4] == own[4]
    assert hood[5] == 0


def test_padded_robots_are_not_neighbours(terms):
    """The padded robot 5 lies within r_alpha of robots 0 and 1 of the chain: a term of its
    own would change their means. Its own-reading force is 0 (it is masked everywhere), so the
    count is what would show it: robot 0's term is the mean over 2 robots, not 3."""
    own, hood = terms["own"][:, 0], terms["hood"][:, 0]
    assert own[5] == 0
    np.testing.assert_allclose(hood[0], (own[0] + own[1]) / 2, rtol=1e-6)
    assert abs(hood[0] - (own[0] + own[1]) / 3) > 1e-3


def test_equals_the_shared_mean_when_every_robot_is_linked(terms):
    """Square (all four active robots linked, two padded ones beside them): every robot's
    term is the calibrated ``mean`` reading's. Bit for bit on the dense path (the same sum in
    the same robot order over the same count: ``neighbourhood_mean`` adds the terms of robots
    0..n-1 into a zero as ``robot_sum`` does, a padded robot adding an exact zero); on the
    neighbour path to float tolerance, as for every reading there (robot i's own term first,
    then its slots in the grid's order)."""
    hood, mean = terms["hood"][:, 1], terms["mean"][:, 1]
    active = np.asarray(SQUARE_MASK)
    assert np.array_equal(hood[active], mean[active])
    assert np.all(hood[~active] == 0)
    np.testing.assert_allclose(terms["hood_cells"][active, 1], mean[active], rtol=1e-6,
                               atol=1e-6)
    # and not the own term: the sharing is there
    assert np.abs(terms["own"][active, 1] - mean[active]).max() > 1e-2


def test_neighbour_path_agrees_with_the_dense_path(terms):
    """The obstacle term of every reading and the whole control input of the neighbourhood
    reading: the neighbour slots give the dense sums to float tolerance (their order
    differs)."""
    for name in ("own", "mean", "hood", "u"):
        np.testing.assert_allclose(terms[name + "_cells"], terms[name], rtol=1e-5, atol=1e-6,
                                   err_msg=name)
    assert np.abs(terms["u"]).max() > 1e-2
