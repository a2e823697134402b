"""Metrics reduced inside the rollout's scan: O(batch) memory whatever the number of steps.

Definitions (``docs/metrics.md`` has the long form, with the paper's figure each one reads):

Outcome

* ``reached``: at some sample every active robot is within ``goal_radius`` of the target;
  ``time_to_target`` is the first such time (NaN if never). A swarm with no active robot (a
  padded batch entry) reaches, forms and stalls nothing.
* ``success``: reached, no collision, a finite state and ``within_limits``: what a sweep counts
  as an escape. ``escaped``: ``success`` as 1.0/0.0 for trap scenarios (``is_trap``), NaN
  elsewhere.
* ``stalled``: every robot slower than ``stall_speed`` for ``stall_time`` in a row, away from the
  target. ``final_distance``: centroid distance to the target at the end (a smooth objective).
* ``nonfinite``: the state stopped being finite; the variant is frozen at its last finite state.

Formation (Figs. 6-7)

* ``links_time``: first time any two active robots are linked (eq. 22, ``d <= r_alpha``).
* ``formed_time``: first time the link graph over the active robots is connected.
* ``formation_error``: RMS over linked pairs of ``d_ij - r0``, over every sample after
  ``formed_time`` (NaN if it never formed); ``formation_error_max``: the worst sample's RMS after
  ``formed_time`` (Fig. 7's "kept constant").
* ``shape_distortion``: RMS of ``d_ij(t) - d_ij(t_ref)`` over the pairs linked at
  ``t_ref = formed_time + settle_time``, for t after t_ref. ``connectivity``: fraction of
  samples in which the link graph is connected. ``connectivity_after_formed``: the same
  fraction over the samples from ``formed_time`` to ``time_to_target`` (to the end if never
  reached): how long a formation, once made, stays whole on the way (NaN if never formed).

Safety, every step

* ``min_pair_distance``; ``collisions``: contact episodes (a step with some robot-robot
  ``d < 2 robot_radius`` or robot-obstacle ``d < robot_radius + obstacle_radius``, after a step
  with none); ``min_obstacle_clearance``: min of ``d - robot_radius - obstacle_radius``.
* ``path_length``: mean over active robots of the distance travelled.

Physics: an escape or an ejection (the paper's "limited velocity"), every step

* ``max_speed``: the largest robot speed ``|v_i|``; ``max_accel``: the largest acceleration
  as applied, ``|v_i(t + dt) - v_i(t)| / dt`` (after the input and velocity limits, so both
  integrators measure the same thing).
* ``overspeed_time``: time during which some robot is faster than ``overspeed_factor`` times
  the cruise speed ``k_tp / k_tv`` (the terminal speed of eqs. 9-10 far from the target).
* ``within_limits``: ``max_speed <= v_max`` and ``max_accel <= u_max`` (``sim``; relative
  tolerance ``limit_tolerance`` for the rounding of the clamps). ``implausible``:
  ``max_speed > implausible_factor`` times the cruise speed, a state no robot of this kind
  reaches (flagged so that unlimited sweeps can leave it out).

How the swarm went round (Figs. 6 and 8), sampled every ``metric_every`` steps

* ``swept_angle`` (degrees, counter-clockwise positive): the angle swept by the centroid about
  the centre of the obstacles sensed so far (by any robot, eq. 12); negative is clockwise.
* ``passed_side``: which side of that centre the centroid was on when it first drew level with
  it, along the line from its start to the target: +1 left, -1 right, NaN if never.
* ``first_turn_time`` / ``first_turn_direction``: the first time the centroid's heading is more
  than ``turn_angle`` degrees off the start-to-target direction (moving faster than
  ``stall_speed``), and the side of that turn: +1 left (counter-clockwise), -1 right.
* In the figure's frame (Fig. 8's "towards the left" read as the figure's left, -x):
  ``first_leftward_time``, the first time the centroid moves within ``left_cone`` degrees of
  -x (faster than ``stall_speed``); ``motion_direction``, the direction of the centroid's
  velocity (degrees from +x, counter-clockwise, in ``(-180, 180]``) at the first sample at or
  after ``direction_time`` (NaN if it is slower than ``stall_speed`` then).

Every reduction over robots, pairs or obstacles is a fold in index order
(:mod:`swarm_jax.pairwise`), so a variant's metrics are the same bits whatever batch it runs in.
Square roots and angles use the double ``where``, so derivatives stay finite at coincidences.

On the neighbour path (:mod:`swarm_jax.neighbours`) the pairs come from the neighbour lists
(:func:`sample_near`, :func:`update_slow_near`): O(N K) per step and per sample instead of
O(N M + N^2). What that changes:

* ``min_pair_distance`` and ``min_obstacle_clearance`` are exact when the closest pair came
  within ``r_alpha`` (robot-robot) or ``r_beta`` (robot-obstacle) at some step, which covers
  every contact (the drivers refuse radii for which it would not); otherwise the lists do not
  see the closest pair and the minimum reads ``inf``, as with no obstacle at all.
* Sums over pairs (``formation_error``, ``shape_distortion``) run in the lists' order: equal to
  the dense path within float tolerance. Counts, the link graph, ``sensed`` and the minima that
  are exact are the same numbers.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from swarm_jax import fields as F
from swarm_jax.controller import Kinematics, Slots, World
from swarm_jax.neighbours import take
from swarm_jax.pairwise import fold, fold_pairs, ordered
from swarm_jax.params import Params

_TINY = 1e-12


def safe_sqrt(x: jax.Array) -> jax.Array:
    """``sqrt(x)``, 0 with a zero derivative for ``x <= 1e-12`` (double ``where``)."""
    ok = x > _TINY
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, x, 1.0)), 0.0)


def safe_angle(z: jax.Array) -> jax.Array:
    """``arg z`` in ``(-pi, pi]``, 0 with a zero derivative at ``z = 0``."""
    ok = (z.real * z.real + z.imag * z.imag) > _TINY
    z = jnp.where(ok, z, 1.0)
    return jnp.where(ok, jnp.arctan2(z.imag, z.real), 0.0)


class MetricState(NamedTuple):
    """Running accumulators, each ``(*B)`` except ``ref_d``, ``ref_link`` ``(n, n, *B)`` and
    ``sensed`` ``(m, *B)``. The *fast* ones are updated every step, the *slow* ones every
    ``metric_every`` steps. On the neighbour path ``ref_d`` and ``ref_link`` are
    ``(K, n, *B)``: the reference links of each robot as slots, ``ref_link`` the partner's
    index (int32, -1 for none)."""

    # fast
    min_pair: jax.Array
    min_clear: jax.Array
    in_contact: jax.Array
    collisions: jax.Array
    path: jax.Array
    max_speed: jax.Array
    max_accel: jax.Array
    overspeed_time: jax.Array
    # slow
    t_reach: jax.Array
    links_t: jax.Array
    formed_t: jax.Array
    ref_set: jax.Array
    ref_d: jax.Array
    ref_link: jax.Array
    fe_sum: jax.Array
    fe_cnt: jax.Array
    fe_max: jax.Array
    sd_sum: jax.Array
    sd_cnt: jax.Array
    conn_samples: jax.Array
    stall_run: jax.Array
    stall_max: jax.Array
    start: jax.Array  # complex: the centroid at t = 0
    goal_dir: jax.Array  # complex unit vector: start -> target at t = 0
    centroid: jax.Array  # complex: the centroid at the previous sample
    sensed: jax.Array  # (m, *B): obstacle sensed by some robot so far
    swept: jax.Array
    side: jax.Array
    turn_t: jax.Array
    turn_dir: jax.Array
    fc_conn: jax.Array  # connected samples from formed_t to t_reach
    fc_cnt: jax.Array  # samples from formed_t to t_reach
    left_t: jax.Array
    direction: jax.Array  # degrees; inf till direction_time is sampled
    nonfinite: jax.Array


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Metrics:
    """Per-variant results, each ``(*B)``."""

    reached: jax.Array
    success: jax.Array
    time_to_target: jax.Array
    escaped: jax.Array
    links_time: jax.Array
    formed_time: jax.Array
    formation_error: jax.Array
    formation_error_max: jax.Array
    shape_distortion: jax.Array
    connectivity: jax.Array
    connectivity_after_formed: jax.Array
    min_pair_distance: jax.Array
    collisions: jax.Array
    min_obstacle_clearance: jax.Array
    path_length: jax.Array
    max_speed: jax.Array
    max_accel: jax.Array
    overspeed_time: jax.Array
    within_limits: jax.Array
    implausible: jax.Array
    swept_angle: jax.Array
    passed_side: jax.Array
    first_turn_time: jax.Array
    first_turn_direction: jax.Array
    first_leftward_time: jax.Array
    motion_direction: jax.Array
    stalled: jax.Array
    final_distance: jax.Array
    nonfinite: jax.Array


METRIC_NAMES: tuple[str, ...] = tuple(f.name for f in fields(Metrics))


def robot_mean(z: jax.Array, rmask: jax.Array) -> jax.Array:
    """Mean of ``z`` (``(n, *B)``) over the active robots, in robot order: ``(*B)``."""
    return ordered(jnp.where(rmask, z, 0.0)) / jnp.maximum(rmask.sum(0), 1)


def _unit(z: jax.Array) -> jax.Array:
    r = safe_sqrt(z.real * z.real + z.imag * z.imag)
    return jnp.where(r > 0, z / jnp.where(r > 0, r, 1.0), 0.0)


def init(k: Kinematics, w: World, ref_slots: int | None = None) -> MetricState:
    """Accumulators at ``t = 0`` for the state ``k`` in the world ``w`` (robots-first).
    ``ref_slots``: the neighbour path's robot slots (the reference links are kept as slots)."""
    n, m = k.p.shape[0], w.ox.shape[0]
    batch, dtype = k.p.shape[1:], k.p.real.dtype
    if ref_slots is None:
        ref_d = jnp.zeros((n, n) + batch, dtype)
        ref_link = jnp.zeros((n, n) + batch, bool)
    else:
        ref_d = jnp.zeros((ref_slots, n) + batch, dtype)
        ref_link = jnp.full((ref_slots, n) + batch, -1, jnp.int32)
    inf = jnp.full(batch, jnp.inf, dtype)
    nan = jnp.full(batch, jnp.nan, dtype)
    zero = jnp.zeros(batch, dtype)
    false = jnp.zeros(batch, bool)
    c0 = robot_mean(k.p, w.rmask)
    return MetricState(
        min_pair=inf, min_clear=inf, in_contact=false,
        collisions=jnp.zeros(batch, jnp.int32), path=zero, max_speed=zero, max_accel=zero,
        overspeed_time=zero,
        t_reach=inf, links_t=inf, formed_t=inf, ref_set=false,
        ref_d=ref_d, ref_link=ref_link,
        fe_sum=zero, fe_cnt=zero, fe_max=jnp.full(batch, -jnp.inf, dtype), sd_sum=zero,
        sd_cnt=zero, conn_samples=zero, stall_run=zero, stall_max=zero,
        start=c0, goal_dir=_unit(lax.complex(w.tx, w.ty) - c0), centroid=c0,
        sensed=jnp.zeros((m,) + batch, bool), swept=zero, side=nan, turn_t=inf, turn_dir=nan,
        fc_conn=zero, fc_cnt=zero, left_t=inf, direction=inf, nonfinite=false,
    )


