"""A search problem and its compiled population evaluators.

A :class:`Problem` holds the searched axes (bounds, log scales), the fixed base parameters, the
training scenarios, the static options and the objective weights. Strategies work in the *unit
cube*: ``u in [0, 1]^k`` maps to the axes (log axes geometrically), so one step size fits gains
of any scale.

:func:`make_population_evaluator` returns ``evaluate(x (P, k)) -> {objective: (P,)}`` that runs
the whole population over every training scenario in **one compiled call**: the ``P x S``
variants are flattened into the batch and each variant's point and scenario are gathered inside
the program by :func:`swarm_jax.sweep.make_chunk_fn` (``p_idx = v // S``, ``s_idx = v % S``).
:func:`make_surrogate_gradient` does the same through the differentiable rollout and returns
per-point gradients of a smooth surrogate loss (forward mode, one tangent per axis).

Infeasible points (breaking :func:`swarm_jax.params.param_violations`, e.g. ``c1 < c2``, or a
problem constraint) are never simulated: their slot runs a feasible stand-in and their objective
is ``inf`` with ``feasible = False``.
"""

from __future__ import annotations

import math
import os
from collections.abc import Callable
from dataclasses import dataclass, field

import jax
import jax.numpy as jnp
import numpy as np

from swarm_jax import scenarios as S
from swarm_jax.errors import SwarmJaxError
from swarm_jax.names import group as param_group
from swarm_jax.params import (
    ModelOptions,
    Params,
    SimOptions,
    as_arrays,
    flat_params,
    param_violations,
)
from swarm_jax.rollout import jit
from swarm_jax.search.objectives import Weights, point_objectives
from swarm_jax.space import Axis, constraint_holds
from swarm_jax.sweep import make_chunk_fn


class SearchError(SwarmJaxError):
    """A search that cannot run (bad bounds, budget, memory); the message names the key."""


@dataclass(frozen=True)
class Problem:
    """Everything that decides a search's numbers, except the strategy.

    ``axes``: searched parameters with ``low``/``high`` (and ``log``); ``scenarios``: the training
    batch, leaves ``(S, n)``; ``constraints``: expressions as in :mod:`swarm_jax.space`.
    """

    axes: tuple[Axis, ...]
    base: Params
    scenarios: S.Scenario
    model: ModelOptions
    sim: SimOptions
    weights: Weights = field(default_factory=Weights)
    constraints: tuple[str, ...] = ()
    smooth: float = 5.0  # softening length of the surrogates (distance units)

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(a.name for a in self.axes)

    @property
    def dim(self) -> int:
        return len(self.axes)

    @property
    def n_scenarios(self) -> int:
        return S.batch_size(self.scenarios)

    def to_unit(self, x: np.ndarray) -> np.ndarray:
        """``(P, k)`` parameter values -> unit-cube coordinates."""
        x = np.asarray(x, float)
        cols = []
        for j, a in enumerate(self.axes):
            if a.log:
                cols.append((np.log(x[:, j]) - math.log(a.low)) / math.log(a.high / a.low))
            else:
                cols.append((x[:, j] - a.low) / (a.high - a.low))
        return np.stack(cols, -1)

    def from_unit(self, u):
        """Unit-cube ``(P, k)`` -> parameter values (NumPy or JAX, differentiable)."""
        xp = jnp if isinstance(u, jax.Array) else np
        cols = []
        for j, a in enumerate(self.axes):
            if a.log:
                cols.append(a.low * xp.exp(u[:, j] * math.log(a.high / a.low)))
            else:
                cols.append(a.low + u[:, j] * (a.high - a.low))
        cols = [xp.clip(c, a.low, a.high) for c, a in zip(cols, self.axes, strict=True)]
        return xp.stack(cols, -1)  # clipped: exp(log(high)) may round past high

    def feasible(self, x: np.ndarray) -> np.ndarray:
        """``(P,)``: inside the bounds, every parameter rule and every constraint holds."""
        x = np.asarray(x, float)
        n = x.shape[0]
        flat = {k: np.broadcast_to(np.asarray(v, float), (n,)).copy()
                for k, v in flat_params(self.base).items()}
        for j, name in enumerate(self.names):
            flat[name] = x[:, j]
        ok = np.all(np.isfinite(x), -1)
        lo = np.array([a.low for a in self.axes])
        hi = np.array([a.high for a in self.axes])
        ok &= np.all((x >= lo - 1e-12 * np.abs(lo)) & (x <= hi + 1e-12 * np.abs(hi)), -1)
        for _, bad in param_violations(flat):
            ok &= ~bad
        for c in self.constraints:
            ok &= constraint_holds(c, flat, n, "search.space.constraints")
        return ok


