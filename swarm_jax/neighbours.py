"""Neighbour search inside the step: cell grids and neighbour lists in the minor-batch layout.

Every force of the model is short-ranged: an obstacle acts within ``r_beta`` (eqs. 12-14), a
link within ``r_alpha`` (eq. 22). The dense step nonetheless sums over every robot-obstacle and
robot-robot pair, O(N M + N^2) per step. Here each robot keeps lists of the obstacles within
``r_beta + skin`` and of the robots within ``r_alpha + skin``, rebuilt inside the scan as the
robots move, and the obstacle and link terms (:mod:`swarm_jax.controller`) fold over those
lists only: O(N K) per step, plus a rebuild now and then.

Layout. As everywhere in the step, robots lead and the batch trails: a list is ``(K, n, *B)``
(slot ``k`` of robot ``i`` of variant ``b``), each variant with its own lists, so nothing is
shared across the batch and a variant's lists depend on its own inputs only.

The grid. The points of a set (obstacles, or robots) are binned into square cells of side
``h >= cutoff`` and sorted by the row-major key of their cell (:class:`Grid`): the 3 x 3 cells
around a robot are then three contiguous runs of the sorted points, one per row, found by
binary search (:func:`windows`). No cell count is fixed: a variant's grid spans its own points
(its key range bounded by :data:`MAX_CELLS` per side, beyond which cells are enlarged), which
suits maps of any size in one batch. The obstacles are binned once per scenario when they are
static; moving obstacles (``obstacle_vx``, ``obstacle_vy``) are rebinned at every rebuild.

A rebuild (:func:`rebuild`) reads each robot's window candidates (at most
``obstacle_candidates`` / ``robot_candidates``), keeps those within ``cutoff + skin`` and packs
them into ``obstacle_slots`` / ``robot_slots`` slots, in the sorted order of the grid.
It runs when some robot has moved more than ``skin / 2`` since the last one, or, with moving
obstacles, a robot and an obstacle together more than ``skin`` (:func:`stale`): until then
every pair within ``r_beta`` (``r_alpha``) is still in the lists, so the sums over the lists
are the dense sums without their exact zeros. Each variant decides for itself: the rebuild is
computed for the batch when any variant needs it, and only those variants take it.

Overflow is never silent. A variant whose window holds more candidates, or whose robot has more
partners in range, than the capacities hold is flagged (the bits of :data:`OVERFLOW`, carried in
its state and OR-ed over the run, the ``did_buffer_overflow`` pattern of ``jax_md``); the
drivers (:func:`swarm_jax.simulate`, the sweep engine) rerun flagged variants with larger
capacities (:func:`grow`). While nothing overflows the capacities change no bit of any result:
extra slots are empty, their terms exact zeros at the end of a fold.

Summation order. The lists follow the grid's sorted order (by cell, then index), the dense sums
the index order, so the two paths round differently: equal within float tolerance, not bitwise
(``tests/test_neighbours.py``). A variant's bits do not depend on its batch, its position in it,
the device count or the capacities.
"""

# (no postponed annotations here: the NamedTuples' field types must be real objects for
# the API reference, which reads them from each tuple's generated __new__)
import dataclasses
import logging
import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from swarm_jax.controller import Kinematics, Slots, World
from swarm_jax.pairwise import BLOCK, fold
from swarm_jax.params import Capacities, Params, SimOptions

#: Overflow bits, OR-ed into :attr:`Near.overflow`: which capacity a variant outgrew.
log = logging.getLogger(__name__)  # the apps print swarm_jax's INFO lines; a library user's
#                                   logging config decides elsewhere

OVERFLOW = {"obstacle_candidates": 1, "obstacle_slots": 2, "robot_candidates": 4,
            "robot_slots": 8, "skin": 16}

#: Cells per side of a grid at most (keys stay in int32); a larger span enlarges the cells.
MAX_CELLS = 1 << 14

#: ``auto`` chooses the cell lists when ``N (M + N)`` (pairs of the dense step) reaches this.
#: On the 2-core CPU of ``docs/benchmarks.md`` (``python -m benchmarks.neighbours``) the lists
#: are 1.3x faster already at N = 16, M = 256 (4352 pairs) and 4.8x at N = 64, M = 1024; below
#: this count ``auto`` stays dense so that the small studies keep the dense path's bits (the
#: paper's 4 robots and 10 obstacles: 56 pairs).
AUTO_PAIRS = 1 << 14

