"""The control law of eq. (8), ``u_i = f_i^t + f_i^o + f_i^j``, for one swarm.

Layout: robots lead, batch axes trail. Robot arrays are ``(n, *B)``, obstacle arrays
``(m, *B)``, gains ``(*B)``. For one swarm ``B = ()``; for a batch of variants ``B = (V,)`` puts
the variants on the minor axis, where XLA vectorises them (``docs/architecture.md``).

Planar vectors that the step carries or returns are complex numbers ``z = x + iy``
(:class:`Kinematics`, the control input). The force laws stay the element-wise functions of
:mod:`swarm_jax.fields` on ``(x, y)`` components; only the results are packed. Why: XLA:CPU
emits one fused loop per output array, so an ``x`` and a ``y`` output would each recompute the
whole field that both depend on; one complex output computes it once.

The sums over pairs (over obstacles in eq. 11, over neighbours in eq. 21) are folds over the
*other* entity (:func:`swarm_jax.pairwise.fold`): each term is an element-wise function of
``(n, *B)`` arrays, so a block of terms becomes one fused loop.

Dense or near. A pair sum runs over a *pair source* (:class:`Slots`): the arrays of the
partners and the fold over them. Every force is short-ranged (eqs. 12-14: ``r_beta``; eq. 22:
``r_alpha``), so a source is either every obstacle (every robot) of the scenario, O(N M + N^2)
(:func:`every_obstacle`, :func:`every_robot`: arrays ``(m, *B)``), or each robot's neighbour
slots (built by :mod:`swarm_jax.neighbours`: arrays ``(K, n, *B)`` whose slot ``k`` of robot
``i`` holds one candidate partner). The term functions are the same code for both: a slot slice
is ``(n, *B)`` where a dense slice is ``(*B)``, and broadcasting does the rest. Which source a
step uses is the pair path's choice (:mod:`swarm_jax.paths`: ``Lists`` passes the slots,
``Dense`` passes none); a term given no source (``None``, the default) takes the dense one.
"""

# (no postponed annotations here: the NamedTuples' field types must be real objects for
# the API reference, which reads them from each tuple's generated __new__)
from collections.abc import Callable
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax

from swarm_jax import fields as F
from swarm_jax.pairwise import fold, over_robots, robot_sum
from swarm_jax.params import Gains, ModelOptions


class Kinematics(NamedTuple):
    """Robot positions ``p`` and velocities ``v``, complex ``x + iy``, each ``(n, *B)``."""

    p: jax.Array
    v: jax.Array

    @property
    def px(self) -> jax.Array:
        return self.p.real

    @property
    def py(self) -> jax.Array:
        return self.p.imag

    @property
    def vx(self) -> jax.Array:
        return self.v.real

    @property
    def vy(self) -> jax.Array:
        return self.v.imag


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


class Slots(NamedTuple):
    """The partners of every robot in a pair sum: a pair source.

    ``others``: the arrays the pair term reads, each ``(K, n, *B)`` on the neighbour path
    (slot ``k`` of robot ``i``; an empty slot is masked out, so that its term is an exact zero)
    or ``(m, *B)`` for every partner of the scenario (``every``: :func:`every_obstacle`,
    :func:`every_robot`). ``fold(term, others)`` sums ``term`` over the slots: ``(n, *B)``.
    ``robot_sum``: the sum over robots of the shared obstacle term (eq. 11).
    """

    others: tuple
    fold: Callable = fold
    robot_sum: Callable = robot_sum
    every: bool = False


def every_obstacle(w: World) -> Slots:
    """The dense source of the obstacle term: every obstacle of ``w`` (``ox, oy, ovx, ovy,
    omask, c_or``, each ``(m, *B)``), folded in index order."""
    return Slots((w.ox, w.oy, w.ovx, w.ovy, w.omask, w.c_or), every=True)


def every_robot(k: Kinematics, w: World) -> Slots:
    """The dense source of the link term: every robot (index ``j``, ``px, py, vx, vy`` and
    mask, each ``(n, *B)``; ``j`` is ``(n,)``), folded in index order."""
    # the indices host constants, so that ``i != j`` is decided while tracing: as a traced
    # compare it did not change inside the scan and XLA hoisted it out, a kernel per robot
    return Slots((np.arange(k.p.shape[0]), k.px, k.py, k.vx, k.vy, w.rmask), every=True)