def cruise_speed(p: Params) -> jax.Array:
    """Terminal speed of the target term far from the target, ``k_tp / k_tv`` (eqs. 9-10)."""
    return p.gains.k_tp / p.gains.k_tv


class StepSample(NamedTuple):
    """What one step contributes to the fast metrics, each ``(*B)``: the smallest squared
    robot-robot and robot-obstacle distances, the mean step length, the largest squared speed
    and velocity change of any robot."""

    pair_r2: jax.Array
    obst_r2: jax.Array
    step: jax.Array
    speed2: jax.Array
    dv2: jax.Array


def no_sample(batch: tuple[int, ...], dtype) -> StepSample:
    """The sample that changes no accumulator (what the rollout holds before its first step)."""
    inf = jnp.full(batch, jnp.inf, dtype)
    zero = jnp.zeros(batch, dtype)
    return StepSample(inf, inf, zero, zero, zero)


def sample_step(prev: Kinematics, k: Kinematics, w: World) -> StepSample:
    """The fast metrics' view of the step from ``prev`` to ``k`` (robots-first ``(n, *B)``;
    ``prev = k`` at the start), in the world ``w``.

    Each field is one fold over rows of the state, robots outside: one fused loop over the
    batch, written to memory once. The rollout carries the sample to the next step, where
    :func:`accumulate` reads it: a value computed in the same step would be re-derived by
    XLA:CPU inside every accumulator that uses it (the collision count, the minima, ...).
    """
    # The masks are selects of their own, applied one after the other, and the robot indices
    # host constants (i < j decided while tracing), not one select on ``i < j & mi & mj``:
    # the masks do not change inside the scan, and XLA's loop-invariant code motion hoisted
    # each pair's combined mask out of the loop as a kernel of its own. The same bits in
    # fewer kernels (when this was changed: 158 against 217 in the paper's scene, 283 against
    # 544 at 9 robots among 48 obstacles, 213 against 1 045 at 16 among 24) and a faster
    # compile (``python -m benchmarks.compile_time``).
    robots = (np.arange(k.p.shape[0]), k.px, k.py, w.rmask)
    return StepSample(
        pair_r2=fold_pairs(lambda i, xi, yi, mi, j, xj, yj, mj:
                           _r2_masked((i < j, mi, mj), xi - xj, yi - yj), robots, robots,
                           jnp.minimum),
        obst_r2=fold_pairs(lambda xi, yi, mi, ox, oy, om: _r2_masked((mi, om), xi - ox, yi - oy),
                           robots[1:], (w.ox, w.oy, w.omask), jnp.minimum),
        **_robot_sample(prev, k, w),
    )


