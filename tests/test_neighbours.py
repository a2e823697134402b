"""The neighbour path: complete lists, the dense path's numbers, batch- and capacity-free bits,
overflow flagged and rerun, bad input refused."""

import dataclasses
import logging

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import swarm_jax as sj
from swarm_jax import maps as MP
from swarm_jax import metrics as M
from swarm_jax import neighbours as N
from swarm_jax import rollout as R
from swarm_jax import scenarios as S
from swarm_jax.controller import Kinematics, control_input
from swarm_jax.params import (
    DEFAULT_MODEL,
    PAPER_LITERAL,
    Capacities,
    Params,
    SimOptions,
    as_arrays,
    replace_flat,
)
from swarm_jax.rollout import make_rollout
from swarm_jax.swarm import world

SIM = SimOptions(n_steps=200, metric_every=10, record_every=200)  # records the end state
COUNT = 16
# The scenes of the module's programs: 9 robots (a 3 x 3 lattice, whose middle robot has four
# partners within r_alpha + skin, the corners two: lists that hold some pairs and leave the
# diagonals out, as 12 did) entering a forest of 150 x 150 (30-35 trees; the swarm meets its
# near edge within the run as it met the 240 x 240 one's). Compile time grows with the pairs
# (robots x obstacles, robots x robots): 12 robots among some 85 trees took 6-8x the CPU
# seconds to compile and run the module fixture's rollouts (cells 26 s, dense 49 s against 4
# and 6 s) for the same points.
N_ROBOTS, FOREST = 9, 150.0


def scenes(count: int, seed: int = 0, n: int = N_ROBOTS, forest: float = FOREST,
           edge: float = 45.0) -> S.Scenario:
    """A lattice swarm entering a Poisson-disc forest (``forest`` x ``forest``, its near edge
    at x = ``edge``); every third scene's trees move."""
    rng = np.random.default_rng(seed)
    out = []
    for i in range(count):
        trees = (MP.poisson_disc(rng, (forest, forest), 22.0)
                 + np.array([edge, -forest / 2]))
        vel = rng.uniform(-0.6, 0.6, trees.shape) if i % 3 == 2 else None
        out.append(S.from_points(np.asarray(S.lattice(n, 20.0)), trees,
                                 (360.0, rng.uniform(-50, 50)), rotation=1.0 if i % 2 else -1.0,
                                 obstacle_velocity=vel, is_trap=True))
    return S.stack(out)


def params(count: int, seed: int = 1) -> Params:
    rng = np.random.default_rng(seed)
    c1 = rng.uniform(-0.5, 1.0, count).astype(np.float32)
    p = replace_flat(as_arrays(Params()), **{
        "gains.c1": jnp.asarray(c1), "gains.c2": jnp.asarray(c1 + 1.5),
        "gains.k_2j": jnp.asarray(rng.uniform(0.6, 1.8, count).astype(np.float32))})
    return jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (count,)), p)


@pytest.fixture(scope="module")
def case():
    scn, p = scenes(COUNT), params(COUNT)
    caps = N.resolve(dataclasses.replace(SIM, neighbours="cells"), scn, p).capacities
    sim = dataclasses.replace(SIM, neighbours="cells", capacities=caps)
    cells, traj = sj.simulate(p, scn, DEFAULT_MODEL, sim)
    return scn, p, sim, cells, traj


@pytest.fixture(scope="module")
def dense_run(case):
    scn, p, sim, *_ = case
    return sj.simulate(p, scn, DEFAULT_MODEL, dataclasses.replace(sim, neighbours="dense"))


def _np(m):
    return {k: np.asarray(v) for k, v in vars(m).items()}


def _identical(a, b, where=""):
    a, b = _np(a), _np(b)
    for k in a:
        assert np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f"), f"{k} {where}"