def target_term(k: Kinematics, w: World, g: Gains):
    """``f_i^t`` of eq. (9) and the field ``F_i^t`` alone (needed by eq. 19). Each ``(n, *B)``."""
    ftx, fty = F.target_attraction(k.px - w.tx, k.py - w.ty, g)
    dvx, dvy = F.target_damping(k.vx - w.tvx, k.vy - w.tvy, g)
    return (ftx + dvx, fty + dvy), (ftx, fty)


def obstacle_term(k: Kinematics, w: World, g: Gains, field_t, opts: ModelOptions,
                  slots: Slots | None = None, robots: Slots | None = None) -> jax.Array:
    """``f_i^o`` of eq. (11): repulsion (14) + rotation (15)-(20) + damping, shared by the swarm.

    Returns the term for every robot, complex ``(n, *B)``. ``slots``: the obstacles' source,
    each robot's candidate obstacles (``ox, oy`` at time t, ``ovx, ovy, omask, c_or``, each
    ``(K, n, *B)``); ``None``: every obstacle of ``w`` (:func:`every_obstacle`). ``robots``:
    each robot's candidate neighbours (the link term's source), read by the ``neighbourhood``
    reading only; ``None``: every robot.
    """
    ftx, fty = field_t
    slots = every_obstacle(w) if slots is None else slots
    sum_over, sum_robots, obstacles = slots.fold, slots.robot_sum, slots.others

    def sensed_repulsion(ox, oy, omask):
        d, inv, nx, ny = F.unit(k.px - ox, k.py - oy)
        c = F.sensed(d, g) & w.rmask & omask  # c_k^o, eq. (13)
        return nx, ny, c, jnp.where(c, F.repulsive_magnitude(d, inv, g), 0.0)

    def repulsion(ox, oy, omask):  # F_k^op of eq. (14)
        nx, ny, _, mag = sensed_repulsion(ox, oy, omask)
        return lax.complex(mag * nx, mag * ny)

    # sum over the sensed obstacles of F_op, per robot: the "sum_sensed" reading of F_top
    rep = None
    if opts.rotation and opts.rotation_gain_force != "per_obstacle":
        rep = sum_over(repulsion, (obstacles[0], obstacles[1], obstacles[4]))

    def field(ox, oy, ovx, ovy, omask, c_or):
        nx, ny, c, mag = sensed_repulsion(ox, oy, omask)
        fx, fy = mag * nx, mag * ny
        if opts.rotation:
            norx, nory = F.rotation_direction(nx, ny, c_or)
            if opts.rotation_gain_force == "per_obstacle":  # reading 5a
                # F_op lies along n, perpendicular to n_or: F_top . n_or = F_t . n_or, and
                # ||F_op|| = |mag|. Exact identities that save a square root per pair.
                dot = ftx * norx + fty * nory
                if opts.rotation_gain_norm == "sum_of_norms":  # row 5b
                    norm = F.safe_norm(ftx, fty) + jnp.abs(mag)
                else:
                    norm = F.safe_norm(ftx + fx, fty + fy)
            else:
                sx, sy = ftx + rep.real, fty + rep.imag
                dot = sx * norx + sy * nory
                if opts.rotation_gain_norm == "sum_of_norms":
                    norm = F.safe_norm(ftx, fty) + F.safe_norm(rep.real, rep.imag)
                else:
                    norm = F.safe_norm(sx, sy)
            wgain = jnp.where(c, F.rotational_gain(dot, norm, g), 0.0)  # w_k^o c_k^o, eq. (15)
            fx, fy = fx + wgain * norx, fy + wgain * nory
        # eq. (11) damping k_kv^o c_k^o (v_k - v_o); its sign is a switch (reading 3),
        # k_ov = 0 by default
        damp = jnp.where(c, F.signed(opts.obstacle_damping_sign, g.k_ov), 0.0)
        return lax.complex(fx + damp * (k.vx - ovx), fy + damp * (k.vy - ovy))

    per_robot = sum_over(field, obstacles)
    if opts.obstacle_sum == "own":
        return per_robot
    if opts.obstacle_sum == "neighbourhood":
        return neighbourhood_mean(per_robot, k, w, g, robots)
    # shared sensing: every robot gets the same term (reading 2)
    shared = sum_robots(per_robot)
    if opts.obstacle_sum == "mean":
        shared = shared / jnp.maximum(w.rmask.sum(0), 1)
    return jnp.broadcast_to(shared, per_robot.shape)


