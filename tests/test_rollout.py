"""The batched rollout: transformations agree, padding is invisible, divergence is contained."""

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import swarm_jax as sj
from swarm_jax import scenarios as S
from swarm_jax.compiling import compile_clock
from swarm_jax.errors import SwarmJaxError
from swarm_jax.params import DEFAULT_MODEL, Params, SimOptions, as_arrays, replace_flat
from swarm_jax.rollout import make_rollout, simulate

SHORT = SimOptions(n_steps=600, metric_every=10)


def _metrics_np(m):
    return {k: np.asarray(v) for k, v in vars(m).items()}


def _assert_metrics_equal(a, b, rtol=1e-5, atol=1e-5):
    a, b = _metrics_np(a), _metrics_np(b)
    for k in a:
        np.testing.assert_allclose(a[k].astype(float), b[k].astype(float), rtol=rtol, atol=atol,
                                   err_msg=k, equal_nan=True)


@pytest.fixture(scope="module")
def batch():
    spec = S.ScenarioSpec(family="u_trap", n_robots=4, n_obstacles=12)
    return S.make_batch(spec, seed=3, count=6)


def _assert_metrics_identical(a, b, where=""):
    """Every metric the same bits (NaN where NaN)."""
    a, b = _metrics_np(a), _metrics_np(b)
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f"), f"{k} {where}"


def test_batched_equals_loop_bit_for_bit_and_vmap_to_tolerance(batch):
    params = as_arrays(Params())
    c1 = jnp.linspace(-0.5, 1.5, 6)
    p = replace_flat(params, **{"gains.c1": c1, "gains.c2": c1 + 1.0})
    batched, _ = simulate(p, batch, DEFAULT_MODEL, SHORT)
    vmapped, _ = simulate(p, batch, DEFAULT_MODEL, SHORT, batching="vmap")
    _assert_metrics_equal(batched, vmapped)  # another layout: other roundings
    for i in range(6):
        pi = replace_flat(params, **{"gains.c1": c1[i], "gains.c2": c1[i] + 1.0})
        with compile_clock() as clock:
            single, _ = simulate(pi, S.take(batch, i), DEFAULT_MODEL, SHORT)
        _assert_metrics_identical(single, jax.tree_util.tree_map(lambda x, i=i: x[i], batched))
        # padded before the program: a single run is the batch of 6's program, not a new one
        assert "jit(run)" not in clock.names, clock.names
    # inputs committed to a device run there (padded on the host, then put there) and their
    # results stay there: the same bits
    dev = jax.devices()[-1]
    placed, _ = simulate(jax.device_put(pi, dev), jax.device_put(S.take(batch, 5), dev),
                         DEFAULT_MODEL, SHORT)
    assert placed.final_distance.devices() == {dev} and placed.final_distance.committed
    _assert_metrics_identical(placed, single)


def test_the_horizon_is_data_one_program_with_each_horizons_bits(batch):
    """``simulate`` passes ``n_steps`` as data (swarm_jax.params.SimOptions.program): 600 steps
    and 300 run one program, and each variant gets the bits of a program compiled for its
    horizon (``make_rollout`` called without ``n_steps``, the horizon in ``sim``)."""
    from swarm_jax import rollout as R

    c1 = jnp.linspace(-0.5, 1.5, 6)
    p = replace_flat(as_arrays(Params()), **{"gains.c1": c1, "gains.c2": c1 + 1.0})
    simulate(p, batch, DEFAULT_MODEL, SHORT)
    half = dataclasses.replace(SHORT, n_steps=300)
    with compile_clock() as clock:
        shared, _ = simulate(p, batch, DEFAULT_MODEL, half)
    assert "jit(run)" not in clock.names, clock.names  # no program of its own
    # the program compiled for 300 steps, on the batch as simulate pads it (whole lane blocks)
    lanes = R.pad_to_lanes(p, batch, R.LANES)
    own = R.jit(make_rollout(DEFAULT_MODEL, half, "minor_axis"))(*lanes).metrics
    _assert_metrics_identical(shared, jax.tree_util.tree_map(lambda x: x[:6], own))
    assert not np.array_equal(np.asarray(shared.path_length),
                              np.asarray(simulate(p, batch, DEFAULT_MODEL, SHORT)[0].path_length))