def _r2(active, dx, dy):
    return jnp.where(active, dx * dx + dy * dy, jnp.inf)


def _r2_masked(masks, dx, dy):
    """``_r2(m_0 & m_1 & ..., dx, dy)`` as one select per mask (the same values)."""
    out = dx * dx + dy * dy
    for m in reversed(masks):
        out = jnp.where(m, out, jnp.inf)
    return out


def _robot_sample(prev: Kinematics, k: Kinematics, w: World) -> dict:
    """The per-robot fields of a :class:`StepSample`: step length, speed, velocity change."""

    def norm2(z, mi):
        return jnp.where(mi, z.real * z.real + z.imag * z.imag, 0.0)

    n_active = jnp.maximum(w.rmask.sum(0), 1)
    return dict(
        step=fold(lambda z, mi: safe_sqrt(norm2(z, mi)), (k.p - prev.p, w.rmask)) / n_active,
        speed2=fold(norm2, (k.v, w.rmask), jnp.maximum),
        dv2=fold(norm2, (k.v - prev.v, w.rmask), jnp.maximum),
    )


def sample_near(prev: Kinematics, k: Kinematics, w: World, obstacles: Slots, robots: Slots,
                p: Params) -> StepSample:
    """:func:`sample_step` over the neighbour lists (:mod:`swarm_jax.neighbours`):
    ``obstacles`` and ``robots`` are each robot's slots in the state ``k`` at the time of
    ``w``. The minima are kept where they are at most ``r_beta`` (``r_alpha``) away, where the
    lists hold every pair; beyond, ``inf``."""
    ox, oy, _, _, om, _ = obstacles.others
    _, xj, yj, _, _, mj = robots.others
    per_robot = lambda others, term: fold(term, others, jnp.minimum)  # noqa: E731
    pair = ordered(per_robot((xj, yj, mj), lambda xj, yj, mj:
                             _r2(w.rmask & mj, k.px - xj, k.py - yj)), jnp.minimum)
    obst = ordered(per_robot((ox, oy, om), lambda ox, oy, om:
                             _r2(w.rmask & om, k.px - ox, k.py - oy)), jnp.minimum)
    g = p.gains
    return StepSample(
        pair_r2=jnp.where(pair <= g.r_alpha * g.r_alpha, pair, jnp.inf),
        obst_r2=jnp.where(obst <= g.r_beta * g.r_beta, obst, jnp.inf),
        **_robot_sample(prev, k, w),
    )