def neighbourhood_mean(z: jax.Array, k: Kinematics, w: World, g: Gains,
                       robots: Slots | None = None) -> jax.Array:
    """The mean of the per-robot terms ``z`` (complex ``(n, *B)``) over each robot's
    neighbourhood in the link graph: the robots ``j`` with ``c_i^j`` of eq. (22)
    (``||p_i - p_j|| <= r_alpha``, :func:`swarm_jax.fields.linked`, ``j`` active), robot ``i``
    itself included. Complex ``(n, *B)``; 0 for a padded robot.

    The ``neighbourhood`` reading of eq. (11) (reading 2). Why a mean over the neighbourhood:
    a robot's own repulsion is divided by the size of its neighbourhood (at most the robots
    within ``r_alpha``, a handful in a formation), not by the size of the swarm, so it keeps
    its weight however large the swarm grows, as the sum over the swarm does not (that
    multiplies every robot's repulsion by N) and the mean over the swarm does not (that divides
    it by N). What a robot senses reaches the robots it is linked to, as information travels
    through a formation. With every robot linked to every other (the paper's 4 robots in
    formation) it is the ``mean`` reading: the same sum in the same robot order
    (:func:`swarm_jax.pairwise.robot_sum`) over the same count.

    ``robots``: the link term's neighbour slots (``j`` (-1 empty), ``px, py, vx, vy, mask`` of
    the partner, each ``(K, n, *B)``; they hold every robot within ``r_alpha``, itself
    excluded): robot ``i`` first, then its slots in their order. ``None`` (or
    :func:`every_robot`): a masked sum over every robot ``j`` in index order (an ``(n, n)``
    sum as an ordered fold over the robots, :func:`swarm_jax.pairwise.over_robots`, whose
    operands are written once, so that the per-robot field is not recomputed for every
    ``j``). The two sources take two algorithms, not one fold: the dense sum reads ``z`` in
    place, the slots gather it in a loop (below), and they add robot ``i`` in another order.
    """
    dt = k.px.dtype
    if robots is None or robots.every:
        n = k.p.shape[0]
        me = jnp.arange(n).reshape((n,) + (1,) * (k.p.ndim - 1))

        def add(acc, j, pxj, pyj, mj, zj):
            d = F.unit(k.px - pxj, k.py - pyj)[0]
            c = ((me == j) | F.linked(d, g)) & w.rmask & mj
            return acc[0] + jnp.where(c, zj, 0.0), acc[1] + c.astype(dt)

        total, count = over_robots(add, (jnp.zeros_like(z), jnp.zeros(z.shape, dt)),
                                   jnp.arange(n), k.px, k.py, w.rmask, z)
    else:
        from swarm_jax.neighbours import take  # (neighbours imports this module)

        j, pxj, pyj, _, _, mj = robots.others
        at = jnp.maximum(j, 0)

        def member(pxj, pyj, mj, zr, zi):
            d = F.unit(k.px - pxj, k.py - pyj)[0]
            c = F.linked(d, g) & w.rmask & mj
            return lax.complex(jnp.where(c, zr, 0.0), jnp.where(c, zi, 0.0)), c.astype(dt)

        # z gathered slot by slot in a loop: z is the loop's operand, which XLA writes to
        # memory once. Gathered outside a loop, XLA:CPU fuses the whole obstacle sum producing
        # z into each gather, computing it again for every slot (3-4x the step of ``mean``).
        zr, zi = lax.map(lambda a: (take(z.real, a), take(z.imag, a)), at)
        near, count = robots.fold(member, (pxj, pyj, mj, zr, zi),
                                  lambda a, b: (a[0] + b[0], a[1] + b[1]))
        total = jnp.where(w.rmask, z, 0.0) + near
        count = w.rmask.astype(dt) + count
    return total / jnp.maximum(count, 1.0)


