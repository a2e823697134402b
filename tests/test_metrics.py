"""Metrics against plain references and on hand-built trajectories."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import swarm_jax as sj
from swarm_jax import metrics as M
from swarm_jax.controller import Kinematics
from swarm_jax.metrics import _connected
from swarm_jax.params import replace_flat
from swarm_jax.swarm import world


def _connected_bfs(adj: np.ndarray, active: np.ndarray) -> bool:
    """Depth-first search over the active robots only (the reference)."""
    nodes = np.flatnonzero(active)
    if len(nodes) <= 1:
        return True
    seen, stack = {nodes[0]}, [nodes[0]]
    while stack:
        i = stack.pop()
        for j in np.flatnonzero(adj[i] & active):
            if j not in seen:
                seen.add(j)
                stack.append(j)
    return len(seen) == len(nodes)


@pytest.mark.parametrize("n", [1, 2, 4, 7, 16, 33])
def test_connected_equals_graph_search(n):
    rng = np.random.default_rng(n)
    batch = 64
    density = rng.uniform(0.02, 0.6, batch)  # from scattered to dense graphs
    upper = np.triu((rng.random((batch, n, n)) < density[:, None, None]), 1)
    adj = (upper | upper.transpose(0, 2, 1)).transpose(1, 2, 0)  # (n, n, B), symmetric
    active = rng.random((n, batch)) < 0.85  # padded robots, whose links must not count
    got = np.asarray(jax.jit(_connected)(jnp.asarray(adj), jnp.asarray(active)))
    want = np.array([_connected_bfs(adj[:, :, b], active[:, b]) for b in range(batch)])
    np.testing.assert_array_equal(got, want)
    assert 0 < want.mean() < 1 or n <= 2  # both outcomes occur, so the test can fail


# ------------------------------------------------------------------------------------------
# Hand-built trajectories: a straight ejection, clockwise and counter-clockwise passes round
# an obstacle set (the paper's Figs. 6 and 8 in miniature).

DT = 0.05
SQUARE = np.array([-10 - 10j, 10 - 10j, 10 + 10j, -10 + 10j])  # four robots, side 20 = r0


def _replay(centre_path: np.ndarray, scn, params, every: int = 10, shape=None):
    """Metrics of a swarm whose formation (``SQUARE``, or ``shape``: ``(T + 1, 4)`` offsets
    from the centre at each step) follows ``centre_path`` (complex, ``(T + 1,)`` positions one
    step of ``DT`` apart), velocities by finite differences (the semi-implicit Euler update
    ``p' = p + v' dt``): the fast metrics every step, the slow ones every ``every`` steps, as
    the rollout does."""
    p = centre_path[:, None] + (SQUARE[None] if shape is None else shape)
    v = np.concatenate([np.zeros((1, 4)), np.diff(p, axis=0) / DT])
    params = jax.tree_util.tree_map(lambda x: jnp.asarray(x, jnp.float32), params)
    w = world(scn)
    ks = Kinematics(jnp.asarray(p, jnp.complex64), jnp.asarray(v, jnp.complex64))
    k0 = Kinematics(ks.p[0], ks.v[0])

    def body(ms, i):
        prev = Kinematics(ks.p[i - 1], ks.v[i - 1])
        k = Kinematics(ks.p[i], ks.v[i])
        ms = M.accumulate(ms, M.sample_step(prev, k, w), params)
        t = i.astype(jnp.float32) * DT
        slow = M.update_slow(ms, k, w, t, params, every)
        ms = jax.tree_util.tree_map(lambda a, b: jnp.where(i % every == 0, a, b), slow, ms)
        return ms, None

    ms = M.accumulate(M.init(k0, w), M.sample_step(k0, k0, w), params)
    ms, _ = jax.lax.scan(body, ms, jnp.arange(1, len(p)))
    k_end = Kinematics(ks.p[-1], ks.v[-1])
    out = M.finalize(ms, k_end, w, params, (len(p) - 1) // every, scn.is_trap)
    return {k: np.asarray(x).item() for k, x in vars(out).items()}


def _path(kind: str, speed: float = 3.0, radius: float = 40.0) -> np.ndarray:
    """Centre path from (-150, 0) to (150, 0) at ``speed``: straight, or round the origin on
    the upper (``cw``) or lower (``ccw``) half of a circle of ``radius``."""
    pieces = [np.linspace(-150, -radius, int(round((150 - radius) / speed / DT)) + 1) + 0j]
    if kind in ("cw", "ccw"):
        n = int(round(np.pi * radius / speed / DT))
        a = np.linspace(np.pi, 0, n + 1)[1:]
        pieces.append(radius * np.exp(1j * (a if kind == "cw" else -a)))
    else:
        pieces.append(np.linspace(-radius, radius, int(round(2 * radius / speed / DT)) + 1)[1:]
                      + 0j)
    pieces.append(np.linspace(radius, 150, int(round((150 - radius) / speed / DT)) + 1)[1:]
                  + 0j)
    path = np.concatenate(pieces)
    return path[: len(path) // 10 * 10 + 1]  # a whole number of slow samples


@pytest.fixture(scope="module")
def ring():
    """Obstacles on a small ring round the origin, target at (150, 0), clockwise field."""
    obstacles = [(5 * np.cos(a), 5 * np.sin(a)) for a in np.linspace(0, 2 * np.pi, 6)[:-1]]
    return sj.from_points(SQUARE.view(float).reshape(-1, 2) - (150, 0), obstacles, (150, 0),
                          is_trap=True)


# unlimited (limits=none): the hand-built paths are judged by the metrics alone
PARAMS = replace_flat(sj.Params(), **{"gains.r_alpha": 25.0, "sim.dt": DT,
                                      "sim.v_max": np.inf, "sim.u_max": np.inf})


def test_clockwise_and_counter_clockwise_passes(ring):
    cw = _replay(_path("cw"), ring, PARAMS)
    ccw = _replay(_path("ccw"), ring, PARAMS)
    # half a turn round the obstacles' centre, clockwise (negative) over the top
    assert cw["swept_angle"] == pytest.approx(-180.0, abs=8.0)
    assert ccw["swept_angle"] == pytest.approx(180.0, abs=8.0)
    assert (cw["passed_side"], ccw["passed_side"]) == (1.0, -1.0)  # left / right of the way
    # the first large turn: to the left into the upper arc, to the right into the lower one
    assert (cw["first_turn_direction"], ccw["first_turn_direction"]) == (1.0, -1.0)
    enter = (150 - 40) / 3.0  # the arc starts after 36.7 s of straight travel
    assert enter < cw["first_turn_time"] < enter + 10  # 45 degrees into the arc: 10.5 s more
    for m in (cw, ccw):
        assert m["reached"] and m["success"] and m["collisions"] == 0
        assert m["max_speed"] == pytest.approx(3.0, rel=1e-3)
        # the hand-built path turns by 90 degrees in one step where it joins the half circle:
        # |dv| = 3 sqrt(2) over one step
        assert m["max_accel"] == pytest.approx(3.0 * np.sqrt(2) / DT, rel=0.02)
        assert m["overspeed_time"] == 0 and not m["implausible"] and m["within_limits"]
        assert m["links_time"] == pytest.approx(0.5) and m["formed_time"] == pytest.approx(0.5)
        assert m["formation_error"] == pytest.approx(0.0, abs=1e-3)
        assert m["formation_error_max"] == pytest.approx(0.0, abs=1e-3)
        # a square of side r0 < r_alpha from the first sample: never broken on the way
        assert m["connectivity_after_formed"] == 1.0
        # neither pass moves towards the figure's left (-x), and both end (115 s) before the
        # motion direction's time (120 s): not sampled
        assert np.isnan(m["first_leftward_time"]) and np.isnan(m["motion_direction"])


def test_straight_ejection_is_flagged(ring):
    """Shot out of the trap at 16 times the cruise speed: it 'escapes', but is implausible,
    over the limits of a limited run, and made no turn round the obstacles."""
    path = _path("straight", speed=50.0)
    m = _replay(path, ring, PARAMS)
    cruise = float(PARAMS.gains.k_tp / PARAMS.gains.k_tv)
    assert m["max_speed"] == pytest.approx(50.0, rel=1e-3) and m["implausible"]
    assert m["overspeed_time"] == pytest.approx((len(path) - 2) * DT, abs=2 * DT)
    assert m["max_speed"] > M.cruise_speed(PARAMS) * 10 > 10 * cruise - 1e-3
    assert m["reached"] and m["within_limits"] and m["success"]  # unlimited: only flagged
    limited = _replay(path, ring, replace_flat(PARAMS, **{"sim.v_max": 6.0}))
    assert not limited["within_limits"] and not limited["success"] and limited["reached"]
    assert abs(m["swept_angle"]) < 1.0  # straight through the centre: no turn round it
    assert np.isnan(m["first_turn_time"]) and np.isnan(m["first_turn_direction"])


# ------------------------------------------------------------------------------------------
# The metrics over neighbour slots (sample_near, update_slow_near) against the dense ones, on
# the same states: every robot count from 0 to 70 in one program (robot masks), contacts and
# all. 70 robots span the padding boundaries of the folds over robots (blocks of 16) and of
# the rebuilds (blocks of 64); counting the active robots from either end of the array puts
# them in the padded last blocks too.

N_ARRAY, N_STEPS, EVERY, SKIN = 70, 12, 3, 6.0


def _scripted_states(rng):
    """``(p, v)``, complex ``(N_STEPS + 1, 70)``: a lattice swarm (pitch 19.5, every lattice
    neighbour linked) in a small random walk, with robot 18 brought 1.5 beside robot 17 at
    steps 2-4 and 8-9 (two contact episodes), robot 33 wandering wide (its links come and go)
    and robot 45 brought 0.5 from an obstacle (2 from its lattice place) at steps 6 and 11
    (two more)."""
    from swarm_jax.scenarios import lattice

    base = np.asarray(lattice(N_ARRAY, 19.5))
    walk = rng.normal(0.0, 0.05, (N_STEPS + 1, N_ARRAY, 2))
    walk[:, 33] *= 40.0
    pos = base[None] + np.cumsum(walk, axis=0)
    for t in (2, 3, 4, 8, 9):
        pos[t, 18] = pos[t, 17] + (1.5, 0.0)
    for t in (6, 11):
        pos[t, 45] = base[45] + (1.5, 0.0)
    p = pos[..., 0] + 1j * pos[..., 1]
    v = np.concatenate([np.zeros((1, N_ARRAY)), np.diff(p, axis=0) / DT])
    return base, p, v


def _masked_batch(base):
    """The scenario once per robot count: the first ``b`` robots active (``b = 0 .. 70``,
    ``b = 0`` an empty swarm, as a padded batch entry may be), then the last ``b``
    (``b = 1 .. 70``). Obstacles: one 2 from robot 45's place (contacts), a few within
    ``r_beta`` of the swarm's edge, one far away. The target sits on robot 0: the smallest
    swarms reach it."""
    import dataclasses

    trees = [base[45] + (2.0, 0.0), (base[:, 0].max() + 25.0, 0.0),
             (base[:, 0].max() + 22.0, 30.0), (base[:, 0].min() - 28.0, -10.0), (900.0, 900.0)]
    one = sj.from_points(base, trees, tuple(base[0]), is_trap=True)
    counts = np.arange(N_ARRAY)
    first = counts[None] < np.arange(N_ARRAY + 1)[:, None]
    last = counts[None] >= N_ARRAY - np.arange(1, N_ARRAY + 1)[:, None]
    mask = np.concatenate([first, last])
    scn = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(x, (len(mask),) + x.shape), one)
    return dataclasses.replace(scn, robot_mask=jnp.asarray(mask))


def _metrics_over_states(p, v, scn, params, caps=None):
    """Every metric of the scripted states, as the rollout reduces them (the fast metrics every
    step, one step late; the slow ones every ``EVERY`` steps): over every pair (``caps=None``,
    :func:`metrics.sample_step`, :func:`metrics.update_slow`), or over the neighbour slots
    (:func:`metrics.sample_near`, :func:`metrics.update_slow_near`, the lists refreshed as the
    states move). Returns ``(metrics as numpy, overflow bits or None)``."""
    from swarm_jax import neighbours as N

    w = world(scn)
    batch = scn.robot_x.shape[0]
    ks = Kinematics(jnp.asarray(np.repeat(p[:, :, None], batch, 2), jnp.complex64),
                    jnp.asarray(np.repeat(v[:, :, None], batch, 2), jnp.complex64))

    def run(ks, w, params):
        k0 = Kinematics(ks.p[0], ks.v[0])
        near = None if caps is None else N.init(k0, w, params, caps, SKIN)

        def sample(prev, k, near, t):
            if caps is None:
                return M.sample_step(prev, k, w), near
            near = N.refresh(near, k, w, t, params, caps, SKIN)
            return M.sample_near(prev, k, w, N.obstacle_slots(near, t),
                                 N.robot_slots(near, k, w), params), near

        def slow(ms, k, near, t):
            if caps is None:
                return M.update_slow(ms, k, w, t, params, EVERY)
            return M.update_slow_near(ms, k, w, t, params, EVERY, N.obstacle_slots(near, t),
                                      near.lists.obstacle, N.robot_slots(near, k, w))

        ms = M.init(k0, w, None if caps is None else caps.robot_slots)
        s, near = sample(k0, k0, near, jnp.float32(0.0))
        ms = M.accumulate(ms, s, params)

        def body(carry, i):
            ms, near = carry
            prev, k = Kinematics(ks.p[i - 1], ks.v[i - 1]), Kinematics(ks.p[i], ks.v[i])
            t = i.astype(jnp.float32) * DT
            s, near = sample(prev, k, near, t)
            ms = M.accumulate(ms, s, params)
            ms = jax.lax.cond(i % EVERY == 0, lambda: slow(ms, k, near, t), lambda: ms)
            return (ms, near), None

        (ms, near), _ = jax.lax.scan(body, (ms, near), jnp.arange(1, N_STEPS + 1))
        out = M.finalize(ms, Kinematics(ks.p[-1], ks.v[-1]), w, params, N_STEPS // EVERY,
                         scn.is_trap)
        return out, (None if near is None else near.overflow)

    out, overflow = jax.jit(run)(ks, w, params)
    return {k: np.asarray(x) for k, x in vars(out).items()}, overflow


@pytest.fixture(scope="module")
def over_states():
    """The scripted states' metrics over every pair and over the slots."""
    from swarm_jax import pairwise
    from swarm_jax.params import Capacities

    base, p, v = _scripted_states(np.random.default_rng(18))
    scn = _masked_batch(base)
    params = jax.tree_util.tree_map(
        lambda x: jnp.broadcast_to(jnp.asarray(x, jnp.float32), scn.is_trap.shape),
        replace_flat(sj.Params(), **{"sim.dt": DT, "sim.v_max": np.inf, "sim.u_max": np.inf,
                                     "metric.settle_time": 0.1}))
    # the slot axes are not multiples of 16 either (their folds pad too)
    caps = Capacities(obstacle_candidates=5, obstacle_slots=5, robot_candidates=40,
                      robot_slots=20)
    cells, overflow = _metrics_over_states(p, v, scn, params, caps)
    # the reference folds in blocks of 4 (pairwise.BLOCK while its program is traced): the
    # grouping of its sums changes, nothing else, and its program compiles in seconds where
    # 70 x 70 pairs unrolled in blocks of 16 take half a minute
    block, pairwise.BLOCK = pairwise.BLOCK, 4
    try:
        dense, _ = _metrics_over_states(p, v, scn, params)
    finally:
        pairwise.BLOCK = block
    return scn, params, dense, cells, np.asarray(overflow)


