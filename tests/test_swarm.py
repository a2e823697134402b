"""The functional core (``swarm_jax.swarm``): ``init`` and ``step`` as one pair, the layouts
they convert between, and the step against the rollout that scans it. (The neighbour path's
step against the rollout: ``tests/test_neighbours.py``; custom laws:
``tests/test_transforms.py``.)"""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import swarm_jax as sj
from swarm_jax import scenarios as S
from swarm_jax.controller import World
from swarm_jax.params import DEFAULT_MODEL, Params, SimOptions
from swarm_jax.swarm import State, major, minor, world, world_at


@pytest.fixture(scope="module")
def scn():
    return S.paper_u_trap()


def test_init_is_the_scenario_at_rest(scn):
    st = sj.init(scn)
    np.testing.assert_array_equal(np.asarray(st.px), np.asarray(scn.robot_x))
    np.testing.assert_array_equal(np.asarray(st.py), np.asarray(scn.robot_y))
    assert not np.asarray(st.v).any() and int(st.i) == 0 and st.near is None
    batch = S.stack([scn, scn])
    assert sj.init(batch).p.shape == (2, 4)


def test_make_swarm_is_init_and_step_with_one_argument_order(scn):
    init, step = sj.make_swarm(DEFAULT_MODEL, SimOptions(neighbours="dense"))
    a = step(init(Params(), scn), Params(), scn)
    b = sj.step(sj.init(scn), Params(), scn)
    assert isinstance(a, State) and int(a.i) == int(b.i) == 1
    assert np.array_equal(np.asarray(a.p), np.asarray(b.p))
    assert np.array_equal(np.asarray(a.v), np.asarray(b.v))
    assert float(a.time(Params())) == pytest.approx(Params().sim.dt)


def test_a_batch_steps_as_its_swarms_do(scn):
    other = S.from_points([(0, 0), (10, 0), (0, 10), (10, 10)], [(60, 5), (60, 15)], (120, 5))
    batch = S.stack([scn, other])
    step = jax.jit(sj.step)
    st = sj.init(batch)
    one = [sj.init(scn), sj.init(other)]
    for _ in range(5):
        st = step(st, Params(), batch)
        one = [step(s, Params(), x) for s, x in zip(one, (scn, other), strict=True)]
    for b in range(2):
        np.testing.assert_allclose(np.asarray(st.p[b]), np.asarray(one[b].p), rtol=1e-6)


def test_steps_end_where_the_rollout_ends(scn):
    n = 40
    sim = SimOptions(n_steps=n, metric_every=10, record_every=n, neighbours="dense")
    _, traj = sj.simulate(Params(), scn, sim=sim)
    st = jax.lax.fori_loop(0, n, lambda _, s: sj.step(s, Params(), scn), sj.init(scn))
    np.testing.assert_allclose(np.asarray(st.px), np.asarray(traj.px[-1]), rtol=1e-5)
    np.testing.assert_allclose(np.asarray(st.vy), np.asarray(traj.vy[-1]), rtol=1e-4, atol=1e-6)


def test_layouts_and_the_moving_world():
    x = jnp.arange(6.0).reshape(2, 3)  # batch-major (B, n)
    assert minor(x).shape == (3, 2) and np.array_equal(np.asarray(major(minor(x))), np.asarray(x))
    scn = S.from_points([(0, 0), (10, 0)], [(50, 50)], (100, 0), obstacle_velocity=(1.0, -2.0),
                        target_velocity=(0.5, 0.0))
    w = world(scn)
    assert isinstance(w, World) and w.ox.shape == (1,)
    w3 = world_at(w, 3.0)
    assert (float(w3.ox[0]), float(w3.oy[0])) == (53.0, 44.0)
    assert (float(w3.tx), float(w3.ty)) == (101.5, 0.0)
