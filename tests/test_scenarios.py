"""Scenarios (``swarm_jax.scenarios``): built from points with their masks, the paper's two
cases, procedural families pure in their key, padding and stacking invisible to the results."""

import dataclasses

import jax
import numpy as np
import pytest

import swarm_jax as sj
from swarm_jax import scenarios as S
from swarm_jax.compiling import compile_clock
from swarm_jax.params import DEFAULT_MODEL, Params, SimOptions
from swarm_jax.rollout import simulate

SHORT = SimOptions(n_steps=600, metric_every=10)


def _metrics_np(m):
    return {k: np.asarray(v) for k, v in vars(m).items()}


def _assert_metrics_equal(a, b, rtol=1e-5, atol=1e-5):
    a, b = _metrics_np(a), _metrics_np(b)
    for k in a:
        np.testing.assert_allclose(a[k].astype(float), b[k].astype(float), rtol=rtol, atol=atol,
                                   err_msg=k, equal_nan=True)


def _assert_metrics_identical(a, b, where=""):
    """Every metric the same bits (NaN where NaN)."""
    a, b = _metrics_np(a), _metrics_np(b)
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f"), f"{k} {where}"


def test_from_points_lays_out_robots_obstacles_and_target_with_their_masks():
    scn = S.from_points([(0, 0), (10, 0), (0, 10)], [(50, 50), (60, 50)], (100, 90),
                        rotation=-1.0)
    assert (scn.n_robots, scn.n_obstacles) == (3, 2)
    np.testing.assert_array_equal(np.asarray(scn.robot_x), [0, 10, 0])
    np.testing.assert_array_equal(np.asarray(scn.obstacle_y), [50, 50])
    assert bool(np.all(scn.robot_mask)) and bool(np.all(scn.obstacle_mask))
    assert (float(scn.target_x), float(scn.target_y)) == (100.0, 90.0)
    np.testing.assert_array_equal(np.asarray(scn.rotation_dir), [-1.0, -1.0])
    assert float(scn.target_vx) == 0.0 and bool(np.all(np.asarray(scn.obstacle_vx) == 0))


def test_the_paper_cases_are_four_robots_and_the_corrected_u_differs_from_the_printed():
    u, printed, wall = S.paper_u_trap(), S.paper_u_trap(corrected=False), S.paper_wall()
    assert u.n_robots == wall.n_robots == 4 and float(u.is_trap) == 1.0
    np.testing.assert_array_equal(np.asarray(u.robot_x), [r[0] for r in S.PAPER_ROBOTS_U])
    assert (float(u.target_x), float(u.target_y)) == S.PAPER_U_TARGET
    same = (np.array_equal(np.asarray(u.obstacle_x), np.asarray(printed.obstacle_x))
            and np.array_equal(np.asarray(u.obstacle_y), np.asarray(printed.obstacle_y)))
    assert not same


@pytest.mark.parametrize("family", ["u_trap", "open"])  # clutter: below; each one compiles
def test_a_family_is_a_pure_function_of_its_seed(family):
    spec = S.ScenarioSpec(family=family, n_robots=3, n_obstacles=8)
    a = S.make_batch(spec, 5, 2)
    # an equal spec, built anew (its ranges as lists), runs the program the first call built:
    # nothing is traced or compiled again in this process
    again = S.ScenarioSpec(family=family, n_robots=3, n_obstacles=8,
                           **{k: list(getattr(spec, k)) for k in ("center", "depth")})
    with compile_clock() as clock:
        b = S.make_batch(again, 5, 2)
    assert clock.programs == 0 and again == spec
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True):
        assert np.array_equal(np.asarray(x), np.asarray(y))
    assert (a.n_robots, a.n_obstacles, S.batch_size(a)) == (3, 8, 2)
    S.validate_scenario(a)  # every family builds scenarios the simulator takes
    assert not np.array_equal(np.asarray(a.robot_x[0]), np.asarray(a.robot_x[1]))


def test_a_batchs_scenario_i_does_not_depend_on_the_batch_size():
    """Scenario i is drawn from fold_in(PRNGKey(seed), i) by one program whatever the count
    (GENERATOR_BLOCK at a time): the same bits alone, in a batch of two and across a block's
    edge, and no count compiles a program of its own. (Before, the program compiled for one
    scenario put this spec's seed-5 U-trap 7.6e-6 away from where every batch put it.)"""
    spec = S.ScenarioSpec(family="u_trap", n_robots=3, n_obstacles=8)
    many = jax.tree_util.tree_leaves(S.make_batch(spec, 5, 2 * S.GENERATOR_BLOCK + 2))
    for count in (1, 2, S.GENERATOR_BLOCK + 1):
        with compile_clock() as clock:
            few = S.make_batch(spec, 5, count)
        assert clock.programs == 0, count  # the program of the first call
        assert S.batch_size(few) == count
        for x, y in zip(jax.tree_util.tree_leaves(few), many, strict=True):
            assert x.dtype == y.dtype and np.array_equal(np.asarray(x), np.asarray(y)[:count])
    # inside a transformation too, joined there, not on the host (to float tolerance: inside
    # another program XLA may fuse the generator otherwise)
    traced = jax.jit(lambda: S.make_batch(spec, 5, 3))()
    assert S.batch_size(traced) == 3 and traced.robot_x.dtype == many[0].dtype
    np.testing.assert_allclose(np.asarray(traced.robot_x), np.asarray(few.robot_x)[:3], rtol=1e-6)


