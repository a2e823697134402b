"""Double-integrator dynamics of eq. (1), ``p' = v, v' = u``, with optional limits.

Integrators take an acceleration function ``accel(kin, t) -> u`` (complex ``(n, *B)``, see
:mod:`swarm_jax.controller`) and return the next :class:`~swarm_jax.controller.Kinematics`.
Limits: ``|u| <= u_max`` on every evaluation, ``|v| <= v_max`` after every step (the paper's
"limited velocity"); ``inf`` disables them. How a limit is imposed is a modelling choice
(``SimOptions.saturation``, :data:`SATURATIONS`): ``hard`` the norm clamp :func:`clip_norm` (the
default of every result), ``smooth`` the differentiable :func:`smooth_norm` on ``u`` and
:func:`smooth_knee` on ``v``, for gradient work (under the clamp, the magnitude of a saturated
input or velocity passes no derivative).
"""

from __future__ import annotations

from collections.abc import Callable

import jax.numpy as jnp
from jax import lax

from swarm_jax.controller import Kinematics
from swarm_jax.params import SimParams


def clip_norm(z, limit):
    """Scale ``z`` down to magnitude ``limit`` where it is longer; identity for ``inf``.

    ``min(1, limit / |z|)`` with one ``rsqrt`` of one use: an expensive value with several
    users (``|z|`` compared, then divided) is a buffer of its own on XLA:CPU, and every such
    buffer re-derives ``z``, here the whole control law.
    """
    r2 = z.real * z.real + z.imag * z.imag
    over = r2 > limit * limit
    # double where: no inf or NaN in the unused branch, for values and for derivatives
    return z * jnp.where(over, limit * lax.rsqrt(jnp.where(over, r2, 1.0)), 1.0)


def smooth_norm(z, limit):
    """``z limit / sqrt(limit^2 + |z|^2)``: a smooth saturation of the magnitude of ``z``
    (complex, any shape) to below ``limit``; identity for ``inf``.

    Equal to ``z`` to first order for ``|z| << limit`` (``z (1 - |z|^2 / (2 limit^2) + ...)``)
    and tending to ``limit`` for ``|z| >> limit``; smooth at ``z = 0`` (no norm is taken) and
    its derivative never vanishes. Along ``z`` it falls as ``(limit / |z|)^3``, not
    exponentially as ``tanh`` would: far beyond the limit some gradient is left.
    """
    r2 = z.real * z.real + z.imag * z.imag
    finite = jnp.isfinite(limit)
    lim = jnp.where(finite, limit, 1.0)  # double where: no inf or NaN in the unused branch
    return z * jnp.where(finite, lim * lax.rsqrt(lim * lim + r2), 1.0)


#: Where the smooth velocity limit leaves the identity, as a fraction of ``v_max``.
KNEE = 0.9


def smooth_knee(z, limit, knee: float = KNEE):
    """The identity up to ``|z| = knee limit``, then ``knee limit + w x / sqrt(1 + x^2)``
    with ``w = (1 - knee) limit``, ``x = (|z| - knee limit) / w``: below ``limit``, tending to
    it, once differentiable, with a derivative that never vanishes; identity for ``inf``.

    For the velocity, a state the limit is applied to on every step: a map that shrinks every
    value (:func:`smooth_norm`) would act as a drag, and the swarm would settle near
    ``(2 v_max^2 u_max dt)^(1/3)`` (0.46 at the paper's limits, ``dt = 0.05``), far below
    ``v_max``. This one leaves every speed up to ``0.9 v_max`` alone; the swarm settles near
    ``knee v_max + (2 w^2 u_max dt)^(1/3)`` (1.9 at the paper's limits).
    """
    r2 = z.real * z.real + z.imag * z.imag
    finite = jnp.isfinite(limit)
    lim = jnp.where(finite, limit, 1.0)
    k, w = knee * lim, (1.0 - knee) * lim
    over = finite & (r2 > k * k)
    r = jnp.sqrt(jnp.where(over, r2, 1.0))  # double where: no NaN derivative where unused
    x = (r - k) / w
    return z * jnp.where(over, (k + w * x * lax.rsqrt(1.0 + x * x)) / r, 1.0)