def test_a_horizon_as_data_is_refused_where_the_program_cannot_take_it(batch):
    p, scn = as_arrays(Params()), S.take(batch, 0)
    recorded = SimOptions(n_steps=100, record_every=10)
    with pytest.raises(SwarmJaxError, match="record_every"):
        make_rollout(DEFAULT_MODEL, recorded)(p, scn, None, np.int32(100))
    for bad in (605, 0, 2.0e3, np.ones(2, np.int32)):
        with pytest.raises(SwarmJaxError, match="multiple of sim.metric_every"):
            make_rollout(DEFAULT_MODEL, SHORT)(p, scn, None, bad)


@pytest.fixture(scope="module")
def scenes96():
    """96 random u_traps of 4 robots among 12 obstacles, in float32: 16 batches of 6 (seeds 11
    to 26), each from the generator program of ``batch`` (one per count; 96 at once was a
    program of its own, and another under x64)."""
    spec = S.ScenarioSpec(family="u_trap", n_robots=4, n_obstacles=12)
    return S.stack([S.make_batch(spec, seed=11 + j, count=6) for j in range(16)])


@pytest.mark.parametrize("x64", [False, True], ids=["float32", "float64"])
def test_a_variants_bits_do_not_depend_on_its_batch(x64, scenes96):
    """Property: any subset of a batch, in any order, gives every variant the same bits as the
    whole batch (batch sizes 1, 23, 64 and 96; random gains and scenarios)."""
    rng = np.random.default_rng(7)
    # SHORT (300 steps once): in float32 the batches of one block of lanes then run the
    # program test_batched_equals_loop_bit_for_bit_and_vmap_to_tolerance compiled (the same
    # scene shapes, horizon and options)
    sim = SHORT
    with jax.enable_x64(x64):
        dtype = jnp.float64 if x64 else jnp.float32
        scn = jax.tree_util.tree_map(
            lambda x: x.astype(dtype) if jnp.issubdtype(x.dtype, jnp.floating) else x, scenes96)
        c1 = rng.uniform(-0.5, 1.0, 96)
        p = replace_flat(as_arrays(Params(), dtype), **{
            "gains.c1": jnp.asarray(c1, dtype), "gains.c2": jnp.asarray(c1 + 1.5, dtype),
            "gains.k_2j": jnp.asarray(rng.uniform(0.5, 2.0, 96), dtype)})
        p = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (96,)), p)
        whole, _ = simulate(p, scn, DEFAULT_MODEL, sim)
        for size in (1, 23, 64, 96):
            idx = rng.permutation(96)[:size]
            sub = jax.tree_util.tree_map(lambda x, idx=idx: x[idx], p)
            part, _ = simulate(sub, S.take(scn, idx), DEFAULT_MODEL, sim)
            _assert_metrics_identical(
                part, jax.tree_util.tree_map(lambda x, idx=idx: x[idx], whole), f"size {size}")


def test_jit_equals_eager(batch):
    # two metric blocks (the carry between them too), of 5 steps: the eager run, one dispatch
    # per operation, takes most of this test's time, in proportion to its steps
    rollout = make_rollout(DEFAULT_MODEL, SimOptions(n_steps=10, metric_every=5))
    p = as_arrays(Params())
    scn = S.take(batch, 0)
    jitted = jax.jit(rollout)(p, scn).metrics
    with jax.disable_jit():
        eager = rollout(p, scn).metrics
    _assert_metrics_equal(jitted, eager)


def test_singularities_stay_finite_and_are_counted():
    # robot 1 starts exactly on obstacle 1, robots 2 and 3 coincide
    scn = S.from_points([(100, 100), (50, 50), (50, 50), (60, 40)], [(100, 100), (120, 100)],
                        (300, 300))
    m, traj = simulate(Params(), scn, DEFAULT_MODEL, SimOptions(n_steps=200, record_every=10))
    assert not bool(m.nonfinite)
    assert all(np.isfinite(np.asarray(x)).all() for x in (traj.px, traj.py, traj.vx, traj.vy))
    assert float(m.min_pair_distance) == 0.0
    assert int(m.collisions) >= 1
    assert float(m.min_obstacle_clearance) < 0