def _assert_close_to_dense(cells, dense, p):
    """Every metric of the neighbour path equal to the dense path's within float tolerance,
    the minima read as documented: the dense value where it is within range (``r_alpha``
    robot-robot, ``r_beta`` robot-obstacle), ``inf`` beyond."""
    a, b = _np(dense), _np(cells)
    ranges = {"min_pair_distance": np.asarray(p.gains.r_alpha),
              "min_obstacle_clearance": np.asarray(p.gains.r_beta)}
    for k in a:
        want = a[k].astype(float)
        if k in ranges:
            # the minima are kept within range, where the lists hold every pair (to float
            # tolerance on the boundary itself)
            want = np.where(want <= ranges[k] * (1 - 1e-5), want,
                            np.where(np.isinf(b[k]), np.inf, want))
        np.testing.assert_allclose(b[k].astype(float), want, rtol=1e-4, atol=1e-4,
                                   equal_nan=True, err_msg=k)


def test_lists_hold_every_pair_within_range_and_nothing_beyond():
    """Against brute force on random points (cells of several sizes, points on cell edges):
    each robot's obstacle slots are exactly the obstacles within r_beta + skin, its robot slots
    the other robots within r_alpha + skin."""
    rng = np.random.default_rng(3)
    # 120 obstacles (300 once): every robot still has several within the widest cutoff and
    # some within the narrowest, while the program's candidate and slot axes (sized m, to
    # hold every pair) are 2.5x shorter
    n, m, lanes = 40, 120, 3
    px = rng.uniform(0, 200, (n, lanes)).astype(np.float32)
    py = rng.uniform(0, 200, (n, lanes)).astype(np.float32)
    ox = rng.uniform(-20, 220, (m, lanes)).astype(np.float32)
    oy = np.round(rng.uniform(-20, 220, (m, lanes)) / 18.0).astype(np.float32) * 18.0
    omask = rng.uniform(size=(m, lanes)) < 0.9
    scn = S.Scenario(
        robot_x=px.T, robot_y=py.T, robot_mask=jnp.ones((lanes, n), bool),
        obstacle_x=ox.T, obstacle_y=oy.T, obstacle_vx=jnp.zeros((lanes, m)),
        obstacle_vy=jnp.zeros((lanes, m)), obstacle_mask=omask.T,
        rotation_dir=jnp.ones((lanes, m)), target_x=jnp.zeros(lanes), target_y=jnp.zeros(lanes),
        target_vx=jnp.zeros(lanes), target_vy=jnp.zeros(lanes), is_trap=jnp.zeros(lanes))
    w = world(scn)
    k = Kinematics(jax.lax.complex(jnp.asarray(px), jnp.asarray(py)), jnp.zeros((n, lanes),
                                                                             jnp.complex64))
    r_beta = jnp.asarray([30.0, 12.0, 18.0])  # one per variant: cells of three sizes
    p = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (lanes,)), as_arrays(Params()))
    p = replace_flat(p, **{"gains.r_beta": r_beta})
    caps = Capacities(obstacle_candidates=m, obstacle_slots=m, robot_candidates=n,
                      robot_slots=n - 1)
    near = jax.jit(lambda k, w, p: N.init(k, w, p, caps, 6.0))(k, w, p)
    assert not np.asarray(near.overflow).any()
    obst, rob = np.asarray(near.lists.obstacle), np.asarray(near.lists.robot)
    found = [0, 0]
    for b in range(lanes):
        d2 = (px[:, None, b] - ox[None, :, b]) ** 2 + (py[:, None, b] - oy[None, :, b]) ** 2
        r2 = (px[:, None, b] - px[None, :, b]) ** 2 + (py[:, None, b] - py[None, :, b]) ** 2
        cut_o, cut_r = float(r_beta[b]) + 6.0, float(Params().gains.r_alpha) + 6.0
        for i in range(n):
            want = set(np.flatnonzero((d2[i] <= cut_o**2) & omask[:, b]))
            assert set(obst[:, i, b][obst[:, i, b] >= 0]) == want, (b, i)
            found[0] += len(want)
            want = set(np.flatnonzero(r2[i] <= cut_r**2)) - {i}
            assert set(rob[:, i, b][rob[:, i, b] >= 0]) == want, (b, i)
            found[1] += len(want)
    assert found[0] > 2 * n * lanes and found[1] > n * lanes  # the lists are far from empty


