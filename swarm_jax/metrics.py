"""Metrics reduced inside the rollout's scan: O(batch) memory whatever the number of steps.

Definitions (``docs/metrics.md`` has the long form):

* ``reached``: at some step every active robot is within ``goal_radius`` of the target;
  ``time_to_target`` is the first such time (NaN if never).
* ``escaped``: for trap scenarios (``is_trap``), ``reached`` as 1.0/0.0; NaN elsewhere.
* ``formed_time``: first time the link graph (eq. 22) over the active robots is connected.
* ``formation_error``: RMS over linked pairs of ``d_ij - r0`` over all steps after
  ``formed_time`` (NaN if it never formed).
* ``shape_distortion``: RMS of ``d_ij(t) - d_ij(t_ref)`` over the pairs linked at
  ``t_ref = formed_time + settle_time``, for t after t_ref (NaN if never settled).
* ``connectivity``: fraction of steps the link graph is connected.
* ``min_pair_distance``; ``collisions``: contact onsets, robot-robot (``d < 2 robot_radius``)
  plus robot-obstacle (``d < robot_radius + obstacle_radius``).
* ``min_obstacle_clearance``: min of ``d - robot_radius - obstacle_radius`` (inf if no obstacle).
* ``path_length``: mean over active robots of the distance travelled.
* ``stalled``: the swarm's centroid moved slower than ``stall_speed`` for ``stall_time`` in a
  row while not at the target.
* ``final_distance``: centroid distance to the target at the end (a smooth objective).
* ``nonfinite``: the state stopped being finite; the variant is frozen at its last finite state.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields
from typing import NamedTuple

import jax
import jax.numpy as jnp

from swarm_jax.controller import Geometry, Kinematics, World
from swarm_jax.params import Params


class MetricState(NamedTuple):
    """Running accumulators, each ``(*B)`` except ``ref_d`` and the contact masks."""

    t_reach: jax.Array
    formed_t: jax.Array
    ref_set: jax.Array
    ref_d: jax.Array  # (n, n, *B) pair distances at t_ref
    ref_link: jax.Array  # (n, n, *B)
    fe_sum: jax.Array
    fe_cnt: jax.Array
    sd_sum: jax.Array
    sd_cnt: jax.Array
    conn_steps: jax.Array
    min_pair: jax.Array
    min_clear: jax.Array
    contact_rr: jax.Array  # (n, n, *B)
    contact_ro: jax.Array  # (n, m, *B)
    collisions: jax.Array
    path: jax.Array
    stall_run: jax.Array
    stall_max: jax.Array
    nonfinite: jax.Array


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Metrics:
    """Per-variant results, each ``(*B)``."""

    reached: jax.Array
    time_to_target: jax.Array
    escaped: jax.Array
    formed_time: jax.Array
    formation_error: jax.Array
    shape_distortion: jax.Array
    connectivity: jax.Array
    min_pair_distance: jax.Array
    collisions: jax.Array
    min_obstacle_clearance: jax.Array
    path_length: jax.Array
    stalled: jax.Array
    final_distance: jax.Array
    nonfinite: jax.Array


METRIC_NAMES: tuple[str, ...] = tuple(f.name for f in fields(Metrics))


def init(n: int, m: int, batch: tuple[int, ...], dtype) -> MetricState:
    inf = jnp.full(batch, jnp.inf, dtype)
    zero = jnp.zeros(batch, dtype)
    false = jnp.zeros(batch, bool)
    return MetricState(
        t_reach=inf, formed_t=inf, ref_set=false,
        ref_d=jnp.zeros((n, n) + batch, dtype), ref_link=jnp.zeros((n, n) + batch, bool),
        fe_sum=zero, fe_cnt=zero, sd_sum=zero, sd_cnt=zero, conn_steps=zero,
        min_pair=inf, min_clear=inf,
        contact_rr=jnp.zeros((n, n) + batch, bool), contact_ro=jnp.zeros((n, m) + batch, bool),
        collisions=jnp.zeros(batch, jnp.int32), path=zero, stall_run=zero, stall_max=zero,
        nonfinite=false,
    )


def _connected(link: jax.Array, rmask: jax.Array) -> jax.Array:
    """Is the graph ``link`` (n, n, *B) connected over the active robots? Boolean ``(*B)``.

    Reachability by repeated squaring of ``A | I``: ``ceil(log2(n - 1))`` boolean products.
    """
    n = link.shape[0]
    eye = jnp.eye(n, dtype=bool).reshape((n, n) + (1,) * (link.ndim - 2))
    reach = (link | eye).astype(link.dtype if link.dtype != bool else jnp.float32)
    for _ in range(max(1, math.ceil(math.log2(max(n - 1, 1))))):
        reach = (jnp.einsum("ij...,jk...->ik...", reach, reach) > 0).astype(reach.dtype)
    pair_active = rmask[:, None] & rmask[None]
    return jnp.all((reach > 0) | ~pair_active, axis=(0, 1))


def update(ms: MetricState, k: Kinematics, k_next: Kinematics, geo: Geometry, w: World,
           t, p: Params) -> MetricState:
    """Fold one step (state ``k`` at time ``t`` and its geometry) into the accumulators."""
    mp, g, dt = p.metric, p.gains, p.sim.dt
    rmask = w.rmask
    n_active = jnp.maximum(rmask.sum(0), 1)
    # reaching the target
    dtx, dty = k.px - w.tx, k.py - w.ty
    at_goal = jnp.all((dtx * dtx + dty * dty <= mp.goal_radius**2) | ~rmask, axis=0)
    t_reach = jnp.where(at_goal & jnp.isinf(ms.t_reach), t, ms.t_reach)
    # formation
    n = k.px.shape[0]
    upper = jnp.triu(jnp.ones((n, n), bool), 1).reshape((n, n) + (1,) * (k.px.ndim - 1))
    pair_active = rmask[:, None] & rmask[None] & upper
    link_u = geo.link & upper
    connected = _connected(geo.link, rmask)
    formed_t = jnp.where(connected & jnp.isinf(ms.formed_t), t, ms.formed_t)
    formed = t >= formed_t
    err2 = jnp.where(link_u, (geo.pair_d - g.r0) ** 2, 0.0).sum((0, 1))
    fe_sum = ms.fe_sum + jnp.where(formed, err2, 0.0)
    fe_cnt = ms.fe_cnt + jnp.where(formed, link_u.sum((0, 1)), 0)
    take_ref = ~ms.ref_set & (t >= formed_t + mp.settle_time)
    ref_d = jnp.where(take_ref, geo.pair_d, ms.ref_d)
    ref_link = jnp.where(take_ref, link_u, ms.ref_link)
    ref_set = ms.ref_set | take_ref
    sd2 = jnp.where(ref_link, (geo.pair_d - ref_d) ** 2, 0.0).sum((0, 1))
    sd_sum = ms.sd_sum + jnp.where(ref_set, sd2, 0.0)
    sd_cnt = ms.sd_cnt + jnp.where(ref_set, ref_link.sum((0, 1)), 0)
    # distances and collisions
    min_pair = jnp.minimum(ms.min_pair, jnp.where(pair_active, geo.pair_d, jnp.inf).min((0, 1)))
    gap = geo.obs_d - mp.robot_radius - mp.obstacle_radius
    min_clear = jnp.minimum(ms.min_clear, jnp.where(geo.obs_active, gap, jnp.inf).min((0, 1)))
    contact_rr = pair_active & (geo.pair_d < 2 * mp.robot_radius)
    contact_ro = geo.obs_active & (gap < 0)
    onsets = (contact_rr & ~ms.contact_rr).sum((0, 1)) + (contact_ro & ~ms.contact_ro).sum((0, 1))
    # travel and stalling
    step = jnp.sqrt((k_next.px - k.px) ** 2 + (k_next.py - k.py) ** 2)
    path = ms.path + jnp.where(rmask, step, 0.0).sum(0) / n_active
    cvx = jnp.where(rmask, k.vx, 0.0).sum(0) / n_active
    cvy = jnp.where(rmask, k.vy, 0.0).sum(0) / n_active
    slow = (cvx * cvx + cvy * cvy < mp.stall_speed**2) & ~at_goal
    stall_run = jnp.where(slow, ms.stall_run + dt, 0.0)
    return MetricState(
        t_reach=t_reach, formed_t=formed_t, ref_set=ref_set, ref_d=ref_d, ref_link=ref_link,
        fe_sum=fe_sum, fe_cnt=fe_cnt, sd_sum=sd_sum, sd_cnt=sd_cnt,
        conn_steps=ms.conn_steps + connected, min_pair=min_pair, min_clear=min_clear,
        contact_rr=contact_rr, contact_ro=contact_ro,
        collisions=ms.collisions + onsets.astype(jnp.int32), path=path,
        stall_run=stall_run, stall_max=jnp.maximum(ms.stall_max, stall_run),
        nonfinite=ms.nonfinite,
    )


def finalize(ms: MetricState, k: Kinematics, w: World, p: Params, n_steps: int,
             is_trap) -> Metrics:
    """Turn accumulators into :class:`Metrics` (``k``: final state)."""
    reached = jnp.isfinite(ms.t_reach)
    rmask = w.rmask
    n_active = jnp.maximum(rmask.sum(0), 1)
    cx = jnp.where(rmask, k.px, 0.0).sum(0) / n_active - w.tx
    cy = jnp.where(rmask, k.py, 0.0).sum(0) / n_active - w.ty

    def rms(s, c):
        return jnp.where(c > 0, jnp.sqrt(s / jnp.maximum(c, 1)), jnp.nan)

    return Metrics(
        reached=reached,
        time_to_target=jnp.where(reached, ms.t_reach, jnp.nan),
        escaped=jnp.where(is_trap > 0, reached.astype(ms.path.dtype), jnp.nan),
        formed_time=jnp.where(jnp.isfinite(ms.formed_t), ms.formed_t, jnp.nan),
        formation_error=rms(ms.fe_sum, ms.fe_cnt),
        shape_distortion=rms(ms.sd_sum, ms.sd_cnt),
        connectivity=ms.conn_steps / n_steps,
        min_pair_distance=ms.min_pair,
        collisions=ms.collisions,
        min_obstacle_clearance=ms.min_clear,
        path_length=ms.path,
        stalled=ms.stall_max >= p.metric.stall_time,
        final_distance=jnp.sqrt(cx * cx + cy * cy),
        nonfinite=ms.nonfinite,
    )
