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
