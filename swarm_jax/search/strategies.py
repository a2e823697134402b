"""Search strategies: each evaluates a whole population in one compiled call per round.

All work in the unit cube of :class:`swarm_jax.search.problem.Problem` and spend a *budget* of
evaluations, one evaluation being one feasible parameter point run over every training scenario.

* ``grid``: successive refinement. Round 0 is a ``grid_num^k`` grid over the box; round ``r``
  a grid of the same size over a box ``shrink^r`` times the side, centred on the best point so
  far (shifted to stay inside). Minimum budget: one grid.
* ``random``, ``sobol``: uniform and scrambled-Sobol samples of the box (the samplers of
  :mod:`swarm_jax.space`), evaluated ``population`` at a time. Minimum: one population.
* ``es``: a separable evolution strategy (cross-entropy style): ``population`` samples
  ``m + sigma * z`` per generation, the best ``elite_fraction`` recombined with log-rank weights
  into the new mean, the per-axis step set from their spread (smoothed by half, floored at
  0.01). Minimum: two generations. Kept beside ``evosax``: it needs no dependency and, at 128
  evaluations over 5 seeds, its median ends lower than CMA-ES's with 2 axes and 0.2 % higher with 3
  (``docs/search.md``, the hand-written ES against evosax).
* ``evosax``: an evolution strategy of the evosax library (``algorithm``: ``CMA_ES``,
  ``Sep_CMA_ES``, ``SNES``, ...; the ``search`` extra), ``population`` samples per generation
  from its ask/tell interface, started at the centre of the cube with step ``sigma``, seeded
  with ``jax.random.key(seed)``. Its rank-based fitness shaping ranks rejected and diverged
  points (objective ``inf``) last. Minimum: two generations.
* ``optax``: gradient descent with an optax optimiser on the smooth surrogate loss of
  :func:`~swarm_jax.search.problem.make_surrogate_gradient`, multi-start: ``population`` starts
  (a Sobol design) optimised side by side in one batch. Minimum: two steps.
* ``es_grad``: the same optax optimisers driven by an evolution-strategy estimate of the gradient
  of the non-differentiable scalarised objective (escape rate included): per start,
  ``directions`` antithetic Gaussian pairs ``u +- sigma eps``, ``g = sum (J+ - J-) eps /
  (2 sigma directions)``; ``population`` starts. Minimum: two steps.

Constraints: points are clipped to the box (a projection). For ``random``/``sobol`` infeasible
samples (``c1 >= c2`` ...) are rejected and more are drawn; ``es`` and ``evosax`` resample them
(from the same distribution) up to 10 times, then reject them (objective ``inf``, not charged
to the budget); ``grid`` rejects them (its grid keeps a fixed shape); gradient steps that land
outside the feasible set are halved back towards the previous (feasible) point up to 8 times,
else the point stays.
"""

from __future__ import annotations

import contextlib
import functools
import importlib.util
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import numpy as np

from swarm_jax.errors import SwarmJaxError, check_seed
from swarm_jax.search.objectives import OBJECTIVE_NAMES, rank
from swarm_jax.search.problem import (
    Problem,
    SearchError,
    check_memory,
    check_problem,
    make_population_evaluator,
    make_surrogate_gradient,
)
from swarm_jax.space import Axis, Space

if TYPE_CHECKING:  # pandas is imported where a table is made: swarm-sim never needs it
    import pandas as pd

STRATEGIES: tuple[str, ...] = ("grid", "random", "sobol", "es", "evosax", "optax", "es_grad")
OPTIMIZERS: tuple[str, ...] = ("adam", "sgd", "adabelief", "rmsprop")
#: evosax algorithms built from (population, solution) alone, with an initial step ``std_init``
#: and rank-based fitness shaping (an ``inf`` objective ranks last). Not LM_MA_ES: in 2 to 3
#: dimensions its memory rates exceed 1 (c_c[0] = 4) and its second generation is NaN.
EVOSAX_ALGORITHMS: tuple[str, ...] = ("CMA_ES", "Sep_CMA_ES", "SNES", "xNES", "MA_ES",
                                      "CR_FM_NES", "SimpleES")
EVOSAX_MISSING = "search=evosax needs evosax, the `search` extra: pip install -e '.[search]'"


