"""The pair path: where the step and the metrics find their pairs, dense or in neighbour lists.

Every pair sum of the model (the obstacle term of eq. 11, the link term of eq. 21) and of the
metrics (closest pairs, links, the sensed obstacles) runs either over every pair of the
scenario (:class:`Dense`, O(N M + N^2)) or over each robot's neighbour lists (:class:`Lists`,
:mod:`swarm_jax.neighbours`, O(N K)). Both have one interface, what the functional step
(:mod:`swarm_jax.swarm`) and the rollout's scan (:mod:`swarm_jax.rollout`) call, in the
robots-first layout (``k``: :class:`~swarm_jax.controller.Kinematics` ``(n, *B)``):

    path = pair_path(model, sim, params, w0, controller, own)   # Dense or Lists, by sim
    near = path.init(k0)                   # what the path carries: None, or the lists
    ms = path.init_metrics(k0, w0)         # the metrics' accumulators for this path
    near = path.refresh(near, k, t)        # the lists made complete for the state k
    k, near = path.advance(k, i, t, near)  # one step of eq. (1) from step i (time t)
    s = path.sample(prev, k, w, near, t)   # the fast metrics' view of a step
    ms = path.slow(ms, k, w, t, near)      # the slow metrics at a sample
    path.overflow(near)                    # (*B) int32 bits of neighbours.OVERFLOW, or None

As jax-md's neighbour lists are allocated and updated by one pair, and brax's pipelines share
one ``init``/``step`` signature: the dense path's ``init`` carries nothing and its ``refresh``
does nothing (no operation is traced, so the dense programs are what they were before the
lists existed). The force laws are the same code on both paths (:mod:`swarm_jax.controller`:
a slot slice broadcasts as a dense slice does).
"""

# (no postponed annotations here, as in the modules whose NamedTuples these methods take)
from collections.abc import Callable

import jax
import jax.numpy as jnp

from swarm_jax import metrics as M
from swarm_jax import neighbours as N
from swarm_jax.controller import PAPER, Controller, Kinematics, World, apply
from swarm_jax.dynamics import INTEGRATORS, SATURATIONS, rk4_looped
from swarm_jax.params import Integrator, ModelOptions, Params, Saturation, SimOptions


def world_at(w0: World, t) -> World:
    """Moving obstacles and target (eqs. 9, 11: ``v_o``, ``v_t``) advanced to time ``t``."""
    return w0._replace(ox=w0.ox + w0.ovx * t, oy=w0.oy + w0.ovy * t,
                       tx=w0.tx + w0.tvx * t, ty=w0.ty + w0.tvy * t)


def advance(model: ModelOptions, integrator: Integrator = "semi_implicit_euler",
            controller: Controller = PAPER, saturation: Saturation = "hard") -> Callable:
    """``advance(k, i, params, w0, own=None) -> Kinematics``: one step of eq. (1) from step
    ``i`` under ``controller`` (default the paper's law; ``own`` its own params) on the dense
    path, in the robots-first layout (``k``: :class:`~swarm_jax.controller.Kinematics`
    ``(n, *B)``, ``w0``: :func:`swarm_jax.swarm.world`, params leaves scalars or ``(*B)``).
    ``saturation``: how the limits are imposed (``SimOptions.saturation``)."""
    integrate, sat = INTEGRATORS[integrator], SATURATIONS[saturation]

    def advance_(k: Kinematics, i, params: Params, w0: World, own=None) -> Kinematics:
        t = i.astype(k.p.real.dtype) * params.sim.dt

        def accel(k, t):
            return apply(controller, k, world_at(w0, t), params, own, model)

        return integrate(accel, k, t, params.sim, sat)

    return advance_


class Dense:
    """Every pair of the scenario: the sums over every obstacle and every robot. Carries
    nothing (``near`` is ``None`` throughout), and hands the control law no pair sources,
    which it reads as every obstacle and every robot
    (:func:`swarm_jax.controller.every_obstacle`, :func:`~swarm_jax.controller.every_robot`).

    ``model``, ``sim`` (its integrator, saturation and ``metric_every``), ``p`` (leaves
    scalars or ``(*B)``), ``w0`` (the world at ``t = 0``), ``controller`` and its ``own``
    params: what the step reads."""

    def __init__(self, model: ModelOptions, sim: SimOptions, p: Params, w0: World,
                 controller: Controller = PAPER, own=None):
        self.sim, self.p, self.w0, self.own = sim, p, w0, own
        self.step = advance(model, sim.integrator, controller, sim.saturation)

    def init(self, k: Kinematics) -> None:
        return None

    def init_metrics(self, k: Kinematics, w: World) -> M.MetricState:
        return M.init(k, w)

    def refresh(self, near: None, k: Kinematics, t) -> None:
        return near

    def advance(self, k: Kinematics, i, t, near: None) -> tuple[Kinematics, None]:
        # the step's time is taken from i inside (as swarm_jax.step computes it), not from t
        return self.step(k, i, self.p, self.w0, self.own), near

    def sample(self, prev: Kinematics, k: Kinematics, w: World, near: None, t) -> M.StepSample:
        return M.sample_step(prev, k, w)

    def slow(self, ms: M.MetricState, k: Kinematics, w: World, t, near: None) -> M.MetricState:
        return M.update_slow(ms, k, w, t, self.p, self.sim.metric_every)

    def overflow(self, near: None) -> None:
        return None