EXACT = ("reached", "success", "escaped", "time_to_target", "links_time", "formed_time",
         "connectivity", "connectivity_after_formed", "collisions", "stalled", "within_limits",
         "implausible", "nonfinite", "passed_side", "first_turn_time", "first_turn_direction",
         "first_leftward_time")
CLOSE = ("formation_error", "formation_error_max", "shape_distortion", "swept_angle",
         "path_length", "max_speed", "max_accel", "overspeed_time", "final_distance",
         "motion_direction")
WITHIN_RANGE = {"min_pair_distance": "gains.r_alpha", "min_obstacle_clearance": "gains.r_beta"}


def test_metrics_over_slots_equal_the_dense_ones_at_every_robot_count(over_states):
    """0 to 70 active robots, counted from either end of a 70-robot array: counts, outcomes,
    the link graph and the minima within range are the dense path's numbers exactly (a
    padded fold once took zeros for robots: every swarm above 16 robots met a phantom
    contact at distance 0), sums equal within float tolerance."""
    scn, params, dense, cells, overflow = over_states
    assert not overflow.any()
    assert set(dense) == set(EXACT) | set(WITHIN_RANGE) | set(CLOSE)
    for k in EXACT:
        assert np.array_equal(dense[k], cells[k], equal_nan=dense[k].dtype.kind == "f"), k
    for k, radius in WITHIN_RANGE.items():
        limit = float(np.asarray(params.gains.r_alpha if radius == "gains.r_alpha"
                                 else params.gains.r_beta)[0])
        clear = 0.0 if k == "min_pair_distance" else float(params.metric.robot_radius[0])
        d = dense[k] + clear  # the distance of the closest pair
        sure = np.abs(d - limit) > 1e-4 * limit  # off the range's edge (rounding there)
        want = np.where(d <= limit, dense[k], np.inf)
        assert np.array_equal(cells[k][sure], want[sure]), k
        assert sure.mean() > 0.9, k
    for k in CLOSE:
        np.testing.assert_allclose(cells[k], dense[k], rtol=1e-5, atol=1e-4, equal_nan=True,
                                   err_msg=k)
    # the cases are there: contacts and none, links, swarms that reach the target and escape
    count = np.asarray(scn.robot_mask).sum(1)
    first = np.arange(len(count)) <= N_ARRAY
    episodes = np.select([count >= 46, count >= 19], [4, 2], 0)  # 17-18 twice, 45 twice
    assert np.array_equal(dense["collisions"][first], episodes[first])
    assert np.isfinite(dense["min_pair_distance"][count >= 2]).all()
    assert (dense["min_pair_distance"][first & (count >= 19)] < 2.0).all()  # 17 and 18
    assert np.isfinite(dense["formed_time"]).any() and np.isfinite(dense["shape_distortion"]).any()
    assert 0 < dense["connectivity"][count >= 34].min() < 1  # robot 33 breaks and makes links
    assert dense["escaped"][first & (count == 1)].all() and not dense["reached"][count > 2].any()