@dataclass(frozen=True)
class Strategy:
    """A strategy and its settings (the ``search`` config group has one file per name)."""

    name: str = "sobol"
    population: int = 32  # points per compiled call; optax / es_grad: number of starts
    grid_num: int = 5  # grid: points per axis per round
    shrink: float = 0.5  # grid: side factor per refinement round
    sigma: float = 0.2  # es: initial step; es_grad: smoothing radius (unit cube)
    elite_fraction: float = 0.5  # es
    optimizer: str = "adam"  # optax, es_grad
    learning_rate: float = 0.05  # optax, es_grad (unit cube per step)
    directions: int = 4  # es_grad: antithetic pairs per start
    algorithm: str = "CMA_ES"  # evosax: one of EVOSAX_ALGORITHMS
    seed: int = 0

    def check(self, dim: int) -> None:
        w = "search"
        try:
            check_seed(f"{w}.seed", self.seed)
        except SwarmJaxError as e:
            raise SearchError(str(e)) from None
        if self.name not in STRATEGIES:
            raise SearchError(f"{w}.name must be one of {list(STRATEGIES)}, got {self.name!r}")
        if self.population < 1:
            raise SearchError(f"{w}.population must be >= 1, got {self.population}")
        if self.name == "grid" and self.grid_num < 2:
            raise SearchError(f"{w}.grid_num must be >= 2, got {self.grid_num}")
        if not 0 < self.shrink < 1:
            raise SearchError(f"{w}.shrink must be in (0, 1), got {self.shrink}")
        if not self.sigma > 0:
            raise SearchError(f"{w}.sigma must be > 0, got {self.sigma}")
        if not 0 < self.elite_fraction <= 1:
            raise SearchError(f"{w}.elite_fraction must be in (0, 1], got {self.elite_fraction}")
        if self.name in ("es", "evosax") and self.population < 2:
            raise SearchError(f"{w}.population must be >= 2 for {self.name}, "
                              f"got {self.population}")
        if self.name == "evosax":
            if self.algorithm not in EVOSAX_ALGORITHMS:
                raise SearchError(f"{w}.algorithm must be one of {list(EVOSAX_ALGORITHMS)}, "
                                  f"got {self.algorithm!r}")
            if importlib.util.find_spec("evosax") is None:
                raise SearchError(EVOSAX_MISSING)
        if self.optimizer not in OPTIMIZERS:
            raise SearchError(f"{w}.optimizer must be one of {list(OPTIMIZERS)}, "
                              f"got {self.optimizer!r}")
        if not self.learning_rate > 0:
            raise SearchError(f"{w}.learning_rate must be > 0, got {self.learning_rate}")
        if self.directions < 1:
            raise SearchError(f"{w}.directions must be >= 1, got {self.directions}")

    def batch_size(self, dim: int) -> int:
        """Points per compiled call."""
        if self.name == "grid":
            return self.grid_num**dim
        if self.name == "es_grad":
            return self.population * 2 * self.directions
        return self.population

    def min_budget(self, dim: int) -> int:
        """The fewest evaluations for which the strategy does anything meaningful."""
        if self.name == "grid":
            return self.grid_num**dim
        if self.name in ("random", "sobol"):
            return self.population
        return 2 * self.batch_size(dim)


@dataclass
class History:
    """Every evaluated batch of a search, in order."""

    strategy: str
    names: tuple[str, ...]
    batches: list[tuple[int, np.ndarray, dict]] = field(default_factory=list)
    evaluations: int = 0
    infeasible: int = 0
    evaluate_seconds: float = 0.0  # wall time inside the compiled evaluator (rollouts)
    # called with the number of evaluations each batch adds (a progress bar's update)
    on_add: Callable[[int], None] | None = field(default=None, repr=False, compare=False)

    def add(self, round_: int, x: np.ndarray, obj: dict) -> None:
        self.batches.append((round_, np.asarray(x, float), obj))
        added = int(np.sum(obj["feasible"]))
        self.evaluations += added
        self.infeasible += int(np.sum(~obj["feasible"]))
        if self.on_add is not None:
            self.on_add(added)

    def frame(self) -> pd.DataFrame:
        """One row per evaluated point: ``round``, ``evaluation`` (1-based, feasible points),
        the axes, the objectives, ``feasible``; infeasible rows carry ``evaluation = 0``."""
        import pandas as pd

        frames = []
        count = 0
        for r, x, obj in self.batches:
            d = {"strategy": self.strategy, "round": r}
            feas = np.asarray(obj["feasible"], bool)
            ev = np.where(feas, count + np.cumsum(feas), 0)
            count += int(feas.sum())
            d["evaluation"] = ev
            for j, k in enumerate(self.names):
                d[k] = x[:, j]
            for k in OBJECTIVE_NAMES:
                d[k] = obj[k]
            d["feasible"] = feas
            frames.append(pd.DataFrame(d))
        return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()

    def best(self) -> pd.Series:
        df = self.frame()
        return df.iloc[rank(df["objective"].to_numpy())[0]]

    def convergence(self) -> pd.DataFrame:
        """Best objective so far against evaluations spent (one row per batch)."""
        import pandas as pd

        rows, best, count = [], np.inf, 0
        for r, _, obj in self.batches:
            count += int(np.sum(obj["feasible"]))
            o = np.asarray(obj["objective"], float)
            if np.isfinite(o).any():
                best = min(best, float(np.nanmin(np.where(np.isfinite(o), o, np.inf))))
            rows.append({"strategy": self.strategy, "round": r, "evaluations": count,
                         "best_objective": best})
        return pd.DataFrame(rows)