def test_diverging_variant_is_flagged_and_neighbours_untouched():
    scn = jax.tree_util.tree_map(lambda x: jnp.stack([x, x]), sj.paper_u_trap())
    dt = jnp.array([0.05, 40.0])  # the second variant explodes (no limits to hold it)
    unlimited = replace_flat(Params(), **{"sim.v_max": np.inf, "sim.u_max": np.inf})
    p = replace_flat(as_arrays(unlimited), **{"sim.dt": dt})
    m, _ = simulate(p, scn, DEFAULT_MODEL, SHORT)
    assert [bool(x) for x in m.nonfinite] == [False, True]
    # bit for bit against the healthy variant run alone
    alone, _ = simulate(unlimited, sj.paper_u_trap(), DEFAULT_MODEL, SHORT)
    _assert_metrics_identical(jax.tree_util.tree_map(lambda x: x[0], m), alone)
    assert np.isfinite(float(m.min_pair_distance[1]))


def test_moving_target_is_followed():
    scn = dataclasses.replace(S.from_points([(0, 0), (10, 0), (0, 10), (10, 10)], [(500, 500)],
                                            (100, 0)), target_vx=jnp.float32(0.5))
    m, _ = simulate(Params(), scn, DEFAULT_MODEL, SimOptions(n_steps=8000))
    assert float(m.final_distance) < 10.0


def test_rotation_off_stalls_in_the_u_trap_and_on_escapes():
    """The paper's premise: plain potential fields stall in the U; the rotational field frees
    the swarm (default reading and limits, 600 s)."""
    off, _ = simulate(Params(), sj.paper_u_trap(),
                      dataclasses.replace(DEFAULT_MODEL, rotation=False), SimOptions())
    on, _ = simulate(Params(), sj.paper_u_trap())
    assert bool(off.stalled) and not bool(off.reached)
    assert bool(on.reached) and not bool(on.stalled) and int(on.collisions) == 0


@pytest.mark.parametrize("scenario, t, turn", [(sj.paper_u_trap, 272.5, -1.0),
                                               (sj.paper_wall, 402.0, 1.0)])
def test_default_preset_reaches_both_paper_cases_in_formation(scenario, t, turn):
    """README and docs/calibration.md: what bare ``swarm-sim`` (and ``simulate`` with no model)
    gives on both paper cases under the calibrated reading and limits: a success at the
    calibrated time, within the limits, the formation kept and, once its link graph connects,
    never broken on the way, going round clockwise (U-trap) or counter-clockwise (wall) about
    the obstacles; on the wall, moving to the figure's left at t = 120 s, after a first turn
    to the right."""
    m, _ = simulate(Params(), scenario())
    assert bool(m.success) and int(m.collisions) == 0 and bool(m.within_limits)
    assert float(m.time_to_target) == pytest.approx(t, abs=1.0)
    assert float(m.max_speed) <= 2.0 * 1.001 and float(m.max_accel) <= 0.25 * 1.001
    assert float(m.overspeed_time) == 0 and not bool(m.implausible)
    assert float(m.formation_error) < 1.0 and float(m.min_pair_distance) > 15.0
    assert float(m.connectivity_after_formed) == 1.0
    assert np.sign(float(m.swept_angle)) == turn
    if scenario is sj.paper_wall:
        assert float(m.first_turn_direction) == -1.0  # the heading reading of "left": missed
        assert abs(float(m.motion_direction)) > 135.0  # the figure's: within 45 of -x
        assert 100.0 < float(m.first_leftward_time) < 120.0


def test_without_limits_the_escape_reading_is_an_ejection():
    """README: unlimited, model=escape_unlimited reaches the U-trap, by speed spikes the
    metrics flag."""
    m, _ = simulate(replace_flat(Params(), **{"sim.v_max": np.inf, "sim.u_max": np.inf}),
                    sj.paper_u_trap(), sj.ESCAPE_UNLIMITED)
    assert bool(m.reached) and bool(m.implausible) and float(m.overspeed_time) > 10
    assert float(m.max_speed) > 10 * 3.1


def test_paper_literal_pulls_linked_robots_into_each_other():
    """README finding: with eq. (25) as printed the link force attracts at short range
    (reading 7), robots collide and never form the formation."""
    m, _ = simulate(Params(), sj.paper_u_trap(), sj.PAPER_LITERAL)
    assert not bool(m.reached) and int(m.collisions) > 0
    assert float(m.min_pair_distance) < 1.0