def accumulate(ms: MetricState, s: StepSample, p: Params) -> MetricState:
    """Fold one :class:`StepSample` into the fast accumulators: minima, contact episodes, path,
    peak speed and acceleration, time over speed. NaN-tolerant (``fmin``), frozen once
    ``nonfinite``."""
    mp, dt = p.metric, p.sim.dt
    step_pair = safe_sqrt(s.pair_r2)
    step_clear = safe_sqrt(s.obst_r2) - mp.robot_radius - mp.obstacle_radius
    contact = (step_pair < 2 * mp.robot_radius) | (step_clear < 0)
    speed = safe_sqrt(s.speed2)
    accel = safe_sqrt(s.dv2) / dt
    fast = speed > mp.overspeed_factor * cruise_speed(p)
    live = ~ms.nonfinite
    return ms._replace(
        min_pair=jnp.where(live, jnp.fmin(ms.min_pair, step_pair), ms.min_pair),
        min_clear=jnp.where(live, jnp.fmin(ms.min_clear, step_clear), ms.min_clear),
        in_contact=contact,
        collisions=ms.collisions + (live & contact & ~ms.in_contact).astype(jnp.int32),
        path=ms.path + jnp.where(live & jnp.isfinite(s.step), s.step, 0.0),
        max_speed=jnp.where(live, jnp.fmax(ms.max_speed, speed), ms.max_speed),
        max_accel=jnp.where(live, jnp.fmax(ms.max_accel, accel), ms.max_accel),
        overspeed_time=ms.overspeed_time + jnp.where(live & fast, dt, 0.0),
    )