def check_problem(problem: Problem, where: str = "search.space") -> float:
    """Refuse bad bounds before any compute; returns the feasible fraction of the box.

    Each axis needs finite ``low < high`` (log axes ``low > 0``); at least one of 4096 uniform
    samples of the box must satisfy the parameter rules and constraints.
    """
    if not problem.axes:
        raise SearchError(f"{where}.axes is empty: name at least one parameter to search")
    names = problem.names
    if len(set(names)) != len(names):
        raise SearchError(f"{where}.axes: a parameter appears twice: {list(names)}")
    for i, a in enumerate(problem.axes):
        a.check("uniform", f"{where}.axes[{i}]")
        if not a.high > a.low:
            raise SearchError(f"{where}.axes[{i}]: {a.name} needs low < high, got "
                              f"[{a.low}, {a.high}]")
        if param_group(a.name) != "gains":
            raise SearchError(f"{where}.axes[{i}]: only gains are searched, got {a.name!r}")
    u = np.random.default_rng(0).random((4096, problem.dim))
    frac = float(problem.feasible(problem.from_unit(u)).mean())
    if frac == 0.0:
        rules = ", ".join(problem.constraints) or "none"
        raise SearchError(
            f"{where}: infeasible bounds: no point of the box "
            f"{ {a.name: [a.low, a.high] for a in problem.axes} } satisfies the parameter rules "
            f"(-1 < c1 < c2, c2 > 0, positive gains) and constraints ({rules})")
    return frac


# ------------------------------------------------------------------------------------------
# Memory


