"""The control law of eq. (8), ``u_i = f_i^t + f_i^o + f_i^j``, for one swarm.

Layout: entity axes lead, batch axes trail. Robot arrays are ``(n, *B)``, obstacle arrays
``(m, *B)``, pair arrays ``(n, m, *B)`` / ``(n, n, *B)``, gains ``(*B)``. For one swarm ``B = ()``;
for a batch of variants ``B = (V,)`` puts the variants on the minor axis, where XLA vectorises
them (twice the throughput of ``vmap`` over a batch-major layout on CPU: ``docs/architecture.md``).
The force laws themselves are the element-wise functions of :mod:`swarm_jax.fields`.
"""

from __future__ import annotations

from typing import NamedTuple

import jax
import jax.numpy as jnp

from swarm_jax import fields as F
from swarm_jax.params import Gains, ModelOptions


class Kinematics(NamedTuple):
    """Robot positions and velocities, each ``(n, *B)``."""

    px: jax.Array
    py: jax.Array
    vx: jax.Array
    vy: jax.Array


class World(NamedTuple):
    """Scenario in the minor-batch layout, positions of moving things taken at time t.

    ox, oy, ovx, ovy, omask, c_or: (m, *B); tx, ty, tvx, tvy: (*B); rmask: (n, *B).
    """

    ox: jax.Array
    oy: jax.Array
    ovx: jax.Array
    ovy: jax.Array
    omask: jax.Array
    c_or: jax.Array
    tx: jax.Array
    ty: jax.Array
    tvx: jax.Array
    tvy: jax.Array
    rmask: jax.Array


class Geometry(NamedTuple):
    """By-products of the control law that the metrics reuse (no second distance computation).

    pair_d, link: (n, n, *B) robot-robot distance and ``c_i^j`` (active pairs, i != j);
    obs_d, obs_active: (n, m, *B) robot-obstacle distance and validity (both active).
    """

    pair_d: jax.Array
    link: jax.Array
    obs_d: jax.Array
    obs_active: jax.Array


def target_term(k: Kinematics, w: World, g: Gains):
    """``f_i^t`` of eq. (9) and the field ``F_i^t`` alone (needed by eq. 19). Each ``(n, *B)``."""
    ftx, fty = F.target_attraction(k.px - w.tx, k.py - w.ty, g)
    dvx, dvy = F.target_damping(k.vx - w.tvx, k.vy - w.tvy, g)
    return (ftx + dvx, fty + dvy), (ftx, fty)


def obstacle_term(k: Kinematics, w: World, g: Gains, field_t, opts: ModelOptions):
    """``f_i^o`` of eq. (11): repulsion (14) + rotation (15)-(20) + damping, shared by the swarm.

    Returns the term for every robot, ``(n, *B)`` each, the robot-obstacle distances and their
    validity mask.
    """
    d, inv, nx, ny = F.unit(k.px[:, None] - w.ox[None], k.py[:, None] - w.oy[None])
    active = w.rmask[:, None] & w.omask[None]
    c = F.sensed(d, g) & active  # c_k^o, eq. (13)
    mag = jnp.where(c, F.repulsive_magnitude(d, inv, g), 0.0)
    fx, fy = mag * nx, mag * ny  # F_k^op, eq. (14)
    if opts.rotation:
        ftx, fty = field_t[0][:, None], field_t[1][:, None]  # F_k^t(p_k), eq. (19)
        norx, nory = F.rotation_direction(nx, ny, w.c_or[None])
        if opts.rotation_gain_force == "per_obstacle":  # NOTES.md row 5a
            # F_op lies along n, perpendicular to n_or: F_top . n_or = F_t . n_or, and
            # ||F_op|| = |mag|. Exact identities that save a square root per pair.
            dot = ftx * norx + fty * nory
            if opts.rotation_gain_norm == "sum_of_norms":  # row 5b
                norm = F.safe_norm(ftx, fty) + jnp.abs(mag)
            else:
                norm = F.safe_norm(ftx + fx, fty + fy)
        else:
            sx, sy = ftx + fx.sum(1, keepdims=True), fty + fy.sum(1, keepdims=True)
            dot = sx * norx + sy * nory
            if opts.rotation_gain_norm == "sum_of_norms":
                norm = F.safe_norm(ftx, fty) + F.safe_norm(sx - ftx, sy - fty)
            else:
                norm = F.safe_norm(sx, sy)
        wgain = jnp.where(c, F.rotational_gain(dot, norm, g), 0.0)  # w_k^o c_k^o, eq. (15)
        fx, fy = fx + wgain * norx, fy + wgain * nory
    # eq. (11) damping k_kv^o c_k^o (v_k - v_o); its sign is a switch (NOTES.md row 3) and
    # k_ov = 0 by default. Kept inside the pair sum: one reduction per component is what
    # costs on CPU, not the element-wise terms.
    damp = jnp.where(c, opts.obstacle_damping_sign * g.k_ov, 0.0)
    fx = fx + damp * (k.vx[:, None] - w.ovx[None])
    fy = fy + damp * (k.vy[:, None] - w.ovy[None])
    per_robot_x, per_robot_y = fx.sum(1), fy.sum(1)  # sum over obstacles o
    if opts.obstacle_sum == "own":
        ox_, oy_ = per_robot_x, per_robot_y
    else:  # shared sensing: every robot gets the same term (NOTES.md row 2)
        ox_ = jnp.broadcast_to(per_robot_x.sum(0), per_robot_x.shape)
        oy_ = jnp.broadcast_to(per_robot_y.sum(0), per_robot_y.shape)
        if opts.obstacle_sum == "mean":
            n_active = jnp.maximum(w.rmask.sum(0), 1)
            ox_, oy_ = ox_ / n_active, oy_ / n_active
    return (ox_, oy_), d, active


def link_term(k: Kinematics, w: World, g: Gains, kd):
    """``f_i^j`` of eq. (21): link forces (24) and damping over the neighbours. ``(n, *B)`` each."""
    d, inv, nx, ny = F.unit(k.px[:, None] - k.px[None], k.py[:, None] - k.py[None])
    n = k.px.shape[0]
    eye = jnp.eye(n, dtype=bool).reshape((n, n) + (1,) * (k.px.ndim - 1))
    c = F.linked(d, g) & ~eye & w.rmask[:, None] & w.rmask[None]  # c_i^j, eq. (22)
    mag = jnp.where(c, F.link_magnitude(d, inv, kd, g), 0.0)
    damp = jnp.where(c, g.k_jv, 0.0)
    fx = (mag * nx - damp * (k.vx[:, None] - k.vx[None])).sum(1)
    fy = (mag * ny - damp * (k.vy[:, None] - k.vy[None])).sum(1)
    return (fx, fy), d, c


def control_input(k: Kinematics, w: World, g: Gains, opts: ModelOptions):
    """``u_i`` of eq. (8) for every robot, ``(n, *B)`` each, and the :class:`Geometry`."""
    (tx, ty), field_t = target_term(k, w, g)
    (ox, oy), obs_d, obs_active = obstacle_term(k, w, g, field_t, opts)
    (lx, ly), pair_d, link = link_term(k, w, g, F.link_kd(g, opts))
    ux = jnp.where(w.rmask, tx + ox + lx, 0.0)
    uy = jnp.where(w.rmask, ty + oy + ly, 0.0)
    return (ux, uy), Geometry(pair_d, link, obs_d, obs_active)