def _upper(n: int, ndim: int) -> jax.Array:
    return jnp.triu(jnp.ones((n, n), bool), 1).reshape((n, n) + (1,) * (ndim - 2))


def _connected(link: jax.Array, rmask: jax.Array) -> jax.Array:
    """Is the graph ``link`` (n, n, *B) connected over the active robots? Boolean ``(*B)``.

    Minimum-label propagation: every active robot takes the smallest label among itself and its
    linked neighbours, until no label changes (as many rounds as the widest graph of the batch
    has hops, in a ``lax.while_loop``); connected when every active robot ends with the same
    label. A round is one masked minimum over ``(n, n, *B)``; the reachability matrix by
    repeated squaring, used before, cost ``(n, n, n, *B)`` per product, 93 % of the step at
    n = 256 (``docs/benchmarks.md``). Integer minima: exact in any order.
    """
    n = link.shape[0]
    adj = link & rmask[:, None] & rmask[None]
    me = jnp.broadcast_to(jnp.arange(n).reshape((n,) + (1,) * (rmask.ndim - 1)), rmask.shape)
    label0 = jnp.where(rmask, me, n)

    def round_(carry):
        label, _ = carry
        new = jnp.minimum(label, jnp.where(adj, label[None], n).min(1))
        return new, jnp.any(new != label)

    label, _ = lax.while_loop(lambda c: c[1], round_, (label0, jnp.asarray(True)))
    return jnp.all((label == label.min(0)) | ~rmask, axis=0)


def update_slow(ms: MetricState, k: Kinematics, w: World, t, p: Params,
                every: int) -> MetricState:
    """Every ``every`` steps, on the state ``k`` at time ``t``: reaching, formation,
    connectivity, stalling, and how the swarm goes round. A sample stands for ``every * dt``."""
    g = p.gains
    rmask = w.rmask
    n = k.px.shape[0]
    # formation: links of eq. (22) at this sample
    pair_d = F.safe_norm(k.px[:, None] - k.px[None], k.py[:, None] - k.py[None])
    upper = _upper(n, pair_d.ndim)
    link = F.linked(pair_d, g) & rmask[:, None] & rmask[None] & upper
    n_links = link.sum((0, 1))  # integer: exact in any order
    connected = _connected(link | jnp.swapaxes(link, 0, 1), rmask)
    err2 = ordered(jnp.where(link, (pair_d - g.r0) ** 2, 0.0), n_axes=2)

    def references(take_ref):
        ref_d = jnp.where(take_ref, pair_d, ms.ref_d)
        ref_link = jnp.where(take_ref, link, ms.ref_link)
        sd2 = ordered(jnp.where(ref_link, (pair_d - ref_d) ** 2, 0.0), n_axes=2)
        return ref_d, ref_link, sd2, ref_link.sum((0, 1))

    # the obstacles sensed so far (eq. 12, by any robot)
    near = fold(lambda xi, yi, mi: jnp.where(mi, (w.ox - xi) ** 2 + (w.oy - yi) ** 2, jnp.inf),
                (k.px, k.py, rmask), jnp.minimum)  # (m, *B)
    sensed = ms.sensed | (w.omask & (near <= g.r_beta**2))
    return _update_slow(ms, k, w, t, p, every, n_links, connected, err2, references, sensed)