def bytes_per_variant(problem: Problem, surrogate: bool = False) -> int:
    """Rough peak bytes of one variant (one point on one scenario) in a compiled call.

    Per step the rollout holds at most about 16 ``(n, m)`` and ``(n, n)`` temporaries (an upper
    bound: the fused step writes none of its pair terms, the slow metrics a few ``(n, n)``
    ones), the state and the metric accumulators (``(n, n)`` references); the surrogate path
    also records the trajectory every ``metric_every`` steps (4 ``(T, n)`` arrays) and carries
    one tangent per axis (forward mode). A factor 2 covers XLA's buffers for inputs and outputs.
    """
    scn = problem.scenarios
    n, m = scn.n_robots, scn.n_obstacles
    item = np.dtype(scn.robot_x.dtype).itemsize
    per = 16 * (n * m + n * n) + 40 * n + 8 * m + 64
    if surrogate:
        per += 4 * n * (problem.sim.n_steps // problem.sim.metric_every)
        per *= 1 + problem.dim
    return int(2 * item * per)


def default_memory_limit() -> int:
    """A quarter of the physical memory (the machine is shared)."""
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES") // 4)
    except (ValueError, OSError, AttributeError):
        return 4 << 30


def check_memory(problem: Problem, population: int, limit_bytes: int | None,
                 surrogate: bool = False, key: str = "search.population") -> int:
    """Refuse a population whose ``population x scenarios`` batch would not fit; returns bytes."""
    limit = default_memory_limit() if limit_bytes is None else int(limit_bytes)
    need = population * problem.n_scenarios * bytes_per_variant(problem, surrogate)
    if need > limit:
        raise SearchError(
            f"{key}={population} x {problem.n_scenarios} training scenarios needs about "
            f"{need / 2**30:.2f} GiB in one compiled call, over the limit of "
            f"{limit / 2**30:.2f} GiB (search.memory_limit_gb): lower {key} or the scenario count")
    return need


# ------------------------------------------------------------------------------------------
# Compiled evaluators


def _indices(population: int, n_s: int):
    v = np.arange(population * n_s)
    return jnp.asarray(v // n_s, jnp.int32), jnp.asarray(v % n_s, jnp.int32)


def _stand_in(problem: Problem, x: np.ndarray, ok: np.ndarray) -> np.ndarray:
    """Replace infeasible rows by a feasible one (the first feasible row, else the centre)."""
    if ok.all():
        return x
    if ok.any():
        fill = x[np.flatnonzero(ok)[0]]
    else:
        fill = problem.from_unit(np.full((1, problem.dim), 0.5))[0]
        if not problem.feasible(fill[None])[0]:
            u = np.random.default_rng(0).random((4096, problem.dim))
            cand = problem.from_unit(u)
            fill = cand[np.flatnonzero(problem.feasible(cand))[0]]
    return np.where(ok[:, None], x, fill[None])


OBJECTIVE_METRICS = ("reached", "collisions", "nonfinite", "formation_error", "time_to_target")

_CACHE: dict = {}


def _cached(kind: str, problem: Problem, population: int, factory):
    """One compiled evaluator per (problem, population): strategies and reports share it."""
    key = (kind, id(problem), population)
    hit = _CACHE.get(key)
    if hit is None or hit[0] is not problem:
        if len(_CACHE) >= 16:
            _CACHE.pop(next(iter(_CACHE)))
        hit = _CACHE[key] = (problem, factory())
    return hit[1]


def make_variant_evaluator(problem: Problem, population: int) -> Callable:
    """``evaluate(x (P', k)) -> ({metric: (P', S)}, feasible (P',))``: the raw per-scenario
    metrics the objectives need, one compiled call of ``population x S`` variants (padded with
    repeats; infeasible rows run a feasible stand-in and should be discarded)."""
    return _cached("variant", problem, population,
                   lambda: _make_variant_evaluator(problem, population))


def _make_variant_evaluator(problem: Problem, population: int) -> Callable:
    n_s = problem.n_scenarios
    chunk = make_chunk_fn(problem.model, problem.sim, problem.names)
    p_idx, s_idx = _indices(population, n_s)
    dtype = problem.scenarios.robot_x.dtype
    base = as_arrays(problem.base, dtype)
    names = problem.names

    @jit
    def run(x):
        pts = {k: x[:, j] for j, k in enumerate(names)}
        m = chunk(base, pts, problem.scenarios, p_idx, s_idx)
        return {k: getattr(m, k).reshape(population, n_s) for k in OBJECTIVE_METRICS}

    def evaluate(x: np.ndarray):
        x = np.asarray(x, float)
        k = x.shape[0]
        if k > population:
            raise ValueError(f"{k} points exceed the compiled population {population}")
        ok = problem.feasible(x)
        xs = _stand_in(problem, x, ok)
        xs = np.concatenate([xs, np.repeat(xs[-1:], population - k, 0)])
        m = {key: np.asarray(v)[:k] for key, v in run(jnp.asarray(xs, dtype)).items()}
        return m, ok

    return evaluate


def masked_objectives(m: dict, ok: np.ndarray, weights: Weights) -> dict:
    """:func:`point_objectives` of ``(P, S)`` metrics; rows not ``ok`` (infeasible) get
    ``objective = inf``, NaN elsewhere, and ``feasible = False``."""
    out = {key: np.asarray(v, float) for key, v in point_objectives(m, weights).items()}
    for key in out:
        out[key] = np.where(ok, out[key], np.inf if key == "objective" else np.nan)
    out["feasible"] = np.asarray(ok, bool)
    return out


def make_population_evaluator(problem: Problem, population: int) -> Callable:
    """``evaluate(x (P', k)) -> {name: (P',)}`` for ``P' <= population`` points, one compiled
    call of ``population x S`` variants (padded with repeats).

    Returns the objectives of :func:`swarm_jax.search.objectives.point_objectives` plus
    ``feasible`` (bool). Infeasible points get ``objective = inf`` and NaN elsewhere.
    """
    variants = make_variant_evaluator(problem, population)

    def evaluate(x: np.ndarray) -> dict:
        m, ok = variants(x)
        return masked_objectives(m, ok, problem.weights)

    return evaluate


def make_surrogate_gradient(problem: Problem, population: int) -> Callable:
    """``grad(u (P, k)) -> (loss (P,), dloss/du (P, k), objectives)`` in unit coordinates.

    The smooth loss of each point, averaged over the training scenarios (finite entries)::

        L = soft_target_distance / 100 + w_formation * formation_error / formation_scale
            + w_collision * soft_collision

    (:mod:`swarm_jax.search.surrogates`; weights from ``problem.weights``). Forward mode with
    a tangent per axis: a shared shift ``d`` of every point, ``L_p(u_p + d)``, has the Jacobian
    ``dL_p / du_p`` because variants are independent. The same rollout gives the true
    objectives (``objectives``, as :func:`make_population_evaluator`). Non-finite gradients are
    returned as 0 (the point is then only moved by the optimiser's state).
    """
    return _cached("surrogate", problem, population,
                   lambda: _make_surrogate_gradient(problem, population))


def _make_surrogate_gradient(problem: Problem, population: int) -> Callable:
    from swarm_jax.params import replace_flat
    from swarm_jax.search.surrogates import finite_mean, make_evaluate

    n_s = problem.n_scenarios
    evaluate = make_evaluate(problem.model, problem.sim, problem.smooth)
    p_idx, s_idx = _indices(population, n_s)
    dtype = problem.scenarios.robot_x.dtype
    base = as_arrays(problem.base, dtype)
    w = problem.weights
    names = problem.names
    scn = jax.tree_util.tree_map(lambda a: a[s_idx], problem.scenarios)

    def losses(d, u):
        x = problem.from_unit(u + d[None])
        params = replace_flat(base, **{k: x[p_idx, j] for j, k in enumerate(names)})
        out = evaluate(params, scn)
        out = {k: v.reshape(population, n_s) for k, v in out.items()}
        ok = ~out["nonfinite"]
        dist, _ = finite_mean(out["soft_target_distance"], ok)
        fe, _ = finite_mean(out["formation_error"], ok)
        col, _ = finite_mean(out["soft_collision"], ok)
        fe = jnp.where(jnp.isfinite(fe), fe, w.formation_scale)
        loss = dist / 100.0 + w.formation * fe / w.formation_scale + w.collision * col
        return loss, (loss, point_objectives(out, w))

    @jit
    def grad(u):
        jac, (loss, obj) = jax.jacfwd(losses, has_aux=True)(jnp.zeros(len(names), u.dtype), u)
        return loss, jnp.where(jnp.isfinite(jac), jac, 0.0), obj

    def run(u: np.ndarray):
        loss, g, obj = grad(jnp.asarray(u, dtype))
        obj = {k: np.asarray(v).astype(float) for k, v in obj.items()}
        ok = problem.feasible(problem.from_unit(np.asarray(u, float)))
        obj["objective"] = np.where(ok, obj["objective"], np.inf)
        obj["feasible"] = ok
        return np.asarray(loss, float), np.asarray(g, float), obj

    return run