READINGS = {"default": DEFAULT_MODEL, "literal": PAPER_LITERAL,
            "literal_mean": dataclasses.replace(PAPER_LITERAL, obstacle_sum="mean"),
            "own_no_rotation": dataclasses.replace(PAPER_LITERAL, obstacle_sum="own",
                                                   rotation=False)}


def test_control_law_over_the_lists_equals_the_dense_one():
    """One evaluation of eq. (8) on random swarms among random obstacles, for four readings
    (shared sum, mean and own obstacle term, with and without rotation): the neighbour slots
    give the dense sums to float tolerance (their order differs). One program for all four."""
    scn = jax.tree_util.tree_map(lambda x: x[:4], scenes(4, seed=5))
    rng = np.random.default_rng(0)
    w = world(scn)
    n = scn.n_robots
    pos = rng.uniform([40, -FOREST / 2], [45 + FOREST, FOREST / 2], (4, n, 2)).astype(np.float32)
    k = Kinematics(jax.lax.complex(jnp.asarray(pos[..., 0].T), jnp.asarray(pos[..., 1].T)),
                   jax.lax.complex(*(jnp.asarray(rng.normal(size=(n, 4)), jnp.float32)
                                     for _ in range(2))))
    p = params(4)
    caps = N.capacities_for(scn, p, 6.0)

    def both(k, w, p):
        near = N.init(k, w, p, caps, 6.0)
        out = {}
        for name, model in READINGS.items():
            out[name] = (control_input(k, w, p.gains, model),
                         control_input(k, w, p.gains, model, N.obstacle_slots(near, 0.0),
                                       N.robot_slots(near, k, w)))
        return out, near.overflow

    out, overflow = jax.jit(both)(k, w, p)
    assert not np.asarray(overflow).any()
    for name, (dense, cells) in out.items():
        np.testing.assert_allclose(np.asarray(cells), np.asarray(dense), rtol=2e-5, atol=1e-4,
                                   err_msg=name)
        assert np.abs(np.asarray(dense)).max() > 1.0, name  # the scene exerts forces


def test_rollout_equals_the_dense_path(case, dense_run):
    """Static and moving obstacles (every third scene's trees move, so the obstacles are
    rebinned at every rebuild): the metrics of the dense path, exact for counts, the link
    graph and the minima within range, to float tolerance for sums."""
    scn, p, sim, cells, _ = case
    dense, _ = dense_run
    a, b = _np(dense), _np(cells)
    assert float(np.abs(np.asarray(scn.obstacle_vx)).max()) > 0
    assert (a["min_obstacle_clearance"] < 30.0).all()  # every swarm met the forest
    for k in ("links_time", "formed_time", "connectivity", "collisions", "reached",
              "stalled", "first_turn_direction", "nonfinite"):
        assert np.array_equal(a[k], b[k], equal_nan=a[k].dtype.kind == "f"), k
    _assert_close_to_dense(cells, dense, p)