def _connected_near(j: jax.Array, adj: jax.Array, rmask: jax.Array) -> jax.Array:
    """:func:`_connected` on a graph given as neighbour slots: ``adj`` (``(K, n, *B)``) marks
    the slots whose partner ``j`` is linked (both directions listed). Boolean ``(*B)``.

    Minimum-label propagation as there, one gather per slot and round, with pointer jumping
    (a robot also takes the label of its label, which lies in its component and is never
    larger), so that labels cross a long formation in fewer rounds. Integer minima: exact in
    any order, and the fixed point is the same whatever the number of rounds."""
    n = rmask.shape[0]
    me = jnp.broadcast_to(jnp.arange(n).reshape((n,) + (1,) * (rmask.ndim - 1)), rmask.shape)
    label0 = jnp.where(rmask, me, n).astype(jnp.int32)
    jj = jnp.where(adj, j, 0)

    def round_(carry):
        label, _ = carry
        new = jnp.minimum(label, jnp.where(adj, take(label, jj), n).min(0))
        new = jnp.where(new < n, jnp.minimum(new, take(new, jnp.minimum(new, n - 1))), new)
        return new, jnp.any(new != label)

    label, _ = lax.while_loop(lambda c: c[1], round_, (label0, jnp.asarray(True)))
    return jnp.all((label == label.min(0)) | ~rmask, axis=0)


def update_slow_near(ms: MetricState, k: Kinematics, w: World, t, p: Params, every: int,
                     obstacles: Slots, obstacle_index: jax.Array,
                     robots: Slots) -> MetricState:
    """:func:`update_slow` over the neighbour lists: ``robots`` and ``obstacles`` are each
    robot's slots in the state ``k`` at time ``t`` (:mod:`swarm_jax.neighbours`),
    ``obstacle_index`` (``(K_o, n, *B)``) the obstacle of each obstacle slot. The lists hold
    every pair within ``r_alpha`` and ``r_beta``, so links, the link graph and the sensed
    obstacles are those of the dense path; the reference links are kept as slots of
    partner indices."""
    g = p.gains
    rmask = w.rmask
    n = k.px.shape[0]
    j, xj, yj, _, _, mj = robots.others
    pair_d = F.safe_norm(k.px - xj, k.py - yj)  # (K, n, *B)
    me = jnp.arange(n).reshape((n,) + (1,) * (rmask.ndim - 1))
    linked = F.linked(pair_d, g) & rmask & mj
    link = linked & (me < j)  # every link once
    n_links = link.sum((0, 1))  # integer: exact in any order
    connected = _connected_near(j, linked, rmask)
    err2 = ordered(jnp.where(link, (pair_d - g.r0) ** 2, 0.0), n_axes=2)

    def references(take_ref):
        ref_j = jnp.where(take_ref, jnp.where(link, j, -1), ms.ref_link)
        ref_d = jnp.where(take_ref, pair_d, ms.ref_d)
        at = jnp.maximum(ref_j, 0)
        d_now = F.safe_norm(k.px - take(k.px, at), k.py - take(k.py, at))
        sd2 = ordered(jnp.where(ref_j >= 0, (d_now - ref_d) ** 2, 0.0), n_axes=2)
        return ref_d, ref_j, sd2, (ref_j >= 0).sum((0, 1))

    # the obstacles sensed so far: every listed one within r_beta of its robot (eq. 12),
    # marked by a scatter of booleans (exact, whatever the order)
    ox, oy, _, _, om, _ = obstacles.others
    hit = om & rmask & ((ox - k.px) ** 2 + (oy - k.py) ** 2 <= g.r_beta**2)
    m = ms.sensed.shape[0]
    lanes = math.prod(ms.sensed.shape[1:])
    lane = jnp.arange(lanes, dtype=jnp.int32).reshape(ms.sensed.shape[1:])
    at = jnp.where(hit, obstacle_index * lanes + lane, m * lanes).ravel()
    marks = jnp.zeros(m * lanes + 1, bool).at[at].set(True, mode="promise_in_bounds")
    sensed = ms.sensed | (w.omask & marks[: m * lanes].reshape(ms.sensed.shape))
    return _update_slow(ms, k, w, t, p, every, n_links, connected, err2, references, sensed)


