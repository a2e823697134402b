"""Rollouts: ``lax.scan`` over the swarm step, metrics reduced in the carry.

``make_rollout(model, sim)`` closes over the static options and returns a pure function
``rollout(params, scenario) -> (Metrics, Trajectory | None)``; jit it (or use :func:`simulate`).

Inputs are batch-major as a user holds them (a batch of scenarios from ``vmap`` over keys has
leaves ``(V, n)``; params leaves ``(V,)`` or scalars, broadcast). Inside, the batch moves to the
minor axis once, before the scan, and the step runs on ``(n, V)`` arrays (see
:mod:`swarm_jax.controller`). ``batching="vmap"`` instead ``vmap``s the single-swarm rollout:
same numbers, kept as the reference and for comparison (``benchmarks/``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import partial
from typing import Literal

import jax
import jax.numpy as jnp
from jax import lax

from swarm_jax import metrics as M
from swarm_jax.controller import Kinematics, World, control_input
from swarm_jax.dynamics import INTEGRATORS
from swarm_jax.params import ModelOptions, Params, SimOptions, as_arrays
from swarm_jax.scenarios import Scenario


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Trajectory:
    """Decimated record, batch-major: ``t (*B, T)``; ``px, py, vx, vy (*B, T, n)``.

    Sample ``j`` is the state after ``(j + 1) * record_every`` steps.
    """

    t: jax.Array
    px: jax.Array
    py: jax.Array
    vx: jax.Array
    vy: jax.Array


def _minor(x: jax.Array) -> jax.Array:
    """``(*B, n) -> (n, *B)``."""
    return jnp.moveaxis(x, -1, 0)


def _world(scn: Scenario, t) -> World:
    """The scenario in minor-batch layout, moving obstacles and target taken at time ``t``."""
    return World(
        ox=_minor(scn.obstacle_x) + _minor(scn.obstacle_vx) * t,
        oy=_minor(scn.obstacle_y) + _minor(scn.obstacle_vy) * t,
        ovx=_minor(scn.obstacle_vx), ovy=_minor(scn.obstacle_vy),
        omask=_minor(scn.obstacle_mask), c_or=_minor(scn.rotation_dir),
        tx=scn.target_x + scn.target_vx * t, ty=scn.target_y + scn.target_vy * t,
        tvx=scn.target_vx, tvy=scn.target_vy, rmask=_minor(scn.robot_mask),
    )


def make_rollout(model: ModelOptions, sim: SimOptions,
                 batching: Literal["minor_axis", "vmap"] = "minor_axis") -> Callable:
    """Factory of the pure rollout function for the given static options."""
    integrate = INTEGRATORS[sim.integrator]

    def rollout(params: Params, scn: Scenario):
        batch = scn.robot_x.shape[:-1]
        dtype = scn.robot_x.dtype
        p = jax.tree_util.tree_map(lambda x: jnp.broadcast_to(jnp.asarray(x, dtype), batch),
                                   params)
        n, m = scn.n_robots, scn.n_obstacles
        k0 = Kinematics(_minor(scn.robot_x), _minor(scn.robot_y),
                        jnp.zeros((n,) + batch, dtype), jnp.zeros((n,) + batch, dtype))
        ms0 = M.init(n, m, batch, dtype)
        rmask = _minor(scn.robot_mask)

        def accel(k, t):
            return control_input(k, _world(scn, t), p.gains, model)

        def step(carry, i):
            k, ms = carry
            t = i.astype(dtype) * p.sim.dt
            k_new, geo = integrate(accel, k, t, p.sim)
            ok = jnp.all(jnp.stack([jnp.isfinite(a) | ~rmask for a in k_new]), axis=(0, 1))
            k_new = Kinematics(*(jnp.where(ok, a, b) for a, b in zip(k_new, k, strict=True)))
            ms = M.update(ms, k, k_new, geo, _world(scn, t), t, p)._replace(
                nonfinite=ms.nonfinite | ~ok)
            return (k_new, ms), None

        def record(carry, chunk):
            carry, _ = lax.scan(step, carry, chunk)
            return carry, carry[0]

        steps = jnp.arange(sim.n_steps)
        carry = (k0, ms0)
        traj = None
        if sim.record_every:
            n_rec = sim.n_steps // sim.record_every
            head = steps[: n_rec * sim.record_every].reshape(n_rec, sim.record_every)
            carry, rec = lax.scan(record, carry, head)
            carry, _ = lax.scan(step, carry, steps[n_rec * sim.record_every:])
            t_rec = (jnp.arange(1, n_rec + 1) * sim.record_every).astype(dtype)
            back = lambda a: jnp.moveaxis(a, (0, 1), (-2, -1))  # (T, n, *B) -> (*B, T, n)  # noqa: E731
            traj = Trajectory(t=p.sim.dt[..., None] * t_rec,
                              px=back(rec.px), py=back(rec.py), vx=back(rec.vx), vy=back(rec.vy))
        else:
            carry, _ = lax.scan(step, carry, steps)
        k_end, ms = carry
        t_end = jnp.asarray(sim.n_steps, dtype) * p.sim.dt
        metrics = M.finalize(ms, k_end, _world(scn, t_end), p, sim.n_steps, scn.is_trap)
        return metrics, traj

    if batching == "vmap":
        def vmapped(params: Params, scn: Scenario):
            batch = scn.robot_x.shape[:-1]
            params = jax.tree_util.tree_map(
                lambda x: jnp.broadcast_to(jnp.asarray(x, scn.robot_x.dtype), batch), params)
            return jax.vmap(rollout)(params, scn)

        return vmapped
    if batching != "minor_axis":
        raise ValueError(f"batching must be 'minor_axis' or 'vmap', got {batching!r}")
    return rollout


@partial(jax.jit, static_argnames=("model", "sim", "batching"))
def _simulate(params, scn, model, sim, batching):
    return make_rollout(model, sim, batching)(params, scn)


def simulate(params: Params, scn: Scenario, model: ModelOptions = ModelOptions(),
             sim: SimOptions = SimOptions(), batching: str = "minor_axis"):
    """Jitted rollout of one scenario or a batch: ``(Metrics, Trajectory | None)``.

    Parameters are validated first (:func:`swarm_jax.params.validate_params`).
    """
    from swarm_jax.params import validate_params

    validate_params(params)
    return _simulate(as_arrays(params, scn.robot_x.dtype), scn, model, sim, batching)