def test_a_swarm_without_robots_reaches_nothing(over_states):
    """The batch entry with no active robot: no reach, success, escape, formation or stall
    ('every active robot at the target' holds vacuously for it), on both paths."""
    scn, _, dense, cells, _ = over_states
    empty = np.flatnonzero(~np.asarray(scn.robot_mask).any(1))
    assert list(empty) == [0]
    for m in (dense, cells):
        assert not m["reached"][0] and not m["success"][0] and m["escaped"][0] == 0.0
        assert not m["stalled"][0] and m["connectivity"][0] == 0.0
        for k in ("time_to_target", "formed_time", "links_time", "final_distance",
                  "formation_error", "connectivity_after_formed"):
            assert np.isnan(m[k][0]), k
        assert m["collisions"][0] == 0 and m["min_pair_distance"][0] == np.inf


def _polyline(points, speed: float = 3.0) -> np.ndarray:
    """Centre path through ``points`` (complex) at ``speed``, one step of ``DT`` apart, each
    segment a whole number of steps (so every corner is a step)."""
    pieces = [np.array([points[0]])]
    for a, b in zip(points[:-1], points[1:], strict=True):
        n = int(round(abs(b - a) / speed / DT))
        pieces.append(a + (b - a) * np.arange(1, n + 1) / n)
    return np.concatenate(pieces)