# ------------------------------------------------------------------------------------------


def _unit_axes(problem: Problem) -> tuple[Axis, ...]:
    return tuple(Axis(name=a.name, low=0.0, high=1.0) for a in problem.axes)


def _feasible_u(problem: Problem, u: np.ndarray) -> np.ndarray:
    return problem.feasible(problem.from_unit(np.clip(u, 0.0, 1.0)))


def _draw_feasible(problem: Problem, sampler: str, n: int, seed: int) -> np.ndarray:
    """``n`` feasible unit-cube points, in sampler order, rejecting infeasible ones."""
    out = []
    need, attempt = n, 0
    while need > 0:
        m = 1 << max(4, math.ceil(math.log2(max(2 * need, 2))))  # Sobol likes powers of 2
        pts = Space(_unit_axes(problem), sampler=sampler, n=m, seed=seed + 7919 * attempt)
        raw = pts.raw_points()
        u = np.stack([raw[a.name] for a in problem.axes], -1)
        u = u[_feasible_u(problem, u)]
        out.append(u[:need])
        need -= len(out[-1])
        attempt += 1
        if attempt > 50:
            raise SearchError("search.space: the feasible part of the box is too small to "
                              "sample; widen the bounds")
    return np.concatenate(out)


def _sample(problem, strategy, budget, evaluate, hist, sampler):
    u = _draw_feasible(problem, sampler, budget, strategy.seed)
    for r, i in enumerate(range(0, budget, strategy.population)):
        ub = u[i:i + strategy.population]
        hist.add(r, problem.from_unit(ub), evaluate(problem.from_unit(ub)))


def _grid(problem, strategy, budget, evaluate, hist):
    k, num = problem.dim, strategy.grid_num
    lo, hi = np.zeros(k), np.ones(k)
    best_u, best_j, r = None, np.inf, 0
    while hist.evaluations + num**k <= budget:
        axes = [np.linspace(lo[j], hi[j], num) for j in range(k)]
        u = np.stack([g.ravel() for g in np.meshgrid(*axes, indexing="ij")], -1)
        obj = evaluate(problem.from_unit(u))
        hist.add(r, problem.from_unit(u), obj)
        i = rank(obj["objective"])[0]
        if obj["objective"][i] < best_j:
            best_j, best_u = obj["objective"][i], u[i]
        if best_u is None:
            break  # nothing feasible evaluated: nowhere to refine
        r += 1
        half = 0.5 * strategy.shrink**r
        lo = np.clip(best_u - half, 0.0, 1.0 - 2 * half)
        hi = lo + 2 * half


def _resample_infeasible(problem, u: np.ndarray, redraw: Callable) -> np.ndarray:
    """Replace ``u``'s infeasible rows by ``redraw(bad)`` (the new rows for the mask ``bad``),
    up to 10 times; rows still infeasible stay, to be rejected by the evaluator."""
    for _ in range(10):
        bad = ~_feasible_u(problem, u)
        if not bad.any():
            break
        u[bad] = redraw(bad)
    return u


def _es(problem, strategy, budget, evaluate, hist):
    rng = np.random.default_rng(strategy.seed)
    k, lam = problem.dim, strategy.population
    mu = max(1, int(round(strategy.elite_fraction * lam)))
    w = np.log(mu + 0.5) - np.log(np.arange(1, mu + 1))
    w /= w.sum()
    mean = np.full(k, 0.5)
    sigma = np.full(k, strategy.sigma)
    r = 0
    while hist.evaluations + lam <= budget:
        def draw(n, m=mean, s=sigma):
            return np.clip(m + s * rng.standard_normal((n, k)), 0.0, 1.0)

        u = _resample_infeasible(problem, draw(lam), lambda bad: draw(bad.sum()))
        obj = evaluate(problem.from_unit(u))
        hist.add(r, problem.from_unit(u), obj)
        order = rank(obj["objective"])[:mu]
        if not np.isfinite(obj["objective"][order[0]]):
            break  # a whole generation rejected or diverged
        elite = u[order]
        new_mean = w @ elite
        spread = np.sqrt(w @ (elite - mean) ** 2)
        mean = new_mean
        sigma = np.maximum(0.5 * sigma + 0.5 * spread, 0.01)
        r += 1