def test_functional_step_runs_the_rollouts_neighbour_step(case, dense_run):
    """``make_step(sim=...)`` on the neighbour path: 200 functional steps (the lists carried in
    the state and rebuilt as the robots move, among static and moving trees) end where the
    rollout's scan ends, bit for bit (both run the pair path's ``Lists``) when the steps are
    compiled as the rollout is: with the project's compiler options, on a batch of whole lane
    blocks (on a CPU with 512-bit vectors, the batch of 16 as it is, or XLA's default
    options, rounded some last bits otherwise: 3.8e-6 after 200 steps); and where the dense
    step ends within float tolerance."""
    scn, p, sim, _, traj = case
    step = sj.make_step(DEFAULT_MODEL, sim=sim)

    def run(p, scn):
        s = sj.init(scn, p, sim)
        return jax.lax.scan(lambda s, _: (step(s, p, scn), None), s, None, sim.n_steps)[0]

    end = R.jit(run)(*R.pad_to_lanes(p, scn, R.LANES))  # 64 variants, the last repeated
    end = end._replace(p=end.p[:COUNT], v=end.v[:COUNT])
    assert not np.asarray(end.near.overflow).any()
    assert (np.asarray(end.near.lists.built_t) > 0).all()  # every variant rebuilt its lists
    assert int(end.i) == sim.n_steps
    assert np.array_equal(np.asarray(end.p.real), np.asarray(traj.px[:, -1]))
    assert np.array_equal(np.asarray(end.p.imag), np.asarray(traj.py[:, -1]))
    assert np.array_equal(np.asarray(end.v.real), np.asarray(traj.vx[:, -1]))
    _, dense = dense_run
    np.testing.assert_allclose(np.asarray(end.p.real), np.asarray(dense.px[:, -1]), rtol=0,
                               atol=1e-3)
    np.testing.assert_allclose(np.asarray(end.p.imag), np.asarray(dense.py[:, -1]), rtol=0,
                               atol=1e-3)


def test_a_variants_bits_do_not_depend_on_its_batch(case):
    """A subset of the batch, in another order, gives every variant the bits it has in the
    whole batch (each variant rebuilds its lists when it needs to, not when its batch does)."""
    scn, p, sim, whole, _ = case
    idx = np.random.default_rng(7).permutation(COUNT)[:5]
    sub = jax.tree_util.tree_map(lambda x: x[idx], p)
    part, _ = sj.simulate(sub, S.take(scn, idx), DEFAULT_MODEL, sim)
    _identical(part, jax.tree_util.tree_map(lambda x: x[idx], whole))