def link_term(k: Kinematics, w: World, g: Gains, kd, slots: Slots | None = None) -> jax.Array:
    """``f_i^j`` of eq. (21): link forces (24) and damping over the neighbours, complex
    ``(n, *B)``. ``slots``: the neighbours' source, each robot's candidate neighbours (index
    ``j``, ``px, py, vx, vy`` and mask of robot ``j``, each ``(K, n, *B)``); ``None``: every
    robot (:func:`every_robot`)."""
    n = k.p.shape[0]
    me = np.arange(n).reshape((n,) + (1,) * (k.p.ndim - 1))  # host constants (every_robot)

    def link(j, pxj, pyj, vxj, vyj, mj):
        d, inv, nx, ny = F.unit(k.px - pxj, k.py - pyj)
        c = F.linked(d, g) & (me != j) & w.rmask & mj  # c_i^j, eq. (22)
        mag = jnp.where(c, F.link_magnitude(d, inv, kd, g), 0.0)
        damp = jnp.where(c, g.k_jv, 0.0)
        return lax.complex(mag * nx - damp * (k.vx - vxj), mag * ny - damp * (k.vy - vyj))

    slots = every_robot(k, w) if slots is None else slots
    return slots.fold(link, slots.others)


def control_input(k: Kinematics, w: World, g: Gains, opts: ModelOptions,
                  obstacles: Slots | None = None, robots: Slots | None = None) -> jax.Array:
    """``u_i`` of eq. (8) for every robot, complex ``(n, *B)`` (0 for padded robots).

    ``obstacles``, ``robots``: the sources of the obstacle and the link term (:class:`Slots`;
    the neighbour path's, :mod:`swarm_jax.neighbours`); ``None``: every obstacle and every
    robot of the scenario (:func:`every_obstacle`, :func:`every_robot`)."""
    (tx, ty), field_t = target_term(k, w, g)
    fo = obstacle_term(k, w, g, field_t, opts, obstacles, robots)
    fl = link_term(k, w, g, F.link_kd(g, opts), robots)
    return lax.complex(jnp.where(w.rmask, tx + fo.real + fl.real, 0.0),
                       jnp.where(w.rmask, ty + fo.imag + fl.imag, 0.0))


# --------------------------------------------------------------------------------------------
# The control law as an argument of the step: the paper's law of eq. (8) or the user's own.


class Controller(NamedTuple):
    """A control law for the step, the rollout and :func:`swarm_jax.simulate`.

    ``law(k, w, params, own, model) -> u``: ``k`` the swarm's :class:`Kinematics` ``(n, *B)``,
    ``w`` the sensed :class:`World` at the step's time (robots-first, obstacles ``(m, *B)``),
    ``params`` the :class:`~swarm_jax.params.Params` (leaves scalars or ``(*B)``), ``own`` the
    law's own params pytree (passed as given, shared by the batch: ``jax.vmap`` over it for a
    batch of them), ``model`` the static reading; returns the control input, complex ``(n, *B)``
    (0 for padded robots: ``w.rmask``). Pure and traceable; the actuator limits, the
    integrators and every metric apply to its ``u`` as to the paper's.

    ``neighbour_lists``: the law also takes ``obstacles=`` and ``robots=`` slots
    (:class:`Slots`) on the neighbour path; a law without them sees the whole world there too.
    ``value_switches``: the law takes the reading's value switches
    (:data:`swarm_jax.params.VALUE_SWITCHES`) as traced numbers too
    (:class:`~swarm_jax.params.TracedValues`), as the paper's does
    (:func:`swarm_jax.fields.link_kd`, :func:`swarm_jax.fields.signed`): a study then runs the
    readings that differ in them alone with one program. A law without it gets them static,
    one program per reading.
    ``name`` is recorded beside results. Hashable (a static argument): define ``law`` once, at
    module level, so that a second ``Controller`` of it reuses the compiled program.
    """

    name: str
    law: Callable
    neighbour_lists: bool = False
    value_switches: bool = False


def paper_law(k: Kinematics, w: World, params, own, opts: ModelOptions,
              obstacles: Slots | None = None, robots: Slots | None = None) -> jax.Array:
    """The paper's law, eq. (8) (:func:`control_input`), with the gains of ``params``; ``own``
    unused. Complex ``(n, *B)``."""
    return control_input(k, w, params.gains, opts, obstacles, robots)


#: The paper's control law, the default of every step, rollout and sweep.
PAPER = Controller("paper", paper_law, neighbour_lists=True, value_switches=True)


def apply(controller: Controller, k: Kinematics, w: World, params, own, opts: ModelOptions,
          obstacles: Slots | None = None, robots: Slots | None = None) -> jax.Array:
    """``u`` of ``controller`` (complex ``(n, *B)``), with the neighbour slots where it takes
    them."""
    if controller.neighbour_lists and (obstacles is not None or robots is not None):
        return controller.law(k, w, params, own, opts, obstacles=obstacles, robots=robots)
    return controller.law(k, w, params, own, opts)