class Lists:
    """Each robot's neighbour lists (:mod:`swarm_jax.neighbours`), carried as
    :class:`swarm_jax.neighbours.Near` and sized by ``sim.capacities`` (static), with
    ``sim.neighbour_skin``. Arguments as :class:`Dense`'s.

    ``refresh`` makes the lists complete for the state ``k`` at time ``t`` (with RK4, for the
    step about to be taken as well); ``advance`` integrates over them (RK4's stages 2-4 as a
    loop, :func:`swarm_jax.dynamics.rk4_looped`: the same numbers at about 4 Euler steps'
    cost) and flags an RK4 stage that left the skin; ``overflow`` gives the bits of every
    variant that outgrew the capacities (its results are not to be used:
    :func:`swarm_jax.neighbours.rerun_overflows`).
    """

    def __init__(self, model: ModelOptions, sim: SimOptions, p: Params, w0: World,
                 controller: Controller = PAPER, own=None):
        if sim.capacities is None:
            raise ValueError("sim.neighbours='cells' needs sim.capacities: size them with "
                             "swarm_jax.neighbours.resolve(sim, scenario, params), or use "
                             "swarm_jax.simulate")
        self.model, self.sim, self.p, self.w0 = model, sim, p, w0
        self.controller, self.own = controller, own
        self.caps, self.skin = sim.capacities, sim.neighbour_skin
        self.rk4 = sim.integrator == "rk4"
        self.integrate = INTEGRATORS[sim.integrator]
        self.sat = SATURATIONS[sim.saturation]

    def init(self, k: Kinematics) -> N.Near:
        return N.init(k, self.w0, self.p, self.caps, self.skin)

    def init_metrics(self, k: Kinematics, w: World) -> M.MetricState:
        # the reference links are kept as slots of the robot lists
        return M.init(k, w, self.caps.robot_slots)

    def refresh(self, near: N.Near, k: Kinematics, t) -> N.Near:
        guard = 0.0
        if self.rk4:  # the stages lie between states: allow for the step about to be taken
            v2 = jnp.where(self.w0.rmask, k.vx * k.vx + k.vy * k.vy, 0.0)
            guard = N.RK4_GUARD * self.p.sim.dt * (jnp.sqrt(jnp.max(v2, axis=0))
                                                   + near.o_speed)
        return N.refresh(near, k, self.w0, t, self.p, self.caps, self.skin, guard)

    def advance(self, k: Kinematics, i, t, near: N.Near) -> tuple[Kinematics, N.Near]:
        def accel(kk, tt):
            w = world_at(self.w0, tt)
            return apply(self.controller, kk, w, self.p, self.own, self.model,
                         N.obstacle_slots(near, tt), N.robot_slots(near, kk, w))

        if not self.rk4:
            return self.integrate(accel, k, t, self.p.sim, self.sat), near

        def check(kk, tt, overflow):  # every stage state must lie within the skin too
            return N.flag_stage(near._replace(overflow=overflow), kk, self.w0, tt,
                                self.skin).overflow

        # the stages as a loop: unrolled, each stage's gathers recompute the stage before
        k_new, overflow = rk4_looped(accel, k, t, self.p.sim, self.sat, check, near.overflow)
        return k_new, near._replace(overflow=overflow)

    def sample(self, prev: Kinematics, k: Kinematics, w: World, near: N.Near,
               t) -> M.StepSample:
        return M.sample_near(prev, k, w, N.obstacle_slots(near, t), N.robot_slots(near, k, w),
                             self.p)

    def slow(self, ms: M.MetricState, k: Kinematics, w: World, t,
             near: N.Near) -> M.MetricState:
        return M.update_slow_near(ms, k, w, t, self.p, self.sim.metric_every,
                                  N.obstacle_slots(near, t), near.lists.obstacle,
                                  N.robot_slots(near, k, w))

    def overflow(self, near: N.Near) -> jax.Array:
        return near.overflow


#: The path of each ``sim.neighbours`` once decided (``auto`` is decided by the drivers from
#: the scenario's size, :func:`swarm_jax.neighbours.resolve`; undecided, it runs dense).
PATHS = {"dense": Dense, "auto": Dense, "cells": Lists}


def pair_path(model: ModelOptions, sim: SimOptions, p: Params, w0: World,
              controller: Controller = PAPER, own=None) -> Dense | Lists:
    """The pair path ``sim.neighbours`` names (:data:`PATHS`), for these params (leaves
    scalars or ``(*B)``) and this world at ``t = 0``."""
    return PATHS[sim.neighbours](model, sim, p, w0, controller, own)