def test_overflow_is_flagged_and_rerun_never_truncated(case, monkeypatch):
    """With a quarter of the robot slots needed, simulate finds the variants that outgrew
    them (the flag carried in the state), reruns them with the slots doubled until they fit,
    and returns the bits of a run with enough slots from the start: the capacities change no
    bit of a variant that does not outgrow them."""
    scn, p, sim, cells, _ = case
    small = dataclasses.replace(sim, capacities=dataclasses.replace(
        sim.capacities, robot_slots=max(sim.capacities.robot_slots // 4, 1)))
    seen = []
    grow = N.grow
    monkeypatch.setattr(N, "grow", lambda caps, bits, n, m: seen.append(bits)
                        or grow(caps, bits, n, m))
    rerun, _ = sj.simulate(p, scn, DEFAULT_MODEL, small)
    assert seen and all(b & N.OVERFLOW["robot_slots"] for b in seen)
    _identical(rerun, cells)


def test_the_rerun_policy_grows_what_was_outgrown_until_nothing_is_flagged(caplog):
    """neighbours.rerun_overflows, the policy of simulate and of the sweep engine, driven by a
    stand-in for the rollout: only the flagged variants are rerun, each time with the
    capacities their bits name doubled (the skin after an RK4 stage), until none is flagged;
    at the scenario's sizes it refuses."""
    caps = Capacities(8, 8, 8, 4)
    sim = SimOptions(neighbours="cells", capacities=caps, neighbour_skin=2.0)
    calls = []

    def rerun(todo, sim):
        calls.append((todo.tolist(), sim.capacities, sim.neighbour_skin))
        # variant 3 still outgrows its robot slots once; the others fit
        again = [N.OVERFLOW["robot_slots"] if i == 3 and len(calls) == 1 else 0 for i in todo]
        return np.asarray(again)

    flags = np.array([0, N.OVERFLOW["robot_slots"], 0, N.OVERFLOW["skin"], 0])
    with caplog.at_level(logging.INFO, logger="swarm_jax.neighbours"):
        assert N.rerun_overflows(flags, sim, 32, 64, rerun) == 3
    said = [r.getMessage() for r in caplog.records]  # every rerun is announced
    assert said == [
        "neighbour lists overflowed (robot_slots, skin) in 2 variant(s): rerunning them with "
        "obstacle_candidates=8, obstacle_slots=8, robot_candidates=8, robot_slots=8, skin=4 "
        "(one more program to compile)",
        "neighbour lists overflowed (robot_slots) in 1 variant(s): rerunning them with "
        "obstacle_candidates=8, obstacle_slots=8, robot_candidates=8, robot_slots=16, skin=4 "
        "(one more program to compile)"]
    assert calls == [([1, 3], Capacities(8, 8, 8, 8), 4.0),
                     ([3], Capacities(8, 8, 8, 16), 4.0)]
    assert N.rerun_overflows(np.zeros(5, int), sim, 32, 64, rerun) == 0 and len(calls) == 2
    full = dataclasses.replace(sim, capacities=Capacities(64, 64, 32, 31))
    with pytest.raises(N.CapacityError, match="overflow at their largest capacities"):
        N.rerun_overflows(np.array([N.OVERFLOW["robot_slots"]]), full, 32, 64, rerun)


def test_swarms_above_16_robots_meet_no_phantom_contact():
    """Lattice swarms of 17 and 24 robots in open space on the neighbour path (one program:
    the 17 padded to 24): the closest pair of the run is the one their states show, no
    collision, nothing to clear, as on the dense path. A padded fold over the robots once
    read min_pair_distance 0, a collision and min_obstacle_clearance -1 for every such swarm.
    (24, 40 once: both above the folds' block of 16, both padded in the folds and the 17 in
    the batch too, in a smaller program.)"""
    sim = SimOptions(n_steps=20, metric_every=1, record_every=1, neighbours="cells")
    scn = S.stack([S.from_points(np.asarray(S.lattice(n, 20.0)), [], (400.0, 0.0))
                   for n in (17, 24)])
    m, traj = sj.simulate(Params(), scn, DEFAULT_MODEL, sim)
    assert traj.px.shape == (2, 20, 24)
    for b, n in enumerate((17, 24)):
        xy = np.stack([np.concatenate([np.asarray(scn.robot_x)[b, None, :n],
                                       np.asarray(traj.px)[b, :, :n]]),
                       np.concatenate([np.asarray(scn.robot_y)[b, None, :n],
                                       np.asarray(traj.py)[b, :, :n]])], -1)  # (21, n, 2)
        d = np.linalg.norm(xy[:, :, None] - xy[:, None], axis=-1)
        closest = d[:, ~np.eye(n, dtype=bool)].min()
        assert 19.0 < closest < 20.0  # the lattice pitch, closed up a little
        assert float(m.min_pair_distance[b]) == pytest.approx(closest, rel=1e-5)
        assert int(m.collisions[b]) == 0 and float(m.min_obstacle_clearance[b]) == np.inf


def test_the_raw_rollout_reports_overflow_per_variant():
    """make_rollout's Rollout.overflow flags exactly the variants whose lists outgrow a
    capacity (here: one scene with a tight cluster of robots, one with a sparse lattice)."""
    # 4 robots (9 once): each of the tight cluster has 3 partners for 2 slots, the sparse
    # lattice's none; a smaller program for the same flags
    tight = S.from_points(np.asarray(S.lattice(4, 4.0)), [(500.0, 0.0)], (600.0, 0.0))
    loose = S.from_points(np.asarray(S.lattice(4, 60.0)), [(500.0, 0.0)], (600.0, 0.0))
    scn = S.stack([tight, loose])
    p = params(2)
    sim = SimOptions(n_steps=20, metric_every=10, neighbours="cells",
                     capacities=Capacities(8, 8, 8, 2))
    overflow = jax.jit(make_rollout(DEFAULT_MODEL, sim))(p, scn).overflow
    bits = np.asarray(overflow)
    assert bits[0] & N.OVERFLOW["robot_slots"] and bits[1] == 0


def test_rk4_and_the_literal_reading_on_the_lists():
    """RK4 evaluates the field between states: the lists allow for the step about to be taken
    (a stage beyond the skin would be flagged). The literal reading's per-obstacle rotation
    gain folds the lists twice."""
    # a forest of 100 x 100 (some 15 trees; 240 x 240 once, some 85): the trees within r_beta
    # are what the folds read, and the dense RK4 program (four stages over every pair)
    # compiled 4-5x longer among 85. Its near edge at x = 35, 15 ahead of the swarm's front:
    # at 45 the trees stayed beyond r_beta for the 60 steps, and the folds read no tree
    scn, p = scenes(2, seed=2, n=6, forest=100.0, edge=35.0), params(2)
    sim = SimOptions(n_steps=60, metric_every=10, integrator="rk4")
    dense, _ = sj.simulate(p, scn, PAPER_LITERAL, dataclasses.replace(sim, neighbours="dense"))
    cells, _ = sj.simulate(p, scn, PAPER_LITERAL, dataclasses.replace(sim, neighbours="cells"))
    assert (np.asarray(dense.min_obstacle_clearance) < 30.0).all()  # both swarms near trees
    _assert_close_to_dense(cells, dense, p)


def test_sweep_engine_reruns_overflows_whatever_the_chunking(tmp_path, monkeypatch):
    """A study on the neighbour path with lists sized too small: the engine reruns the flagged
    variants (counted in the manifest's timing) and the table is the same bits for chunks of
    5 and of 28, and equal to the dense path's within float tolerance."""
    import pandas as pd

    from swarm_jax import config as C
    from swarm_jax.sweep import Execution, collect, run_study

    # the horizon of tests/test_sweep.py's studies (TINY there): the dense study is their
    # program, read from the test run's compilation cache where one of them compiled it
    tiny = ["sweep=ci_smoke", "sim.n_steps=300", "sim.metric_every=10"]

    def study(*extra):
        return C.study(C.compose("swarm_sweep", *tiny, *extra))

    sized = N.capacities_for
    # 2 robot slots: the smoke study's second scene starts with robots that have 3 partners
    # within r_alpha + skin, so it overflows at t = 0 in every chunking, and one rerun at 3
    # (the most 4 robots can need) fits: two neighbour programs (1 slot took three: 1, 2, 3)
    monkeypatch.setattr(N, "capacities_for", lambda scn, p, skin: dataclasses.replace(
        sized(scn, p, skin), robot_slots=2))
    cells = study("sim.neighbours=cells")
    assert cells.sim.neighbours == "cells" and cells.definition["sim"]["neighbours"] == "cells"
    tables = []
    for chunk in (5, 28):
        m = run_study(cells, tmp_path / f"c{chunk}", Execution(chunk_size=chunk, progress=False),
                      log=lambda _: None)
        assert m["timing"][-1]["overflow_reruns"] > 0
        tables.append(collect(tmp_path / f"c{chunk}"))
    pd.testing.assert_frame_equal(tables[0], tables[1], check_exact=True)
    dense = study()
    assert "neighbours" not in dense.definition["sim"]  # a dense study keeps its id
    run_study(dense, tmp_path / "dense", Execution(chunk_size=28, progress=False),
              log=lambda _: None)
    d = collect(tmp_path / "dense")
    for col in ("collisions", "reached", "links_time", "formed_time"):
        assert np.array_equal(d[col].to_numpy(), tables[0][col].to_numpy(), equal_nan=True), col
    np.testing.assert_allclose(tables[0]["formation_error"], d["formation_error"], rtol=1e-4,
                               atol=1e-4, equal_nan=True)


def test_connectivity_over_slots_equals_the_dense_labels():
    """Label propagation with pointer jumping over neighbour slots against the dense
    propagation, on random graphs (chains, clusters, isolated robots, padded robots)."""
    rng = np.random.default_rng(0)
    n, lanes, K = 30, 50, 29
    # chains of links (radius 1): steps of at most 0.5 in half the lanes (connected unless
    # padded robots cut them), up to 1.7 in the others (they break at random)
    reach = np.where(np.arange(lanes) % 2, 1.2, 0.35)[None, :, None]
    xy = np.cumsum(rng.uniform(0, 1, (n, lanes, 2)) * reach, axis=0)
    adj = np.hypot(*(xy[:, None] - xy[None]).transpose(3, 0, 1, 2)) <= 1.0
    adj &= ~np.eye(n, dtype=bool)[..., None]
    rmask = rng.uniform(size=(n, lanes)) < 0.95
    j = np.argsort(~adj, axis=1, kind="stable")[:, :K].transpose(1, 0, 2)  # (K, n, lanes)
    slot_adj = np.take_along_axis(adj, j.transpose(1, 0, 2), 1).transpose(1, 0, 2)
    slot_adj &= np.take_along_axis(np.broadcast_to(rmask[None], (n, n, lanes)),
                                   j.transpose(1, 0, 2), 1).transpose(1, 0, 2)
    got = jax.jit(M._connected_near)(jnp.asarray(j, jnp.int32), jnp.asarray(slot_adj),
                                     jnp.asarray(rmask))
    want = jax.jit(M._connected)(jnp.asarray(adj), jnp.asarray(rmask))
    assert np.array_equal(np.asarray(got), np.asarray(want))
    assert 0 < np.asarray(want).sum() < lanes  # both kinds of graph occur


def test_auto_is_dense_for_the_paper_and_cells_for_large_scenes():
    p = as_arrays(Params())
    assert N.resolve(SimOptions(), sj.paper_u_trap(), p).neighbours == "dense"
    big = MP.make_map(jax.random.PRNGKey(0), MP.MapSpec(family="forest", n_robots=64))
    sim = N.resolve(SimOptions(), big, p)
    assert sim.neighbours == "cells" and sim.capacities is not None
    assert sim.capacities.robot_slots >= 8  # a lattice robot has 8 neighbours within 36


@pytest.mark.parametrize("kwargs, message", [
    (dict(neighbours="grid"), "sim.neighbours must be one of"),
    (dict(neighbour_skin=0.0), "sim.neighbour_skin must be a finite number > 0"),
    (dict(neighbour_skin=float("nan")), "sim.neighbour_skin must be a finite number > 0"),
])
def test_bad_options_are_refused(kwargs, message):
    with pytest.raises(ValueError, match=message):
        SimOptions(**kwargs)


def test_bad_capacities_and_radii_are_refused_before_compute():
    with pytest.raises(ValueError, match="sim.capacities.robot_slots must be a positive"):
        Capacities(8, 8, 8, 0)
    with pytest.raises(ValueError, match="needs sim.capacities"):
        jax.eval_shape(make_rollout(DEFAULT_MODEL, SimOptions(n_steps=10, neighbours="cells")),
                       Params(), sj.paper_u_trap())
    caps = Capacities(8, 8, 8, 3)
    big = MP.make_map(jax.random.PRNGKey(0), MP.MapSpec(family="forest", n_robots=64))
    with pytest.raises(ValueError, match="sim.capacities is None but sim.neighbours='cells'"):
        sj.init(big, Params(), SimOptions(neighbours="cells"))
    with pytest.raises(ValueError, match="state.near is None"):
        jax.eval_shape(sj.make_step(sim=SimOptions(neighbours="cells", capacities=caps)),
                       sj.init(big), Params(), big)
    with pytest.raises(ValueError, match="sim.integrator"):
        sj.make_step(integrator="rk4", sim=SimOptions())
    p = replace_flat(Params(), **{"metric.robot_radius": 20.0})
    with pytest.raises(ValueError, match="2 \\* metric.robot_radius must be <= gains.r_alpha"):
        sj.simulate(p, sj.paper_u_trap(), DEFAULT_MODEL,
                    SimOptions(n_steps=10, neighbours="cells"))
