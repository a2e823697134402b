"""RK4 on the neighbour lists: its stages as a loop (so that a stage's gathers read a buffer)
give the unrolled stages' numbers bit for bit, flag a stage beyond the skin as they did, and
match the dense RK4 within the neighbour path's float tolerance."""

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

import swarm_jax as sj
from benchmarks.rk4_lists import unrolled_lists
from swarm_jax import neighbours as N
from swarm_jax import paths
from swarm_jax import scenarios as S
from swarm_jax.controller import Kinematics
from swarm_jax.dynamics import SATURATIONS, rk4, rk4_looped
from swarm_jax.params import DEFAULT_MODEL, Params, SimOptions, SimParams, as_arrays
from swarm_jax.swarm import minor, world

#: The neighbour path as it was before its RK4 stages became a loop: the four stages traced one
#: after the other (``dynamics.rk4``), each stage state flagged afterwards (the formulation
#: ``benchmarks/rk4_lists.py --unrolled`` times).
UnrolledLists = unrolled_lists()


#: Six trees around a 2 x 2 lattice (pitch 20, centred on 0), all within r_beta of it.
TREES = np.array([(25.0, 0.0), (30.0, 18.0), (28.0, -22.0), (45.0, 5.0), (-5.0, 35.0),
                  (40.0, -40.0)])


def _scenes(count: int = 2) -> S.Scenario:
    """Four robots among six trees (which move in every second scene): a small program."""
    rng = np.random.default_rng(5)
    out = []
    for i in range(count):
        vel = rng.uniform(-0.6, 0.6, TREES.shape) if i % 2 else None
        out.append(S.from_points(np.asarray(S.lattice(4, 20.0)), TREES, (200.0, 10.0 * i),
                                 rotation=1.0 if i % 2 else -1.0, obstacle_velocity=vel))
    return S.stack(out)


def _params(count: int = 2) -> Params:
    p = as_arrays(Params())
    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (count,)), p)


def test_looped_rk4_is_rk4_bit_for_bit_and_visits_its_stages():
    """``rk4_looped`` computes what ``rk4`` computes, for a field that gathers other robots'
    state, and ``check`` sees exactly the states of stages 2-4 at their times."""
    rng = np.random.default_rng(0)
    n, lanes = 9, 3
    p = jnp.asarray(rng.normal(size=(n, lanes)) + 1j * rng.normal(size=(n, lanes)), jnp.complex64)
    v = jnp.asarray(rng.normal(size=(n, lanes)) + 1j * rng.normal(size=(n, lanes)), jnp.complex64)
    k = Kinematics(p, v)
    perm = jnp.asarray(rng.permutation(n))
    sim = SimParams(dt=jnp.full(lanes, 0.05, jnp.float32), v_max=jnp.full(lanes, 2.0, jnp.float32),
                    u_max=jnp.full(lanes, 1.5, jnp.float32))

    def accel(kk, tt):  # a neighbour's state, as the link term reads it
        return jnp.sin(kk.p[perm]) * (1.0 + tt) - 0.3 * kk.v + jnp.cos(kk.v[perm].real)

    def unrolled(k, t):
        seen = []

        def recording(kk, tt):
            seen.append((kk.p, kk.v, jnp.broadcast_to(tt, lanes)))
            return accel(kk, tt)

        return rk4(recording, k, t, sim, SATURATIONS["hard"]), seen[1:]

    def looped(k, t):
        def check(kk, tt, seen):  # write stage s's state into row s of the record
            s, ps, vs, ts = seen
            return (s + 1, ps.at[s].set(kk.p), vs.at[s].set(kk.v),
                    ts.at[s].set(jnp.broadcast_to(tt, lanes)))

        seen = (0, jnp.zeros((3, n, lanes), p.dtype), jnp.zeros((3, n, lanes), p.dtype),
                jnp.zeros((3, lanes), jnp.float32))
        return rk4_looped(accel, k, t, sim, SATURATIONS["hard"], check, seen)

    t = jnp.float32(0.35)
    want, want_stages = jax.jit(unrolled)(k, t)
    got, (count, ps, vs, ts) = jax.jit(looped)(k, t)
    assert np.array_equal(np.asarray(got.p), np.asarray(want.p))
    assert np.array_equal(np.asarray(got.v), np.asarray(want.v))
    assert int(count) == 3
    for s, (wp, wv, wt) in enumerate(want_stages):
        assert np.array_equal(np.asarray(ps[s]), np.asarray(wp)), s
        assert np.array_equal(np.asarray(vs[s]), np.asarray(wv)), s
        assert np.array_equal(np.asarray(ts[s]), np.asarray(wt)), s


def test_rk4_on_the_lists_is_the_unrolled_stages_bit_for_bit():
    """One RK4 step on the lists from a state the lists were built before: the state and the
    overflow bits equal to the unrolled stages' bit for bit. Variant 0 has moved 2.95 of the
    skin's 6 and runs at 12 along x, so its later stages leave the skin (flagged); variant 1
    is at rest where its lists were built (not flagged)."""
    scn, p = _scenes(), _params()
    sim = N.resolve(SimOptions(neighbours="cells", integrator="rk4"), scn, p)
    w0 = world(scn)
    k0 = Kinematics(minor(lax.complex(scn.robot_x, scn.robot_y)),
                    jnp.zeros((4, 2), jnp.complex64))
    near = jax.jit(lambda k0: paths.Lists(DEFAULT_MODEL, sim, p, w0).init(k0))(k0)
    shift = jnp.asarray([2.95, 0.0], jnp.float32)
    k = Kinematics(k0.p + shift, k0.v + 12.0 * shift / 2.95)
    i, t = jnp.int32(0), jnp.float32(0.0)

    def advance(cls):
        return jax.jit(lambda k, near: cls(DEFAULT_MODEL, sim, p, w0).advance(k, i, t, near))

    new_k, new_near = advance(paths.Lists)(k, near)
    old_k, old_near = advance(UnrolledLists)(k, near)
    assert np.asarray(old_near.overflow).tolist() == [N.OVERFLOW["skin"], 0]  # can fail
    for a, b in zip(jax.tree_util.tree_leaves((new_k, new_near)),
                    jax.tree_util.tree_leaves((old_k, old_near)), strict=True):
        assert np.array_equal(np.asarray(a), np.asarray(b), equal_nan=True)


def _run(step, state, p, scn, steps):
    """``steps`` calls of the jitted ``step``."""
    for _ in range(steps):
        state = step(state, p, scn)
    return state


def test_rk4_on_the_lists_matches_the_dense_rk4():
    """The states of 30 RK4 steps on the lists equal to the dense RK4's within float
    tolerance (the lists sum in grid order, the dense path in index order), with nothing
    flagged."""
    scn, p = _scenes(), _params()
    sim = N.resolve(SimOptions(neighbours="cells", integrator="rk4"), scn, p)
    dense = _run(jax.jit(sj.make_step(integrator="rk4")), sj.init(scn), p, scn, 30)
    cells = _run(jax.jit(sj.make_step(sim=sim)), sj.init(scn, p, sim), p, scn, 30)
    assert np.all(np.asarray(cells.near.overflow) == 0)
    moved = np.abs(np.asarray(dense.p) - np.asarray(scn.robot_x + 1j * scn.robot_y))
    assert moved.min() > 0.1  # the swarm has moved: the comparison is not of the start
    np.testing.assert_allclose(np.asarray(cells.p), np.asarray(dense.p), rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(np.asarray(cells.v), np.asarray(dense.v), rtol=1e-4, atol=1e-4)