#: Robots per block of a rebuild (a ``lax.map`` over blocks bounds its temporary arrays).
REBUILD_BLOCK = 64

#: RK4 evaluates the field between states; its stages may move a robot this many times
#: ``|v| dt`` from the state checked before the step (a stage beyond flags ``skin``).
RK4_GUARD = 2.0

_INT_MAX = np.iinfo(np.int32).max


def take(a: jax.Array, idx: jax.Array) -> jax.Array:
    """``a[idx]`` along the leading axis, per batch element: ``a (P, *B)``, ``idx (*Q, *B)``
    (in ``[0, P)``) -> ``(*Q, *B)``. A gather: exact, element-wise in the batch.

    One flat index per element (``idx * |B| + b``): ``take_along_axis`` builds an index pair
    per element, an array XLA:CPU writes to memory and reads back at every gather."""
    lanes = math.prod(a.shape[1:])
    lane = jnp.arange(lanes, dtype=jnp.int32).reshape(a.shape[1:])
    return a.reshape(-1).at[idx * lanes + lane].get(mode="promise_in_bounds")


# ------------------------------------------------------------------------------------------
# Grids


class Grid(NamedTuple):
    """Points of one set sorted by the key of their cell, per variant.

    key, perm: ``(P, *B)`` int32: sorted keys (inactive points last, key ``INT_MAX``) and the
    point at each sorted position. x0, y0, h: ``(*B)``: origin and cell side; width, height:
    ``(*B)`` int32 cells spanned. The cell of ``(x, y)`` is ``cx = floor((x - x0) / h)``,
    ``cy`` alike; its key is ``(cy + 3) (width + 4) + cx + 2`` (two margin columns and three
    margin rows on each side, so that the window of a point outside the span stays in range).
    """

    key: jax.Array
    perm: jax.Array
    x0: jax.Array
    y0: jax.Array
    h: jax.Array
    width: jax.Array
    height: jax.Array


def _cell(v, v0, h, hi):
    """``floor((v - v0) / h)`` clipped to ``[-2, hi + 1]`` as int32 (non-finite: ``-2``)."""
    c = jnp.floor((v - v0) / h)
    c = jnp.where(jnp.isfinite(c), jnp.clip(c, -2.0, hi + 1.0), -2.0)
    return c.astype(jnp.int32)


def make_grid(x: jax.Array, y: jax.Array, mask: jax.Array, cutoff: jax.Array) -> Grid:
    """Bin the points ``(x, y)`` (``(P, *B)``, active where ``mask``) into cells of side at
    least ``cutoff`` (``(*B)``), sorted by cell key."""
    mask = mask & jnp.isfinite(x) & jnp.isfinite(y)
    inf = jnp.asarray(jnp.inf, x.dtype)
    some = jnp.any(mask, axis=0)
    # minima and maxima are exact in any order: these reductions round nothing
    x0 = jnp.where(some, jnp.min(jnp.where(mask, x, inf), axis=0), 0.0)
    y0 = jnp.where(some, jnp.min(jnp.where(mask, y, inf), axis=0), 0.0)
    x1 = jnp.where(some, jnp.max(jnp.where(mask, x, -inf), axis=0), 0.0)
    y1 = jnp.where(some, jnp.max(jnp.where(mask, y, -inf), axis=0), 0.0)
    h = jnp.maximum(cutoff, jnp.maximum(x1 - x0, y1 - y0) / (MAX_CELLS - 2))
    width = (jnp.floor((x1 - x0) / h) + 1).astype(jnp.int32)
    height = (jnp.floor((y1 - y0) / h) + 1).astype(jnp.int32)
    cx = jnp.clip(_cell(x, x0, h, width), 0, width - 1)
    cy = jnp.clip(_cell(y, y0, h, height), 0, height - 1)
    key = jnp.where(mask, (cy + 3) * (width + 4) + cx + 2, _INT_MAX)
    key, perm = _sort_by_key(key, mask)
    return Grid(key, perm, x0, y0, h, width, height)


