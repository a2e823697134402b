"""Smooth surrogates of the non-differentiable metrics, and the rollout that returns them.

The metrics of :mod:`swarm_jax.metrics` split three ways for autodiff:

* **smooth** (differentiable almost everywhere; :data:`SMOOTH_METRICS`): ``final_distance``,
  ``formation_error``, ``formation_error_max``, ``shape_distortion``, ``path_length``,
  ``min_pair_distance``, ``min_obstacle_clearance``, ``max_speed``, ``max_accel``,
  ``swept_angle``. A ``min`` or ``max`` over time has a subgradient (the active step's).
  Their derivatives are finite everywhere, coincident robots and obstacles included (every
  square root, division and angle behind them uses the double ``where``; tested).
* **piecewise constant** (:data:`NONSMOOTH_METRICS`): ``reached``, ``success``, ``escaped``,
  ``collisions``, ``time_to_target``, ``links_time``, ``formed_time``, ``first_turn_time``,
  ``first_turn_direction``, ``first_leftward_time``, ``motion_direction`` (an angle sampled
  once, with a jump at +-180), ``passed_side``, ``connectivity``,
  ``connectivity_after_formed``, ``overspeed_time``,
  ``within_limits``, ``implausible``, ``stalled``, ``nonfinite``. Their
  derivative is zero almost everywhere and undefined at the jumps: it says nothing, so
  :func:`swarm_jax.sensitivity.sensitivities` reports NaN for them, never 0.
* **surrogates** (:data:`SURROGATES`), smooth stand-ins computed here, with a softening length
  ``smooth`` (distance units, default 5):

  - ``soft_target_distance`` (for ``reached`` / ``time_to_target``): the time average, over the
    samples every ``metric_every`` steps, of ``smooth * softplus((D(t) - goal_radius) / smooth)``
    where ``D(t) = smooth * logsumexp_i(d_i(t) / smooth)`` is a soft maximum over the active
    robots of their distance to the target. It is about 0 once every robot is in the goal disc
    and grows with how far and how long the swarm stays out: a swarm that reaches sooner scores
    lower.
  - ``soft_collision`` (for ``collisions``): ``smooth * softplus((2 robot_radius -
    min_pair_distance) / smooth) + smooth * softplus(-min_obstacle_clearance / smooth)``, a soft
    hinge on the closest approach; it rises steeply as the swarm comes into contact.

Gradients are taken in forward mode (``jax.jvp`` / ``jax.jacfwd``): memory does not grow with
the number of steps (reverse mode through 8000 steps would store every step's residuals), and
masked entries stay finite (the force laws use the double ``where``; forward mode never
multiplies an unselected branch's infinite derivative by zero).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

import jax
import jax.numpy as jnp

from swarm_jax.fields import safe_norm
from swarm_jax.metrics import METRIC_NAMES
from swarm_jax.params import ModelOptions, Params, SimOptions
from swarm_jax.rollout import make_rollout
from swarm_jax.scenarios import Scenario

SMOOTH_METRICS: tuple[str, ...] = tuple(m for m in (
    "final_distance", "formation_error", "formation_error_max", "shape_distortion",
    "path_length", "min_pair_distance", "min_obstacle_clearance", "max_speed", "max_accel",
    "swept_angle",
) if m in METRIC_NAMES)
NONSMOOTH_METRICS: tuple[str, ...] = tuple(m for m in METRIC_NAMES if m not in SMOOTH_METRICS)
SURROGATES: tuple[str, ...] = ("soft_target_distance", "soft_collision")
DIFFERENTIABLE: tuple[str, ...] = SMOOTH_METRICS + SURROGATES
ALL_OUTPUTS: tuple[str, ...] = METRIC_NAMES + SURROGATES
DEFAULT_SMOOTH = 5.0


def soft_target_distance(traj, scn: Scenario, goal_radius, smooth: float) -> jax.Array:
    """Time-averaged soft excess distance of the swarm to the goal disc: ``(*B)``.

    ``traj.px, traj.py``: ``(*B, T, n)``; ``traj.t``: ``(*B, T)``; ``scn`` leaves ``(*B, n)``.
    """
    tx = scn.target_x[..., None] + scn.target_vx[..., None] * traj.t  # (*B, T)
    ty = scn.target_y[..., None] + scn.target_vy[..., None] * traj.t
    d = safe_norm(traj.px - tx[..., None], traj.py - ty[..., None])  # (*B, T, n)
    mask = jnp.broadcast_to(scn.robot_mask[..., None, :], d.shape)
    d_max = smooth * jax.nn.logsumexp(jnp.where(mask, d / smooth, -1e30), axis=-1)
    excess = smooth * jax.nn.softplus((d_max - goal_radius[..., None]) / smooth)
    return excess.mean(-1)


def soft_collision(min_pair, min_clear, robot_radius, smooth: float) -> jax.Array:
    """Soft hinge on the closest robot-robot and robot-obstacle approach: ``(*B)``."""
    pair = smooth * jax.nn.softplus((2 * robot_radius - min_pair) / smooth)
    finite = jnp.isfinite(min_clear)  # inf when there is no obstacle
    clear = jnp.where(finite, min_clear, 0.0)
    obst = jnp.where(finite, smooth * jax.nn.softplus(-clear / smooth), 0.0)
    return pair + obst


def make_evaluate(model: ModelOptions, sim: SimOptions,
                  smooth: float = DEFAULT_SMOOTH) -> Callable[[Params, Scenario], dict]:
    """Factory of ``evaluate(params, scn) -> {name: (*B)}``: every metric of
    :class:`swarm_jax.metrics.Metrics` plus the :data:`SURROGATES`.

    The trajectory is recorded every ``metric_every`` steps (for ``soft_target_distance``)
    whatever ``sim.record_every`` says; the batch layout is the rollout's (params leaves
    scalars or ``(*B)``, scenario leaves ``(*B, n)``).
    """
    rollout = make_rollout(model, dataclasses.replace(sim, record_every=sim.metric_every))

    def evaluate(params: Params, scn: Scenario) -> dict:
        metrics, traj, _ = rollout(params, scn)
        out = {k: getattr(metrics, k) for k in METRIC_NAMES}
        dtype = scn.robot_x.dtype
        batch = scn.robot_x.shape[:-1]
        goal = jnp.broadcast_to(jnp.asarray(params.metric.goal_radius, dtype), batch)
        rr = jnp.broadcast_to(jnp.asarray(params.metric.robot_radius, dtype), batch)
        out["soft_target_distance"] = soft_target_distance(traj, scn, goal, smooth)
        out["soft_collision"] = soft_collision(out["min_pair_distance"],
                                               out["min_obstacle_clearance"], rr, smooth)
        return out

    return evaluate


def finite_mean(x: jax.Array, ok: jax.Array) -> tuple[jax.Array, jax.Array]:
    """Mean of ``x`` over the entries where ``ok`` and ``x`` is finite, and their count.

    NaN (and its derivative) in the left-out entries never reaches the result; the mean of
    nothing is NaN. ``x, ok``: ``(..., S)``, reduced over the last axis.
    """
    x = jnp.asarray(x, jnp.result_type(float))
    good = ok & jnp.isfinite(x)
    n = good.sum(-1)
    s = jnp.where(good, x, 0.0).sum(-1)
    return jnp.where(n > 0, s / jnp.maximum(n, 1), jnp.nan), n