def _update_slow(ms: MetricState, k: Kinematics, w: World, t, p: Params, every: int,
                 n_links, connected, err2, references, sensed) -> MetricState:
    """The slow update given this sample's formation (link count, connectivity, squared
    error sum, ``references(take_ref) -> (ref_d, ref_link, sd2, ref count)``) and the
    obstacles sensed so far."""
    mp = p.metric
    span = every * p.sim.dt
    rmask = w.rmask
    dtx, dty = k.px - w.tx, k.py - w.ty
    at_goal = jnp.all((dtx * dtx + dty * dty <= mp.goal_radius**2) | ~rmask, axis=0)
    t_reach = jnp.where(at_goal & jnp.isinf(ms.t_reach), t, ms.t_reach)
    links_t = jnp.where((n_links > 0) & jnp.isinf(ms.links_t), t, ms.links_t)
    formed_t = jnp.where(connected & jnp.isinf(ms.formed_t), t, ms.formed_t)
    formed = t >= formed_t
    sample_rms = safe_sqrt(err2 / jnp.maximum(n_links, 1))
    take_ref = ~ms.ref_set & (t >= formed_t + mp.settle_time)
    ref_d, ref_link, sd2, n_ref = references(take_ref)
    ref_set = ms.ref_set | take_ref
    # stalling: every robot hardly moves, away from the target
    slow = jnp.all((k.vx * k.vx + k.vy * k.vy < mp.stall_speed**2) | ~rmask, axis=0) & ~at_goal
    stall_run = jnp.where(slow, ms.stall_run + span, 0.0)

    # going round: the centre of the obstacles sensed so far
    n_sensed = sensed.sum(0)
    any_sensed = n_sensed > 0
    centre = ordered(jnp.where(sensed, lax.complex(w.ox, w.oy), 0.0)) / jnp.maximum(n_sensed, 1)
    c = robot_mean(k.p, rmask)
    # the angle swept about the current centre since the last sample (small: |dc| << |c - o|)
    dtheta = safe_angle((c - centre) * jnp.conj(ms.centroid - centre))
    swept = ms.swept + jnp.where(any_sensed, dtheta, 0.0)
    # along / across the start -> target line
    rel = lambda z: (z - ms.start) * jnp.conj(ms.goal_dir)  # noqa: E731
    level = any_sensed & jnp.isnan(ms.side) & (rel(c).real >= rel(centre).real)
    side = jnp.where(level, jnp.sign(rel(c).imag - rel(centre).imag), ms.side)
    # heading of the centroid against the start -> target direction
    v_mean = robot_mean(k.v, rmask)
    moving = (v_mean.real * v_mean.real + v_mean.imag * v_mean.imag) > mp.stall_speed**2
    # off the heading by more than turn_angle: cos(off) < cos(turn_angle), no arctangent
    off = v_mean * jnp.conj(ms.goal_dir)  # |v| (cos, sin) of the angle off the heading
    speed = safe_sqrt(off.real * off.real + off.imag * off.imag)
    turn = (moving & jnp.isinf(ms.turn_t)
            & (off.real < speed * jnp.cos(jnp.deg2rad(mp.turn_angle))))
    # the same velocity in the figure's frame: towards -x within left_cone, and its direction
    # once, at the first sample from direction_time on (inf: not sampled yet)
    v_norm = safe_sqrt(v_mean.real * v_mean.real + v_mean.imag * v_mean.imag)
    leftward = (moving & jnp.isinf(ms.left_t)
                & (-v_mean.real > v_norm * jnp.cos(jnp.deg2rad(mp.left_cone))))
    take_dir = jnp.isinf(ms.direction) & (t >= mp.direction_time)
    direction = jnp.where(moving, jnp.rad2deg(safe_angle(v_mean)), jnp.nan)
    # the formation after it first connects, on the way to the target (reaching included)
    on_way = formed & (t <= t_reach)
    return ms._replace(
        t_reach=t_reach, links_t=links_t, formed_t=formed_t, ref_set=ref_set, ref_d=ref_d,
        ref_link=ref_link,
        fe_sum=ms.fe_sum + jnp.where(formed, err2, 0.0),
        fe_cnt=ms.fe_cnt + jnp.where(formed, n_links, 0),
        fe_max=jnp.where(formed & (n_links > 0), jnp.fmax(ms.fe_max, sample_rms), ms.fe_max),
        sd_sum=ms.sd_sum + jnp.where(ref_set, sd2, 0.0),
        sd_cnt=ms.sd_cnt + jnp.where(ref_set, n_ref, 0),
        conn_samples=ms.conn_samples + connected,
        stall_run=stall_run, stall_max=jnp.maximum(ms.stall_max, stall_run),
        centroid=c, sensed=sensed, swept=swept, side=side,
        turn_t=jnp.where(turn, t, ms.turn_t),
        turn_dir=jnp.where(turn, jnp.sign(off.imag), ms.turn_dir),
        fc_conn=ms.fc_conn + (on_way & connected), fc_cnt=ms.fc_cnt + on_way,
        left_t=jnp.where(leftward, t, ms.left_t),
        direction=jnp.where(take_dir, direction, ms.direction),
    )