def test_take_selects_on_the_host_and_compiles_nothing():
    """``take`` of a concrete batch indexes on the host (each call compiled a small program per
    shape before, which every process traced and read back); the same arrays as indexing the
    JAX arrays, an index array included; under ``jax.jit`` it indexes in the program."""
    batch = S.make_batch(S.ScenarioSpec(family="u_trap", n_robots=3, n_obstacles=8), 2, 5)
    for i in (3, -1, np.array([4, 0, 4])):
        with compile_clock() as clock:
            got = S.take(batch, i)
        assert clock.names == [], clock.names
        for x, y in zip(jax.tree_util.tree_leaves(got), jax.tree_util.tree_leaves(batch),
                        strict=True):
            assert isinstance(x, jax.Array) and x.dtype == y.dtype
            assert np.array_equal(np.asarray(x), np.asarray(y)[i])
    dev = jax.devices()[-1]  # a batch committed to a device: its scenarios stay there
    assert S.take(jax.device_put(batch, dev), 1).robot_x.devices() == {dev}
    inside = jax.jit(lambda b, i: S.take(b, i).robot_x)(batch, 3)
    assert np.array_equal(np.asarray(inside), np.asarray(batch.robot_x)[3])
    with pytest.raises(IndexError):
        S.take(batch, 5)


def test_pad_appends_masked_robots_and_obstacles_and_keeps_the_rest():
    scn = S.paper_u_trap()
    p = S.pad(scn, n_robots=6, n_obstacles=scn.n_obstacles + 3)
    assert (p.n_robots, p.n_obstacles) == (6, scn.n_obstacles + 3)
    np.testing.assert_array_equal(np.asarray(p.robot_x)[:4], np.asarray(scn.robot_x))
    np.testing.assert_array_equal(np.asarray(p.robot_mask), [True] * 4 + [False] * 2)
    assert not np.asarray(p.obstacle_mask)[-3:].any()
    # padded robots sit apart from each other (no coincident pair to divide by zero)
    assert len(set(np.asarray(p.robot_x)[4:].tolist())) == 2
    with pytest.raises(sj.errors.SwarmJaxError, match="cannot pad"):
        S.pad(scn, n_robots=3, n_obstacles=scn.n_obstacles)


# The rollouts below run 4 robots among 12 obstacles for SHORT: one program for this file's two
# tests and tests/test_rollout.py's batch (the test run's compilation cache shares it).
def test_same_seed_same_numbers_different_seed_different_layout():
    spec = S.ScenarioSpec(family="clutter", n_obstacles=12)
    a, b, c = S.make_batch(spec, 7, 4), S.make_batch(spec, 7, 4), S.make_batch(spec, 8, 4)
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True):
        np.testing.assert_array_equal(np.asarray(x), np.asarray(y))
    assert not np.allclose(np.asarray(a.obstacle_x), np.asarray(c.obstacle_x))
    ma, _ = simulate(Params(), a, DEFAULT_MODEL, SHORT)
    mb, _ = simulate(Params(), b, DEFAULT_MODEL, SHORT)
    _assert_metrics_identical(ma, mb)


def test_padding_4_to_6_robots_gives_same_metrics():
    # two padded robots (two distinct far points: a pair of them too) and two padded
    # obstacles; 8 robots and 14 obstacles padded the same way and took twice as long to
    # compile (20.7 s against 11.1 s for the unpadded program, on the loaded 2-core machine)
    scn = sj.paper_u_trap()
    padded = S.pad(scn, n_robots=6, n_obstacles=12)
    sim = SimOptions(n_steps=2000)
    m4, t4 = simulate(Params(), scn, DEFAULT_MODEL, dataclasses.replace(sim, record_every=100))
    m6, t6 = simulate(Params(), padded, DEFAULT_MODEL, dataclasses.replace(sim, record_every=100))
    _assert_metrics_equal(m4, m6, rtol=1e-4, atol=1e-3)
    np.testing.assert_allclose(np.asarray(t4.px), np.asarray(t6.px)[:, :4], rtol=1e-4, atol=1e-3)


def test_stack_mixes_sizes_in_one_batch():
    # the paper's 10 obstacles padded to the batch's 12 (20 once: the same padding, and the
    # program of the rollouts above)
    mixed = S.stack([sj.paper_u_trap(), S.make_batch(S.ScenarioSpec(n_obstacles=12), 0, 2)])
    assert S.batch_size(mixed) == 3 and mixed.n_obstacles == 12
    m, _ = simulate(Params(), mixed, DEFAULT_MODEL, SHORT)
    alone, _ = simulate(Params(), sj.paper_u_trap(), DEFAULT_MODEL, SHORT)
    _assert_metrics_equal(jax.tree_util.tree_map(lambda x: x[0], m), alone, rtol=1e-4, atol=1e-4)


