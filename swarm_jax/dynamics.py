"""Double-integrator dynamics of eq. (1), ``p' = v, v' = u``, with optional limits.

Integrators take an acceleration function ``accel(kin, t) -> ((ux, uy), aux)`` and return the
next :class:`~swarm_jax.controller.Kinematics` and the ``aux`` of the first evaluation (the
geometry the metrics reuse). Limits: ``|u| <= u_max`` on every evaluation, ``|v| <= v_max`` after
every step (the paper's "limited velocity"); ``inf`` disables them.
"""

from __future__ import annotations

from collections.abc import Callable

import jax.numpy as jnp

from swarm_jax.controller import Kinematics
from swarm_jax.fields import safe_norm
from swarm_jax.params import SimParams


def clip_norm(x, y, limit):
    """Scale ``(x, y)`` down to magnitude ``limit`` where it is longer; identity for ``inf``."""
    n = safe_norm(x, y)
    scale = jnp.where(n > limit, limit / jnp.where(n > limit, n, 1.0), 1.0)
    return x * scale, y * scale


def _limited(accel, sim: SimParams):
    def f(k, t):
        (ux, uy), aux = accel(k, t)
        return clip_norm(ux, uy, sim.u_max), aux

    return f


def semi_implicit_euler(accel: Callable, k: Kinematics, t, sim: SimParams):
    """``v += u dt; p += v dt`` (symplectic for the conservative part of the field)."""
    (ux, uy), aux = _limited(accel, sim)(k, t)
    vx, vy = clip_norm(k.vx + ux * sim.dt, k.vy + uy * sim.dt, sim.v_max)
    return Kinematics(k.px + vx * sim.dt, k.py + vy * sim.dt, vx, vy), aux


def rk4(accel: Callable, k: Kinematics, t, sim: SimParams):
    """Classical fourth-order Runge-Kutta on ``(p, v)``; the velocity limit applies at the end."""
    f = _limited(accel, sim)
    dt = sim.dt

    def shift(base: Kinematics, dv, du, h):
        return Kinematics(base.px + h * dv[0], base.py + h * dv[1],
                          base.vx + h * du[0], base.vy + h * du[1])

    a1, aux = f(k, t)
    v1 = (k.vx, k.vy)
    k2 = shift(k, v1, a1, dt / 2)
    a2, _ = f(k2, t + dt / 2)
    v2 = (k2.vx, k2.vy)
    k3 = shift(k, v2, a2, dt / 2)
    a3, _ = f(k3, t + dt / 2)
    v3 = (k3.vx, k3.vy)
    k4 = shift(k, v3, a3, dt)
    a4, _ = f(k4, t + dt)
    v4 = (k4.vx, k4.vy)

    def comb(a, b, c, d):
        return (a + 2 * b + 2 * c + d) * (dt / 6)

    px = k.px + comb(v1[0], v2[0], v3[0], v4[0])
    py = k.py + comb(v1[1], v2[1], v3[1], v4[1])
    vx, vy = clip_norm(k.vx + comb(a1[0], a2[0], a3[0], a4[0]),
                       k.vy + comb(a1[1], a2[1], a3[1], a4[1]), sim.v_max)
    return Kinematics(px, py, vx, vy), aux


INTEGRATORS = {"semi_implicit_euler": semi_implicit_euler, "rk4": rk4}