def _sort_by_key(key: jax.Array, mask: jax.Array):
    """Sort the points by ``(key, index)`` along the leading axis: ``(sorted keys, perm)``.

    When every ``key * P + index`` fits in int32 (a swarm spans few cells), one sort of those
    numbers (4-5x faster on XLA:CPU than a sort of pairs); otherwise a sort of the pairs.
    Either gives the same order. Inactive points (key ``INT_MAX``) come last."""
    size = key.shape[0]
    iota = lax.broadcasted_iota(jnp.int32, key.shape, 0)

    def pairs(key):
        return lax.sort((key, iota), dimension=0, num_keys=2)

    def single(key):
        packed = jnp.sort(jnp.where(mask, key * size + iota, _INT_MAX), axis=0)
        active = packed != _INT_MAX
        return (jnp.where(active, packed // size, _INT_MAX),
                jnp.where(active, packed % size, 0))

    fits = jnp.all(jnp.where(mask, key, 0) < (_INT_MAX - size) // size)
    return lax.cond(fits, single, pairs, key)


def lower_bound(key: jax.Array, q: jax.Array) -> jax.Array:
    """For queries ``q`` (``(Q, *B)``): how many of the sorted keys (``(P, *B)``) are ``< q``.

    A binary search of ``bit_length(P)`` halvings, each one gather per query, as a loop: its
    result is then a buffer (XLA:CPU would otherwise fuse the whole chain of dependent gathers
    into every consumer of the bounds and search again for every candidate)."""
    p = key.shape[0]

    def halve(_, bounds):
        lo, hi = bounds
        mid = (lo + hi) // 2
        below = take(key, jnp.minimum(mid, p - 1)) < q
        open_ = lo < hi
        return jnp.where(open_ & below, mid + 1, lo), jnp.where(open_ & ~below, mid, hi)

    lo, _ = lax.fori_loop(0, p.bit_length(), halve,
                          (jnp.zeros(q.shape, jnp.int32), jnp.full(q.shape, p, jnp.int32)))
    return lo


def windows(grid: Grid, px: jax.Array, py: jax.Array):
    """The 3 x 3 cells around each point ``(px, py)`` (``(q, *B)``) as three runs of the
    grid's sorted points, one per row: ``(start, end)``, each ``(3, q, *B)``."""
    cx = _cell(px, grid.x0, grid.h, grid.width)
    cy = _cell(py, grid.y0, grid.h, grid.height)
    rows = cy[None] + jnp.arange(-1, 2, dtype=jnp.int32).reshape((3,) + (1,) * cy.ndim)
    first = (rows + 3) * (grid.width + 4) + cx + 1  # key of cell (cx - 1, row)
    bounds = lower_bound(grid.key, jnp.concatenate([first, first + 3]))
    return bounds[:3], bounds[3:]


def candidates(grid: Grid, start: jax.Array, end: jax.Array, cap: int):
    """The first ``cap`` points of the three runs, back to back: point indices ``(cap, q, *B)``
    (0 where none), a validity mask of that shape, and the number of points in the runs
    ``(q, *B)`` (more than ``cap``: overflow)."""
    c0, c1, c2 = (end[r] - start[r] for r in range(3))
    c = jnp.arange(cap, dtype=jnp.int32).reshape((cap,) + (1,) * c0.ndim)
    pos = jnp.where(c < c0, start[0] + c,
                    jnp.where(c < c0 + c1, start[1] + c - c0, start[2] + c - c0 - c1))
    total = c0 + c1 + c2
    valid = c < total
    pos = jnp.clip(pos, 0, grid.perm.shape[0] - 1)
    return jnp.where(valid, take(grid.perm, pos), 0), valid, total


def compact(keep: jax.Array, values: jax.Array, slots: int):
    """Pack the ``values`` (``(C, q, *B)``) where ``keep`` into ``slots`` leading slots, in
    order: ``(slots, q, *B)`` (-1 where empty), and the count kept ``(q, *B)``.

    A scan over the candidates carrying one array per slot; a candidate lands in the slot its
    running count names (a select, element-wise in the robots and the batch). Measured faster
    than XLA:CPU's scatter and cumulative sum here, and than one carried ``(slots, q, *B)``
    array (unrolling that scan was 10x slower still)."""
    def put(carry, kv):
        count, *out = carry
        k, v = kv
        out = [jnp.where(k & (count == s), v, o) for s, o in enumerate(out)]
        return (count + k.astype(jnp.int32), *out), None

    empty = jnp.full(keep.shape[1:], -1, jnp.int32)
    (count, *out), _ = lax.scan(put, (jnp.zeros(keep.shape[1:], jnp.int32),)
                                + (empty,) * slots, (keep, values))
    return jnp.stack(out), count


# ------------------------------------------------------------------------------------------
# The lists of every robot, carried through the scan


class Lists(NamedTuple):
    """Every robot's neighbour lists as built at one state, per variant.

    built_p: ``(n, *B)`` complex: robot positions at the build; built_t: ``(*B)`` its time.
    obstacle: ``(K_o, n, *B)`` int32 obstacle index of each slot (-1 empty); ox, oy, ovx, ovy:
    that obstacle's position at t = 0 and velocity (separate real arrays: a complex one would
    be split by its own kernel at every read); c_or: ``c_or`` of eq. (17), 0 for an empty slot
    or an inactive obstacle. robot: ``(K_r, n, *B)`` int32 neighbour index (-1 empty).
    """

    built_p: jax.Array
    built_t: jax.Array
    obstacle: jax.Array
    ox: jax.Array
    oy: jax.Array
    ovx: jax.Array
    ovy: jax.Array
    c_or: jax.Array
    robot: jax.Array


class Near(NamedTuple):
    """What the scan carries for the neighbour path, per variant: the :class:`Lists`, the
    overflow bits of :data:`OVERFLOW` (``(*B)`` int32, OR-ed over the run), the obstacles'
    :class:`Grid` (binned at t = 0; rebinned at a rebuild when obstacles move) and the fastest
    obstacle's speed ``(*B)``."""

    lists: Lists
    overflow: jax.Array
    grid: Grid
    o_speed: jax.Array


def _cutoffs(p: Params, skin: float):
    return p.gains.r_beta + skin, p.gains.r_alpha + skin


def _lists(grid: Grid, ox, oy, k: Kinematics, w0: World, cut_o, cut_r, caps: Capacities):
    """Obstacle and robot lists of every robot at the state ``k`` (obstacles at ``ox, oy``):
    ``(obstacle (K_o, n, *B), robot (K_r, n, *B), overflow bits (*B))``.

    Robots are taken in blocks of :data:`REBUILD_BLOCK` (a ``lax.map``), which bounds the
    candidate arrays to ``(C, block, *B)``."""
    n = k.p.shape[0]
    batch = k.p.shape[1:]
    px, py = k.px, k.py
    active = w0.rmask & jnp.isfinite(px) & jnp.isfinite(py)
    rgrid = make_grid(px, py, active, cut_r)
    nb = -(-n // REBUILD_BLOCK)
    size = min(n, REBUILD_BLOCK)
    pad = nb * size - n

    def blocks(a, fill):
        a = jnp.pad(a, [(0, pad)] + [(0, 0)] * (a.ndim - 1), constant_values=fill)
        return a.reshape((nb, size) + a.shape[1:])

    me = jnp.broadcast_to(jnp.arange(n, dtype=jnp.int32).reshape((n,) + (1,) * len(batch)),
                          (n,) + batch)

    def block(args):
        bx, by, bm, bi = args
        # obstacles within cut_o of each robot of the block
        start, end = windows(grid, bx, by)
        idx, valid, total = candidates(grid, start, end, caps.obstacle_candidates)
        dx, dy = bx - take(ox, idx), by - take(oy, idx)
        keep = valid & bm & (dx * dx + dy * dy <= cut_o * cut_o)
        o_list, o_count = compact(keep, idx, caps.obstacle_slots)
        bits = (jnp.where(bm & (total > caps.obstacle_candidates),
                          OVERFLOW["obstacle_candidates"], 0)
                | jnp.where(o_count > caps.obstacle_slots, OVERFLOW["obstacle_slots"], 0))
        # robots within cut_r, not itself
        start, end = windows(rgrid, bx, by)
        jdx, valid, total = candidates(rgrid, start, end, caps.robot_candidates)
        dx, dy = bx - take(px, jdx), by - take(py, jdx)
        keep = valid & bm & (jdx != bi) & (dx * dx + dy * dy <= cut_r * cut_r)
        r_list, r_count = compact(keep, jdx, caps.robot_slots)
        bits = (bits | jnp.where(bm & (total > caps.robot_candidates),
                                 OVERFLOW["robot_candidates"], 0)
                | jnp.where(r_count > caps.robot_slots, OVERFLOW["robot_slots"], 0))
        # bits of a robot -> bits of its variant (an OR over the block's robots: exact)
        return o_list, r_list, lax.reduce(bits, np.int32(0), lax.bitwise_or, (0,))

    o_list, r_list, bits = lax.map(block, (blocks(px, jnp.inf), blocks(py, jnp.inf),
                                           blocks(active, False), blocks(me, -1)))
    unblock = lambda a: jnp.moveaxis(a, 0, 1).reshape(  # noqa: E731
        (a.shape[1], nb * size) + batch)[:, :n]
    return unblock(o_list), unblock(r_list), lax.reduce(bits, np.int32(0), lax.bitwise_or, (0,))


def _obstacles_at(w0: World, t):
    return w0.ox + w0.ovx * t, w0.oy + w0.ovy * t


def _build(k: Kinematics, w0: World, t, p: Params, caps: Capacities, skin: float, grid: Grid,
           moving: jax.Array) -> tuple[Lists, jax.Array, Grid]:
    """Fresh lists for every variant at the state ``k``, time ``t``: ``(lists, overflow bits,
    the obstacles' grid)``."""
    cut_o, cut_r = _cutoffs(p, skin)
    ox, oy = _obstacles_at(w0, t)
    grid = lax.cond(moving, lambda: make_grid(ox, oy, w0.omask, cut_o), lambda: grid)
    obstacle, robot, bits = _lists(grid, ox, oy, k, w0, cut_o, cut_r, caps)
    filled = obstacle >= 0
    at = jnp.maximum(obstacle, 0)
    c_or = jnp.where(filled & take(w0.omask, at), take(w0.c_or, at), 0.0)
    # a variant whose state is not finite is frozen and flagged by the rollout: no overflow
    finite = jnp.all(jnp.isfinite(k.p) | ~w0.rmask, axis=0)
    lists = Lists(k.p, jnp.broadcast_to(jnp.asarray(t, k.px.dtype), bits.shape), obstacle,
                  take(w0.ox, at), take(w0.oy, at), take(w0.ovx, at), take(w0.ovy, at), c_or,
                  robot)
    return lists, jnp.where(finite, bits, 0), grid


def init(k: Kinematics, w0: World, p: Params, caps: Capacities, skin: float) -> Near:
    """The lists at ``t = 0`` (obstacles binned once here)."""
    cut_o, _ = _cutoffs(p, skin)
    grid = make_grid(w0.ox, w0.oy, w0.omask, cut_o)
    speed = jnp.where(w0.omask, jnp.sqrt(w0.ovx * w0.ovx + w0.ovy * w0.ovy), 0.0)
    o_speed = jnp.max(speed, axis=0)  # a maximum: exact in any order
    lists, bits, grid = _build(k, w0, jnp.zeros((), k.px.dtype), p, caps, skin, grid,
                               jnp.asarray(False))
    return Near(lists, bits, grid, o_speed)


def _displacement(lists: Lists, k: Kinematics, w0: World) -> jax.Array:
    """The largest distance any active robot moved since the lists were built, ``(*B)``."""
    dz = k.p - lists.built_p
    d2 = jnp.where(w0.rmask, dz.real * dz.real + dz.imag * dz.imag, 0.0)
    return jnp.sqrt(jnp.max(d2, axis=0))  # a maximum: exact in any order


def valid(near: Near, k: Kinematics, w0: World, t, skin: float, guard=0.0) -> jax.Array:
    """Are the lists still complete for the state ``k`` at time ``t`` (``(*B)`` bool)? A pair
    within ``r_alpha`` (``r_beta``) now was within ``r_alpha + skin`` (``r_beta + skin``) at
    the rebuild while every robot moved at most ``skin / 2`` (a robot and an obstacle together
    at most ``skin``); ``guard`` widens the robots' displacement. NaN: not valid."""
    d = _displacement(near.lists, k, w0) + guard
    d_o = near.o_speed * (t - near.lists.built_t)
    return (2.0 * d <= skin) & (d + d_o <= skin)


def refresh(near: Near, k: Kinematics, w0: World, t, p: Params, caps: Capacities,
            skin: float, guard=0.0) -> Near:
    """Rebuild the lists of the variants whose lists are stale at ``(k, t)``; the others keep
    theirs, so that a variant's lists depend on its own history only. The rebuild runs (for the
    whole batch) only when some variant needs it."""
    stale = ~valid(near, k, w0, t, skin, guard)
    moving = jnp.any(near.o_speed > 0)

    def rebuild(near: Near) -> Near:
        lists, bits, grid = _build(k, w0, t, p, caps, skin, near.grid, moving)
        lists = jax.tree_util.tree_map(lambda old, new: jnp.where(stale, new, old),
                                       near.lists, lists)
        return Near(lists, near.overflow | jnp.where(stale, bits, 0), grid, near.o_speed)

    return lax.cond(jnp.any(stale), rebuild, lambda near: near, near)


def flag_stage(near: Near, k: Kinematics, w0: World, t, skin: float) -> Near:
    """Flag ``skin`` for the variants whose lists are not complete for the (RK4 stage) state
    ``k``."""
    bad = ~valid(near, k, w0, t, skin) & jnp.all(jnp.isfinite(k.p) | ~w0.rmask, axis=0)
    return near._replace(overflow=near.overflow | jnp.where(bad, OVERFLOW["skin"], 0))


# ------------------------------------------------------------------------------------------
# The slots the control law and the metrics read


def robot_sum_blocks(z: jax.Array) -> jax.Array:
    """``sum_i z_i`` over the robot axis, ``(n, *B) -> (*B)``, in robot order, in blocks of
    :data:`swarm_jax.pairwise.BLOCK`: ``((0 + (z_0 + ... + z_15)) + (z_16 + ...)) + ...``.

    The neighbour path's sum of the shared obstacle term (eq. 11). Every block is an input of
    one scan, so the per-robot field is computed once, into memory (a first block outside the
    loop, as :func:`swarm_jax.pairwise.fold` has, made XLA:CPU compute the field twice);
    ``n / 16`` iterations where :func:`swarm_jax.pairwise.robot_sum` runs ``n``, whose loop
    overhead dominated at a few hundred robots."""
    n = z.shape[0]
    nb = -(-n // BLOCK)
    blocks = jnp.pad(z, [(0, nb * BLOCK - n)] + [(0, 0)] * (z.ndim - 1)).reshape(
        (nb, BLOCK) + z.shape[1:])

    def add(acc, blk):
        total = blk[0]
        for r in range(1, BLOCK):
            total = total + blk[r]
        return acc + total, None

    return lax.scan(add, jnp.zeros_like(z[0]), blocks)[0]


def obstacle_slots(near: Near, t) -> Slots:
    """Each robot's listed obstacles at time ``t`` for :func:`swarm_jax.controller.obstacle_term`:
    positions ``o + v_o t`` (the dense path's ``world_at``), velocities, masks, ``c_or``."""
    ls = near.lists
    return Slots((ls.ox + ls.ovx * t, ls.oy + ls.ovy * t, ls.ovx, ls.ovy, ls.c_or != 0,
                  ls.c_or), fold, robot_sum_blocks)


def robot_slots(near: Near, k: Kinematics, w: World) -> Slots:
    """Each robot's listed neighbours in the state ``k`` for
    :func:`swarm_jax.controller.link_term`: index, position, velocity, mask."""
    filled = near.lists.robot >= 0
    j = jnp.maximum(near.lists.robot, 0)
    # gathers of real arrays: a gathered complex array would be written whole, then split
    return Slots((jnp.where(filled, j, -1), take(k.px, j), take(k.py, j), take(k.vx, j),
                  take(k.vy, j), filled & take(w.rmask, j)), fold)


# ------------------------------------------------------------------------------------------
# Choosing the path and sizing the lists (host side, on concrete inputs)


def mode(sim: SimOptions, n: int, m: int) -> str:
    """``"dense"`` or ``"cells"``: ``sim.neighbours``, with ``auto`` decided by the dense
    step's pair count ``n (m + n)`` against :data:`AUTO_PAIRS`."""
    if sim.neighbours != "auto":
        return sim.neighbours
    return "cells" if n * (m + n) >= AUTO_PAIRS else "dense"


def _round8(x: float) -> int:
    return max(8, int(math.ceil(x / 8.0)) * 8)


def _window_max(xy: np.ndarray, h: float) -> int:
    """The most points in any 3 x 3 block of cells of side ``h`` (origin at the points' min)."""
    if len(xy) == 0:
        return 0
    c = np.floor((xy - xy.min(0)) / h).astype(np.int64)
    counts = np.zeros(tuple(c.max(0) + 3), np.int64)
    np.add.at(counts, (c[:, 0] + 1, c[:, 1] + 1), 1)
    box = sum(np.roll(np.roll(counts, dx, 0), dy, 1) for dx in (-1, 0, 1) for dy in (-1, 0, 1))
    return int(box.max())


def _disc_max(xy: np.ndarray, r: float, exclude_self: bool) -> int:
    """The most other points within ``r`` of any point of ``xy``."""
    from scipy.spatial import cKDTree

    if len(xy) == 0:
        return 0
    counts = cKDTree(xy).query_ball_point(xy, r, return_length=True)
    return int(np.max(counts)) - (1 if exclude_self else 0)


def capacities_for(scn, params: Params, skin: float) -> Capacities:
    """Capacities sized from a concrete scenario (batch-major, any batch) and its params.

    From the obstacles (at t = 0) and the robots' start: the fullest 3 x 3 window of cells and
    the most partners within the cutoff, with margins (robots: twice, as a formation may
    close up; obstacles: a quarter more, as a robot between two walls sees more than a point
    on one), rounded up to multiples of 8 and capped by the scenario's sizes. Only an estimate:
    a variant that needs more is flagged and rerun (:func:`grow`)."""
    r_beta = float(np.max(np.asarray(params.gains.r_beta)))
    r_alpha = float(np.max(np.asarray(params.gains.r_alpha)))
    cut_o, cut_r = r_beta + skin, r_alpha + skin
    n, m = scn.robot_x.shape[-1], scn.obstacle_x.shape[-1]
    flat = lambda a: np.asarray(a).reshape(-1, np.shape(a)[-1])  # noqa: E731
    rx, ry, rm = flat(scn.robot_x), flat(scn.robot_y), flat(scn.robot_mask).astype(bool)
    ox, oy, om = flat(scn.obstacle_x), flat(scn.obstacle_y), flat(scn.obstacle_mask).astype(bool)
    oc = os_ = rc = rs = 1
    for b in range(rx.shape[0]):
        o = np.stack([ox[b][om[b]], oy[b][om[b]]], -1).astype(float)
        r = np.stack([rx[b][rm[b]], ry[b][rm[b]]], -1).astype(float)
        oc = max(oc, _window_max(o, cut_o))
        os_ = max(os_, _disc_max(o, cut_o, False))
        rc = max(rc, _window_max(r, cut_r))
        rs = max(rs, _disc_max(r, cut_r, True))
    return Capacities(
        obstacle_candidates=min(_round8(1.25 * oc), m),
        obstacle_slots=min(_round8(1.25 * os_), m),
        robot_candidates=min(_round8(2.0 * rc), n),
        robot_slots=min(_round8(2.0 * rs), max(n - 1, 1)),
    )


def grow(caps: Capacities, bits: int, n: int, m: int) -> Capacities:
    """``caps`` with every capacity whose bit is set in ``bits`` doubled (capped by what the
    scenario can hold: ``m`` obstacles, ``n`` robots)."""
    limit = {"obstacle_candidates": m, "obstacle_slots": m, "robot_candidates": n,
             "robot_slots": max(n - 1, 1)}
    return dataclasses.replace(caps, **{
        f: min(2 * getattr(caps, f), limit[f]) for f, bit in OVERFLOW.items()
        if f in limit and bits & bit})


class CapacityError(RuntimeError):
    """The neighbour lists overflow at the largest capacities the scenario allows."""


def regrow(sim: SimOptions, bits: int, n: int, m: int) -> SimOptions:
    """``sim`` for a rerun of variants whose lists overflowed with ``bits``: the capacities
    they outgrew doubled (:func:`grow`) and, after an RK4 stage left the skin, the skin
    doubled. :class:`CapacityError` when nothing can grow (the capacities are at the
    scenario's sizes already)."""
    grown = grow(sim.capacities, bits, n, m)
    skin = sim.neighbour_skin * (2.0 if bits & OVERFLOW["skin"] else 1.0)
    if grown == sim.capacities and skin == sim.neighbour_skin:
        raise CapacityError(f"neighbour lists overflow at their largest capacities "
                           f"({sim.capacities}), flags {bits}")
    return dataclasses.replace(sim, capacities=grown, neighbour_skin=skin)


def describe(sim: SimOptions) -> str:
    """``robot_slots=16, obstacle_slots=64, ..., skin=2.5``: the list sizes of ``sim``."""
    caps = ", ".join(f"{k}={v}" for k, v in dataclasses.asdict(sim.capacities).items())
    return f"{caps}, skin={sim.neighbour_skin:g}"


def rerun_overflows(overflow: np.ndarray, sim: SimOptions, n: int, m: int, rerun) -> int:
    """The overflow policy of every driver (:func:`swarm_jax.simulate`, the sweep engine):
    while some variant is flagged in ``overflow`` (``(V,)``, bits of :data:`OVERFLOW`), rerun
    the flagged ones together under :func:`regrow` of the bits they raised,
    ``rerun(todo, sim) -> overflow of those variants`` (``todo``: their indices; ``rerun``
    stores their results). A variant's bits depend neither on its batch nor on capacities it
    does not outgrow, so its rerun gives the numbers a run with the larger capacities from the
    start would give. Returns the number of variant reruns; :class:`CapacityError` (from
    :func:`regrow`) when the lists cannot grow."""
    bits = np.asarray(overflow).astype(np.int64)
    reruns = 0
    while bits.any():
        todo = np.flatnonzero(bits)
        flags = int(np.bitwise_or.reduce(bits[todo]))
        sim = regrow(sim, flags, n, m)
        log.info("neighbour lists overflowed (%s) in %d variant(s): rerunning them with %s "
                 "(one more program to compile)", ", ".join(k for k, b in OVERFLOW.items()
                                                            if flags & b), len(todo),
                 describe(sim))
        again = np.asarray(rerun(todo, sim)).reshape(-1)[: len(todo)]
        reruns += len(todo)
        bits = np.zeros_like(bits)
        bits[todo] = again
    return reruns


def resolve(sim: SimOptions, scn, params: Params) -> SimOptions:
    """``sim`` with ``neighbours`` decided (``dense`` or ``cells``) and, for cells, the
    capacities sized from the concrete scenario when not given."""
    n, m = scn.robot_x.shape[-1], scn.obstacle_x.shape[-1]
    chosen = mode(sim, n, m)
    if chosen == "dense":
        return dataclasses.replace(sim, neighbours="dense", capacities=None)
    caps = sim.capacities or capacities_for(scn, params, sim.neighbour_skin)
    return dataclasses.replace(sim, neighbours="cells", capacities=caps)


def check_params(params: Params) -> None:
    """Refuse parameters for which the lists would miss a contact: the metrics find contacts
    among listed pairs only, so ``2 robot_radius <= r_alpha`` and
    ``robot_radius + obstacle_radius <= r_beta`` (every element of a batch)."""
    g, mp = params.gains, params.metric
    rules = [(2 * np.asarray(mp.robot_radius) > np.asarray(g.r_alpha),
              "2 * metric.robot_radius must be <= gains.r_alpha on the neighbour path "
              "(contacts are found among the listed pairs)",
              {"metric.robot_radius": mp.robot_radius, "gains.r_alpha": g.r_alpha}),
             (np.asarray(mp.robot_radius) + np.asarray(mp.obstacle_radius) > np.asarray(g.r_beta),
              "metric.robot_radius + metric.obstacle_radius must be <= gains.r_beta on the "
              "neighbour path (contacts are found among the listed pairs)",
              {"metric.robot_radius": mp.robot_radius,
               "metric.obstacle_radius": mp.obstacle_radius, "gains.r_beta": g.r_beta})]
    for bad, message, values in rules:
        if np.any(bad):
            shown = ", ".join(f"{k}={np.asarray(v).ravel()[:3].tolist()}"
                              for k, v in values.items())
            raise ValueError(f"{message}, got {shown}")
