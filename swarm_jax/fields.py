"""Force laws of the paper, one small pure function per pair (robot-target, robot-obstacle,
robot-robot).

Vectors are passed as separate ``x`` and ``y`` component arrays, and every function is
element-wise: it works on scalars (one pair, the readable reference), and on arrays of any shape
by broadcasting, e.g. ``(n_robots, n_obstacles, batch)``. This is the layout the batched rollout
uses (batch on the minor axis, see ``docs/architecture.md``); keeping the laws element-wise means
the same code serves both.

Singularities (a robot on the target, on an obstacle, or on another robot) go through
:func:`safe_norm` and ``jnp.where`` on both the branch and its argument, so values and gradients
stay finite.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from swarm_jax.params import Gains, ModelOptions

Array = jnp.ndarray

_TINY = 1e-12


def safe_norm(x: Array, y: Array) -> Array:
    """``sqrt(x^2 + y^2)`` with value 0 and zero gradient at the origin (double ``where``)."""
    r2 = x * x + y * y
    ok = r2 > _TINY
    return jnp.where(ok, jnp.sqrt(jnp.where(ok, r2, 1.0)), 0.0)


def safe_inverse(d: Array, ok: Array) -> Array:
    """``1/d`` where ``ok``, else 0; ``d`` is never divided where ``ok`` is false."""
    return jnp.where(ok, 1.0 / jnp.where(ok, d, 1.0), 0.0)


def unit(dx: Array, dy: Array) -> tuple[Array, Array, Array, Array]:
    """``(d, inv, nx, ny)``: length, its inverse and the unit vector of ``(dx, dy)``.

    One square root and one division per pair; ``inv``, ``nx`` and ``ny`` are 0 at the origin.
    """
    r2 = dx * dx + dy * dy
    ok = r2 > _TINY
    inv = jnp.where(ok, jax.lax.rsqrt(jnp.where(ok, r2, 1.0)), 0.0)
    return r2 * inv, inv, dx * inv, dy * inv


# ------------------------------------------------------------------------------------------
# Target term, eqs. (9)-(10)


def target_attraction(dx: Array, dy: Array, g: Gains) -> tuple[Array, Array]:
    """Attractive field ``F_i^t`` of eq. (10) (with reading 1: ``p_i - p_t``).

    ``dx, dy = p_i - p_t``. Inside ``r_tau`` it is a linear spring ``-k_tp/r_tau (p_i - p_t)``,
    outside a constant-magnitude pull ``-k_tp (p_i - p_t)/||p_i - p_t||``; continuous at
    ``r_tau``.
    """
    d = safe_norm(dx, dy)
    inside = d < g.r_tau
    scale = jnp.where(inside, g.k_tp / g.r_tau, g.k_tp * safe_inverse(d, ~inside))
    return -scale * dx, -scale * dy


def target_damping(dvx: Array, dvy: Array, g: Gains) -> tuple[Array, Array]:
    """Damping term of eq. (9): ``-k_tv (v_i - v_t)``; ``dvx, dvy = v_i - v_t``."""
    return -g.k_tv * dvx, -g.k_tv * dvy


# ------------------------------------------------------------------------------------------
# Obstacle term, eqs. (11)-(20)


def sensed(d: Array, g: Gains) -> Array:
    """``c_k^o`` of eq. (13): obstacle within the sensing range ``r_beta`` (eq. 12)."""
    return d <= g.r_beta


def repulsive_magnitude(d: Array, inv: Array, g: Gains) -> Array:
    """Signed magnitude of eq. (14) along ``n_k^o`` (positive = away from the obstacle).

    ``(1/d - 1/r_beta) k_op / d^2 - k_od (d - r_beta)`` inside ``r_beta``, 0 outside and at
    ``d = 0`` (a robot on the obstacle has no defined direction; the metrics count the event).
    ``inv`` is ``1/d`` (0 at 0), from :func:`unit`.
    """
    mag = (inv - 1.0 / g.r_beta) * g.k_op * inv * inv - g.k_od * (d - g.r_beta)
    return jnp.where(sensed(d, g) & (d > 0), mag, 0.0)


def repulsive_force(dx: Array, dy: Array, g: Gains) -> tuple[Array, Array]:
    """``F_k^op`` of eq. (14); ``dx, dy = p_k - p_o``."""
    d, inv, nx, ny = unit(dx, dy)
    mag = repulsive_magnitude(d, inv, g)
    return mag * nx, mag * ny


def rotation_direction(nx: Array, ny: Array, c_or: Array) -> tuple[Array, Array]:
    """Unit vector ``n_k^or`` of eq. (16) from ``n_k^o = (nx, ny)`` (reading 4).

    ``n_or = c_or ((y_k - y_o)/d, -(x_k - x_o)/d) = c_or (ny, -nx)``: ``n`` turned by -90
    degrees, clockwise for ``c_or = +1`` (eq. 17), counter-clockwise for ``c_or = -1``. A robot
    due east of an obstacle is pushed south when ``c_or = 1``.
    """
    # -(c_or nx), not (-c_or) nx: the same number (negation is exact), but c_or does not
    # change inside the scan, and XLA hoisted each obstacle's -c_or out of it as a kernel of
    # its own (one per obstacle)
    return c_or * ny, -(c_or * nx)


def rotational_gain(dot: Array, norm: Array, g: Gains) -> Array:
    """``w_k^o = (1 + c) ||F_top||`` of eqs. (18)-(20).

    ``dot = F_top . n_or`` and ``norm = ||F_top||`` (or, under the ``sum_of_norms`` reading of
    reading 5b, ``||F_t|| + ||F_op||``). ``c = c1`` when the angle between ``F_top`` and
    ``n_or`` lies in ``[0, pi/2)``, i.e. when ``dot > 0`` (row 6), else ``c2``.
    """
    return (1.0 + jnp.where(dot > 0, g.c1, g.c2)) * norm


def rotational_force(dx: Array, dy: Array, ftop_x: Array, ftop_y: Array, c_or: Array,
                     g: Gains) -> tuple[Array, Array]:
    """``F_k^or = w c n_or`` of eq. (15) for one obstacle, given ``F_top`` (literal reading)."""
    d, _, nx, ny = unit(dx, dy)
    norx, nory = rotation_direction(nx, ny, c_or)
    w = rotational_gain(ftop_x * norx + ftop_y * nory, safe_norm(ftop_x, ftop_y), g)
    w = jnp.where(sensed(d, g) & (d > 0), w, 0.0)
    return w * norx, w * nory


# ------------------------------------------------------------------------------------------
# Link term, eqs. (21)-(25)


#: ``k_d`` by reading 7, in the order of :data:`swarm_jax.params.LinkKd`.
_LINK_KD = {
    "eq25_printed": lambda g: g.k_2j * (g.r1 - g.r0) * g.r0**2 / g.k_1j - g.k_1j / g.r1,
    "eq24_zero_at_r1": lambda g: g.k_2j * (g.r1 - g.r0) * g.r1**2 / g.k_1j - g.k_1j / g.r1,
    "zero_at_r0": lambda g: -g.k_1j / g.r0,
}


def link_kd(g: Gains, opts: ModelOptions) -> Array:
    """The balance constant ``k_d`` under the reading ``opts.link_kd`` (reading 7).

    * ``eq25_printed``: ``k_2j (r1 - r0) r0^2 / k_1j - k_1j / r1`` (eq. 25 as printed);
    * ``eq24_zero_at_r1``: ``k_2j (r1 - r0) r1^2 / k_1j - k_1j / r1`` (eq. 24 solved for a
      zero of the force at ``d = r1``);
    * ``zero_at_r0``: ``-k_1j / r0`` (the zero at ``r0`` that Sec. III-C describes; eq. 25
      with ``r1 = r0``).

    ``opts.link_kd_sign = "potential"`` returns ``-k_d``, so that the force keeps the sign the
    potential (23) implies while eq. (24)'s ``+k_d`` stays the written form.

    In a study's program the two switches are traced numbers
    (:class:`swarm_jax.params.TracedValues`): the formula's index and the sign ``+-1``; every
    formula is computed (a few scalars per variant) and one selected, the sign by a select too.
    """
    if isinstance(opts.link_kd, str):
        kd = _LINK_KD[opts.link_kd](g)
        return -kd if opts.link_kd_sign == "potential" else kd
    formulas = [law(g) for law in _LINK_KD.values()]
    kd = jnp.select([opts.link_kd == i for i in range(len(formulas) - 1)], formulas[:-1],
                    formulas[-1])
    return signed(opts.link_kd_sign, kd)


def signed(sign, x: Array) -> Array:
    """``sign * x`` for a sign ``+1`` or ``-1``: a Python number (a static switch) multiplies as
    written; a traced one selects ``x`` or ``-x``, so that no multiply joins the multiply-adds
    of the pair loops, which XLA:CPU may contract into FMAs (the same bits as the static
    program)."""
    if isinstance(sign, jax.Array):
        return jnp.where(sign < 0, -x, x)
    return sign * x


def link_magnitude(d: Array, inv: Array, kd: Array, g: Gains) -> Array:
    """Signed magnitude of eq. (24) along ``n_i^j`` (positive = repulsive), without ``c_i^j``.

    ``(k_1j/d + k_d) k_1j/d^2 - k_2j (d - r0)``; 0 at ``d = 0`` (coincident robots have no
    defined direction; the metrics count a collision). ``inv`` is ``1/d`` from :func:`unit`.
    """
    mag = (g.k_1j * inv + kd) * g.k_1j * inv * inv - g.k_2j * (d - g.r0)
    return jnp.where(d > 0, mag, 0.0)


def linked(d: Array, g: Gains) -> Array:
    """``c_i^j`` of eq. (22): robot j within the neighbour radius ``r_alpha`` (eq. 2)."""
    return d <= g.r_alpha


def link_force(dx: Array, dy: Array, kd: Array, g: Gains) -> tuple[Array, Array]:
    """``F_i^j`` of eq. (24) for a linked pair; ``dx, dy = p_i - p_j``. Equal and opposite."""
    d, inv, nx, ny = unit(dx, dy)
    mag = jnp.where(linked(d, g), link_magnitude(d, inv, kd, g), 0.0)
    return mag * nx, mag * ny