@functools.lru_cache(maxsize=16)
def _evosax_algorithm(name: str, population: int, dim: int):
    """One instance per (algorithm, population, dim): its jitted ask/tell are keyed on the
    instance, so a new instance per search would compile them again."""
    import jax.numpy as jnp
    from evosax.algorithms import algorithms

    return algorithms[name](population_size=population, solution=jnp.zeros(dim))


def _evosax(problem, strategy, budget, evaluate, hist):
    import jax
    import jax.numpy as jnp

    k, lam = problem.dim, strategy.population
    es = _evosax_algorithm(strategy.algorithm, lam, k)
    params = es.default_params.replace(std_init=jnp.asarray(strategy.sigma))
    key, sub = jax.random.split(jax.random.key(strategy.seed))
    state = es.init(sub, jnp.full(k, 0.5), params)

    def redraw(bad):  # from the same distribution: a new ask of the current state
        nonlocal key
        key, sub = jax.random.split(key)
        x, _ = es.ask(sub, state, params)
        return np.clip(np.asarray(x, np.float32), 0.0, 1.0)[bad]

    r = 0
    while hist.evaluations + lam <= budget:
        key, sub = jax.random.split(key)
        x, state = es.ask(sub, state, params)
        # float32, as tell sees them: the evaluated points are the told points exactly
        u = _resample_infeasible(problem, np.clip(np.asarray(x, np.float32), 0.0, 1.0), redraw)
        ud = u.astype(float)
        obj = evaluate(problem.from_unit(ud))
        hist.add(r, problem.from_unit(ud), obj)
        fit = np.asarray(obj["objective"], np.float32)
        if not np.isfinite(fit).any():
            break  # a whole generation rejected or diverged (as es)
        key, sub = jax.random.split(key)
        state, _ = es.tell(sub, jnp.asarray(u), jnp.asarray(fit), state, params)
        r += 1


def _optimizer(strategy):
    import optax

    return getattr(optax, strategy.optimizer)(strategy.learning_rate)


def _repair_step(problem, u_old, u_new):
    """Project onto the box; halve infeasible steps back towards ``u_old`` (feasible)."""
    u = np.clip(u_new, 0.0, 1.0)
    for _ in range(8):
        bad = ~_feasible_u(problem, u)
        if not bad.any():
            return u
        u[bad] = 0.5 * (u[bad] + u_old[bad])
    bad = ~_feasible_u(problem, u)
    u[bad] = u_old[bad]
    return u


def _optax(problem, strategy, budget, hist, grad_fn):
    import jax.numpy as jnp

    opt = _optimizer(strategy)
    u = _draw_feasible(problem, "sobol", strategy.population, strategy.seed)
    state = opt.init(jnp.asarray(u))
    r = 0
    while hist.evaluations + strategy.population <= budget:
        _, g, obj = grad_fn(u)
        hist.add(r, problem.from_unit(u), obj)
        upd, state = opt.update(jnp.asarray(g), state, jnp.asarray(u))
        u = _repair_step(problem, u, np.asarray(u + np.asarray(upd), float))
        r += 1


def _es_grad(problem, strategy, budget, evaluate, hist):
    import jax.numpy as jnp

    rng = np.random.default_rng(strategy.seed)
    opt = _optimizer(strategy)
    k, n_st, n_dir, s = problem.dim, strategy.population, strategy.directions, strategy.sigma
    u = _draw_feasible(problem, "sobol", n_st, strategy.seed)
    state = opt.init(jnp.asarray(u))
    batch = strategy.batch_size(k)
    r = 0
    while hist.evaluations + batch <= budget:
        eps = rng.standard_normal((n_st, n_dir, k))
        plus = np.clip(u[:, None] + s * eps, 0.0, 1.0)
        minus = np.clip(u[:, None] - s * eps, 0.0, 1.0)
        pts = np.concatenate([plus, minus], 1).reshape(-1, k)  # (starts * 2 dirs, k)
        obj = evaluate(problem.from_unit(pts))
        hist.add(r, problem.from_unit(pts), obj)
        j = obj["objective"].reshape(n_st, 2, n_dir)
        # a rejected or diverged sample gets the worst finite value of its start's samples
        finite = np.isfinite(j)
        worst = np.where(finite.any((1, 2)), np.max(np.where(finite, j, -np.inf), (1, 2)), 0.0)
        j = np.where(finite, j, worst[:, None, None])
        g = ((j[:, 0] - j[:, 1])[..., None] * eps).sum(1) / (2 * s * n_dir)
        upd, state = opt.update(jnp.asarray(g), state, jnp.asarray(u))
        u = _repair_step(problem, u, np.asarray(u + np.asarray(upd), float))
        r += 1