def test_left_of_the_figure_and_left_turn_are_two_readings(ring):
    """Fig. 8 in miniature: east, a right turn to the south at 30 s, then west (the figure's
    left, -x) from 50 s. The heading turns clockwise first (``first_turn_direction = -1``, the
    first reading of 'towards the left'), and the motion points to the figure's left from the
    first sample after 50 s (the second reading)."""
    path = _polyline([-150, -60, -60 - 60j, -120 - 60j, -120 - 120j, 150 - 120j, 150])
    params = replace_flat(PARAMS, **{"metric.direction_time": 60.0})
    m = _replay(path, ring, params)
    assert m["first_turn_direction"] == -1.0  # south off the eastward way: a right turn
    assert m["first_turn_time"] == pytest.approx(30.5)  # the first sample after the corner
    assert m["first_leftward_time"] == pytest.approx(50.5)
    assert abs(m["motion_direction"]) == pytest.approx(180.0, abs=1e-3)  # due west at 60 s
    # east, then 150 degrees (30 off -x) from the corner at 16.65 s, then back east
    diag = _polyline([-150, -100, -100 + 60 * np.exp(1j * np.deg2rad(150)), 150])
    d = _replay(diag, ring, replace_flat(PARAMS, **{"metric.direction_time": 20.0}))
    assert d["motion_direction"] == pytest.approx(150.0, abs=1e-3)
    assert d["first_leftward_time"] == pytest.approx(17.0)  # the first sample after it
    narrow = _replay(diag, ring, replace_flat(PARAMS, **{"metric.left_cone": 25.0}))
    assert np.isnan(narrow["first_leftward_time"])  # 30 degrees off -x: outside a 25 cone