def finalize(ms: MetricState, k: Kinematics, w: World, p: Params, n_samples: int,
             is_trap) -> Metrics:
    """Turn accumulators into :class:`Metrics` (``k``: final state, ``w``: world at the end)."""
    mp, sp = p.metric, p.sim
    # a swarm without an active robot (a padded batch entry) reaches, forms and stalls
    # nothing: "every active robot" holds vacuously for it, which must not read as an escape
    some = jnp.any(w.rmask, axis=0)
    t_reach = jnp.where(some, ms.t_reach, jnp.inf)
    reached = jnp.isfinite(t_reach)
    c = robot_mean(k.p, w.rmask) - lax.complex(w.tx, w.ty)

    def rms(s, cnt):
        return jnp.where(cnt > 0, safe_sqrt(s / jnp.maximum(cnt, 1)), jnp.nan)

    def first(t):
        return jnp.where(jnp.isfinite(t), t, jnp.nan)

    tol = 1.0 + mp.limit_tolerance
    within = (ms.max_speed <= sp.v_max * tol) & (ms.max_accel <= sp.u_max * tol)
    success = reached & (ms.collisions == 0) & ~ms.nonfinite & within
    dtype = ms.path.dtype
    return Metrics(
        reached=reached,
        success=success,
        time_to_target=first(t_reach),
        escaped=jnp.where(is_trap > 0, success.astype(dtype), jnp.nan),
        links_time=first(ms.links_t),
        formed_time=first(jnp.where(some, ms.formed_t, jnp.inf)),
        formation_error=rms(ms.fe_sum, ms.fe_cnt),
        formation_error_max=jnp.where(jnp.isfinite(ms.fe_max), ms.fe_max, jnp.nan),
        shape_distortion=rms(ms.sd_sum, ms.sd_cnt),
        connectivity=jnp.where(some, ms.conn_samples / n_samples, 0.0),
        connectivity_after_formed=jnp.where(some & (ms.fc_cnt > 0),
                                            ms.fc_conn / jnp.maximum(ms.fc_cnt, 1), jnp.nan),
        min_pair_distance=ms.min_pair,
        collisions=ms.collisions,
        min_obstacle_clearance=ms.min_clear,
        path_length=ms.path,
        max_speed=ms.max_speed,
        max_accel=ms.max_accel,
        overspeed_time=ms.overspeed_time,
        within_limits=within,
        implausible=ms.max_speed > mp.implausible_factor * cruise_speed(p),
        swept_angle=jnp.rad2deg(ms.swept),
        passed_side=ms.side,
        first_turn_time=first(ms.turn_t),
        first_turn_direction=ms.turn_dir,
        first_leftward_time=first(ms.left_t),
        motion_direction=jnp.where(jnp.isinf(ms.direction), jnp.nan, ms.direction),
        stalled=(ms.stall_max >= mp.stall_time) & some,
        final_distance=jnp.where(some, safe_sqrt(c.real * c.real + c.imag * c.imag), jnp.nan),
        nonfinite=ms.nonfinite,
    )