def _timed(fn: Callable, hist: History) -> Callable:
    """``fn``, adding its wall time to ``hist.evaluate_seconds``: the rest of a search's wall
    time is the strategy's own (sampling, updates, compiling them)."""
    def call(*args):
        t0 = time.perf_counter()
        out = fn(*args)
        hist.evaluate_seconds += time.perf_counter() - t0
        return out

    return call


def check_budget(strategy: Strategy, dim: int, budget: int) -> None:
    """Refuse strategy settings out of range and a budget below the strategy's minimum."""
    strategy.check(dim)
    if not isinstance(budget, int | np.integer) or budget < strategy.min_budget(dim):
        raise SearchError(
            f"budget={budget} is below the minimum of strategy {strategy.name!r} "
            f"({strategy.min_budget(dim)} evaluations with {_min_reason(strategy, dim)})")


def run_search(problem: Problem, strategy: Strategy, budget: int,
               memory_limit_bytes: int | None = None,
               log: Callable[[str], None] | None = None, progress: bool = False) -> History:
    """Run one strategy for ``budget`` evaluations on ``problem``; returns its history.

    Refuses (:class:`SearchError`, before any compute) bad bounds, a strategy setting out of
    range, a budget below the strategy's minimum and a batch that would not fit in memory.
    ``progress``: a bar of the evaluations done (tqdm, on stderr) while it runs.
    """
    check_problem(problem)
    check_budget(strategy, problem.dim, budget)
    batch = strategy.batch_size(problem.dim)
    key = "search.grid_num" if strategy.name == "grid" else "search.population"
    check_memory(problem, batch, memory_limit_bytes, surrogate=strategy.name == "optax",
                 key=key)
    hist = History(strategy.name, problem.names)
    with contextlib.ExitStack() as stack:
        if progress:
            from tqdm.auto import tqdm

            bar = stack.enter_context(tqdm(total=budget, unit="evaluation",
                                           desc=strategy.name, smoothing=0.1))
            hist.on_add = bar.update
        _run_strategy(problem, strategy, budget, hist, batch)
        hist.on_add = None
    if log is not None:
        b = hist.best()
        log(f"{strategy.name}: {hist.evaluations} evaluations, {hist.infeasible} rejected, "
            f"best objective {b['objective']:.4g} at "
            + ", ".join(f"{k}={b[k]:.4g}" for k in problem.names))
    return hist


def _run_strategy(problem: Problem, strategy: Strategy, budget: int, hist: History,
                  batch: int) -> None:
    """The strategy's own loop: batches of ``batch`` points into ``hist`` within ``budget``."""
    if strategy.name == "optax":
        _optax(problem, strategy, budget, hist,
               _timed(make_surrogate_gradient(problem, batch), hist))
    else:
        evaluate = _timed(make_population_evaluator(problem, batch), hist)
        if strategy.name == "grid":
            _grid(problem, strategy, budget, evaluate, hist)
        elif strategy.name in ("random", "sobol"):
            _sample(problem, strategy, budget, evaluate, hist,
                    "uniform" if strategy.name == "random" else "sobol")
        elif strategy.name == "es":
            _es(problem, strategy, budget, evaluate, hist)
        elif strategy.name == "evosax":
            _evosax(problem, strategy, budget, evaluate, hist)
        else:
            _es_grad(problem, strategy, budget, evaluate, hist)


def _min_reason(strategy: Strategy, dim: int) -> str:
    if strategy.name == "grid":
        return f"search.grid_num={strategy.grid_num} over {dim} axes: one grid"
    if strategy.name in ("random", "sobol"):
        return f"search.population={strategy.population}: one batch"
    if strategy.name == "es_grad":
        return (f"search.population={strategy.population} starts x 2 x "
                f"search.directions={strategy.directions}: two steps")
    return f"search.population={strategy.population}: two rounds"