#: How the limits are imposed (``SimOptions.saturation``): ``(on u, on v)``, each
#: ``f(z, limit) -> z`` limited. The input is recomputed at every evaluation, so its map may
#: shrink every value; the velocity's may not (:func:`smooth_knee`).
SATURATIONS: dict[str, tuple[Callable, Callable]] = {
    "hard": (clip_norm, clip_norm),
    "smooth": (smooth_norm, smooth_knee),
}


def _limited(accel, sim: SimParams, sat=clip_norm):
    return lambda k, t: sat(accel(k, t), sim.u_max)


def semi_implicit_euler(accel: Callable, k: Kinematics, t, sim: SimParams,
                        sat: tuple[Callable, Callable] = SATURATIONS["hard"]) -> Kinematics:
    """``v += u dt; p += v dt`` (symplectic for the conservative part of the field); ``sat``
    imposes the limits on ``u`` and on ``v`` (:data:`SATURATIONS`)."""
    v = sat[1](k.v + _limited(accel, sim, sat[0])(k, t) * sim.dt, sim.v_max)
    return Kinematics(k.p + v * sim.dt, v)


def rk4(accel: Callable, k: Kinematics, t, sim: SimParams,
        sat: tuple[Callable, Callable] = SATURATIONS["hard"]) -> Kinematics:
    """Classical fourth-order Runge-Kutta on ``(p, v)``; the velocity limit applies at the end
    (``sat`` imposes the limits on ``u`` and on ``v``, :data:`SATURATIONS`)."""
    f = _limited(accel, sim, sat[0])
    dt = sim.dt

    def shift(dp, dv, h):
        return Kinematics(k.p + dp * h, k.v + dv * h)

    a1 = f(k, t)
    k2 = shift(k.v, a1, dt / 2)
    a2 = f(k2, t + dt / 2)
    k3 = shift(k2.v, a2, dt / 2)
    a3 = f(k3, t + dt / 2)
    k4 = shift(k3.v, a3, dt)
    a4 = f(k4, t + dt)

    def comb(a, b, c, d):
        return (a + 2 * b + 2 * c + d) * (dt / 6)

    return Kinematics(k.p + comb(k.v, k2.v, k3.v, k4.v),
                      sat[1](k.v + comb(a1, a2, a3, a4), sim.v_max))


def rk4_looped(accel: Callable, k: Kinematics, t, sim: SimParams,
               sat: tuple[Callable, Callable] = SATURATIONS["hard"],
               check: Callable | None = None, aux=None) -> tuple[Kinematics, object]:
    """:func:`rk4`'s arithmetic, operation for operation, with stages 2-4 as a ``lax.scan``
    of three iterations: ``(next Kinematics, aux)``.

    For a field that gathers the stage state at other robots' indices (the neighbour lists'
    link term). Unrolled, XLA:CPU fuses the stage state ``k + h a`` -- ``a`` the whole
    previous stage's control law -- into every gather that reads it, so the law is computed
    again for every gathered slot (a step cost about 20x Euler's instead of 4x). The previous
    stage's ``(v, a)`` is here the loop's carry, which XLA writes to memory: a gather
    recomputes one multiply-add. ``check(kk, tt, aux) -> aux`` visits each of stages 2-4
    (``aux`` a pytree threaded through, e.g. the lists' overflow flags).
    """
    f = _limited(accel, sim, sat[0])
    dt = sim.dt
    # each stage's step from k and time offset, the values rk4 computes: dt / 2, dt / 2, dt
    hs = jnp.stack([jnp.asarray(dt) / 2, jnp.asarray(dt) / 2, jnp.asarray(dt)])

    a1 = f(k, t)

    def stage(carry, h):
        dp, dv, aux = carry
        kk = Kinematics(k.p + dp * h, k.v + dv * h)
        tt = t + h
        if check is not None:
            aux = check(kk, tt, aux)
        a = f(kk, tt)
        return (kk.v, a, aux), (kk.v, a)

    (_, _, aux), (vs, accs) = lax.scan(stage, (k.v, a1, aux), hs)

    def comb(a, b, c, d):
        return (a + 2 * b + 2 * c + d) * (dt / 6)

    return (Kinematics(k.p + comb(k.v, vs[0], vs[1], vs[2]),
                       sat[1](k.v + comb(a1, accs[0], accs[1], accs[2]), sim.v_max)), aux)


INTEGRATORS = {"semi_implicit_euler": semi_implicit_euler, "rk4": rk4}