def test_connectivity_after_formation(ring):
    """A square of side 30 (> r_alpha = 25: no link) closes to side 20 at 10 s (formed), one
    robot is pulled out of it from 40 s to 50 s, and again after the target is reached: the
    connectivity after formation counts the samples from formation to reaching only, against
    a plain reference (graph search on the sampled positions)."""
    path = np.concatenate([_polyline([-150, 150]), np.full(400, 150 + 0j)])  # 100 s + 20 s
    steps = np.arange(len(path))
    shape = np.where((steps < 200)[:, None], 1.5 * SQUARE, SQUARE)
    out = ((steps >= 800) & (steps < 1000)) | (steps >= 2100)
    shape = shape + np.where(out[:, None], np.array([-20 - 20j, 0, 0, 0]), 0)
    params = replace_flat(PARAMS, **{"metric.direction_time": 110.0})
    m = _replay(path, ring, params, shape=shape)
    # the reference, sample by sample (every 10 steps from step 10)
    p = path[:, None] + shape
    at = steps[10::10]
    d = np.abs(p[at, :, None] - p[at, None, :])
    connected = np.array([_connected_bfs((di <= 25.0) & ~np.eye(4, dtype=bool),
                                         np.ones(4, bool)) for di in d])
    reached = np.all(np.abs(p[at] - 150) <= 25.0, axis=1)
    i_formed, i_reach = np.argmax(connected), np.argmax(reached)
    want = connected[i_formed:i_reach + 1].mean()
    assert m["formed_time"] == pytest.approx(10.0) and m["time_to_target"] == pytest.approx(96.0)
    assert (i_formed, i_reach) == (19, 191)  # samples at 10.0 s and 96.0 s
    assert m["connectivity_after_formed"] == pytest.approx(want, rel=1e-6)
    assert want == pytest.approx(153 / 173)  # 20 samples broken of the 173 on the way
    assert m["connectivity"] == pytest.approx(connected.mean(), rel=1e-6)  # the whole run
    assert m["connectivity"] == pytest.approx(170 / 240)  # broken after reaching too
    assert np.isnan(m["motion_direction"])  # at rest on the target at 110 s
    never = _replay(path, ring, params, shape=np.broadcast_to(1.5 * SQUARE, shape.shape))
    assert np.isnan(never["formed_time"]) and np.isnan(never["connectivity_after_formed"])
