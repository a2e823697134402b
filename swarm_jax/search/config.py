"""Typed Hydra configs of ``swarm-search`` (and of ``swarm-sim``'s search trials) and their
conversion to a :class:`~swarm_jax.search.problem.Problem`.

A *study* file (``swarm_jax/conf/search_study/NAME.yaml``, ``@package _global_``) names the
searched axes (``space``), the training scenarios (``train``), the held-out scenarios
(``heldout``), the fixed cases reported at the end (``report_cases``) and the simulation
length. ``swarm-search`` and the Optuna trials of ``swarm-sim --config-name=search_trial``
compose the same study file, so both optimise the same objective over the same training
scenarios.
"""

from __future__ import annotations

import dataclasses
import hashlib
from dataclasses import dataclass, field
from typing import Any

import jax
import numpy as np
from hydra.core.config_store import ConfigStore
from omegaconf import MISSING

from swarm_jax import config as C
from swarm_jax import names
from swarm_jax import scenarios as S
from swarm_jax.config import schemas
from swarm_jax.search.objectives import Weights
from swarm_jax.search.problem import Problem, SearchError
from swarm_jax.search.strategies import Strategy
from swarm_jax.space import Axis, Space


@dataclass
class StrategyConfig:
    """Mirrors :class:`swarm_jax.search.strategies.Strategy`."""

    name: str = "sobol"
    population: int = 32
    grid_num: int = 5
    shrink: float = 0.5
    sigma: float = 0.2
    elite_fraction: float = 0.5
    optimizer: str = "adam"
    learning_rate: float = 0.05
    directions: int = 4
    algorithm: str = "CMA_ES"
    seed: int = 0


#: One searched axis: the fields of :class:`swarm_jax.space.Axis` a search reads (``name`` a
#: dotted parameter name such as ``gains.c1``, ``log``), its ``low`` and ``high`` required and
#: numbers (a strategy searches a bounded box) and no ``num``, ``values`` or ``offset_of``
#: (grid points, explicit values and offsets belong to a sweep's samplers).
SearchAxisConfig = schemas.merged(
    "SearchAxisConfig", "One searched axis (:class:`swarm_jax.space.Axis`, a bounded range).",
    schemas.mirror(Axis, skip=("num", "values", "offset_of"),
                   config={"low": (float, field(default=MISSING)),
                           "high": (float, field(default=MISSING))}),
    module=__name__)

#: A search's space: the fields of :class:`swarm_jax.space.Space` a search reads, its axes
#: :class:`SearchAxisConfig` (none by default) and its ``constraints`` (expressions such as
#: ``"gains.r_alpha > gains.r0"``); the sampler and its counts are the strategy's
#: (:class:`StrategyConfig`).
SearchSpaceConfig = schemas.merged(
    "SearchSpaceConfig", "A search's axes and constraints (:class:`swarm_jax.space.Space`).",
    schemas.mirror(Space, skip=("sampler", "n", "seed", "levels"),
                   config={"axes": (list[SearchAxisConfig], field(default_factory=list))}),
    module=__name__)


#: Mirrors :class:`swarm_jax.search.objectives.Weights` (its defaults, one definition).
WeightsConfig = C.schema("WeightsConfig", Weights, Weights())


@dataclass
class SearchStudyFields:
    """The fields a study file sets (shared by ``swarm-search`` and the trials)."""

    study: str = MISSING
    description: str = ""
    space: SearchSpaceConfig = field(default_factory=SearchSpaceConfig)
    train: list[C.ScenarioConfig] = field(default_factory=list)
    heldout: list[C.ScenarioConfig] = field(default_factory=list)
    report_cases: list[str] = field(default_factory=lambda: ["paper_u_trap"])
    objective: WeightsConfig = field(default_factory=WeightsConfig)  # type: ignore[valid-type]
    smooth: float = 5.0  # softening length of the surrogates (optax strategy)


@dataclass
class SearchAppConfig(SearchStudyFields):
    model: C.ModelConfig = field(default_factory=C.ModelConfig)
    gains: C.GainsConfig = field(default_factory=C.GainsConfig)  # type: ignore[valid-type]
    metric: C.MetricConfig = field(default_factory=C.MetricConfig)  # type: ignore[valid-type]
    sim: C.SimConfig = field(default_factory=C.SimConfig)
    search: StrategyConfig = field(default_factory=StrategyConfig)
    budget: int = 256  # evaluations: one point over every training scenario
    memory_limit_gb: float | None = None  # None: a quarter of the physical memory
    front_top: int = 5  # Pareto points also evaluated on the held-out scenarios
    plots: bool = True
    progress: bool = True  # a bar of the evaluations done (stderr)


@dataclass
class SearchTrialConfig(SearchStudyFields):
    """``swarm-sim --config-name=search_trial``: one point (``gains``) scored on the study's
    training scenarios; ``swarm-sim`` returns the objective to Hydra's sweeper."""

    model: C.ModelConfig = field(default_factory=C.ModelConfig)
    gains: C.GainsConfig = field(default_factory=C.GainsConfig)  # type: ignore[valid-type]
    metric: C.MetricConfig = field(default_factory=C.MetricConfig)  # type: ignore[valid-type]
    sim: C.SimConfig = field(default_factory=C.SimConfig)
    search_trial: bool = True
    infeasible_value: float = 10.0  # returned for a point breaking c1 < c2 etc. (J <= 2.1)


def register_search_configs() -> None:
    C.register_configs()
    cs = ConfigStore.instance()
    cs.store(name="search_schema", node=SearchAppConfig)
    cs.store(name="search_trial_schema", node=SearchTrialConfig)


# ------------------------------------------------------------------------------------------


def strategy(cfg) -> Strategy:
    d = C._plain(cfg)
    return Strategy(**d)


def weights(cfg) -> Weights:
    try:
        return Weights(**C._plain(cfg))
    except ValueError as e:
        raise SearchError(str(e)) from None


def axes(cfg) -> tuple[Axis, ...]:
    d = C._plain(cfg)
    return tuple(Axis(name=a["name"], low=float(a["low"]), high=float(a["high"]),
                      log=bool(a["log"])) for a in d["axes"])


def scenario_batch(items, dtype, key: str) -> tuple[S.Scenario, list[tuple[str, str, int]]]:
    """Stack a list of scenario configs into one batch; labels ``(name, family, seed)``."""
    if not items:
        raise SearchError(f"{key} is empty: name at least one scenario family")
    parts, labels = [], []
    for sc in items:
        b = C.scenarios(sc, dtype)
        parts.append(b)
        labels += [(sc.name, sc.family, int(sc.seed))] * S.batch_size(b)
    return S.stack(parts), labels


def scenario_digests(scn: S.Scenario) -> list[str]:
    """One content hash per scenario of a batch (positions, obstacles, target, masks)."""
    leaves = [np.asarray(x) for x in jax.tree_util.tree_leaves(scn)]
    n = S.batch_size(scn)
    return [hashlib.sha256(b"".join(np.ascontiguousarray(x[i]).tobytes() for x in leaves))
            .hexdigest() for i in range(n)]


def assert_disjoint(train: S.Scenario, heldout: S.Scenario) -> None:
    """Refuse held-out scenarios that also appear in the training set (same content)."""
    common = set(scenario_digests(train)) & set(scenario_digests(heldout))
    if common:
        raise SearchError(
            f"heldout: {len(common)} scenario(s) also in train; held-out scenarios must never be "
            "training scenarios (use other seeds, and keep fixed cases in report_cases)")


@dataclass(frozen=True)
class BuiltSearch:
    problem: Problem
    heldout: S.Scenario
    heldout_labels: list
    train_labels: list
    report: dict  # case name -> single-scenario batch


def build(cfg, with_heldout: bool = True) -> BuiltSearch:
    """Validate a composed ``swarm-search`` (or trial) config; raises before any compute."""
    dtype = C.dtype_of(cfg.sim)
    sim = C.sim_options(cfg.sim)
    if sim.record_every:
        sim = dataclasses.replace(sim, record_every=0)
    model = C.model_options(cfg.model)
    base = C.params(cfg.gains, cfg.sim, cfg.metric)
    train, train_labels = scenario_batch(cfg.train, dtype, "train")
    problem = Problem(axes=axes(cfg.space), base=base, scenarios=train, model=model, sim=sim,
                      weights=weights(cfg.objective),
                      constraints=tuple(C._plain(cfg.space)["constraints"]),
                      smooth=float(cfg.smooth))
    heldout, heldout_labels, report = None, [], {}
    if with_heldout:
        heldout, heldout_labels = scenario_batch(cfg.heldout, dtype, "heldout")
        assert_disjoint(train, heldout)
        for name in cfg.report_cases:
            if name not in S.PAPER_CASES:
                raise SearchError(f"report_cases: {name!r} is not a paper case; known: "
                                  f"{list(S.PAPER_CASES)}")
            sc = C.ScenarioConfig(name=name, family=name)
            report[name] = C.scenarios(dataclasses.asdict(sc), dtype)
    return BuiltSearch(problem, heldout, heldout_labels, train_labels, report)


def problem_key(cfg) -> str:
    """What decides a trial's compiled evaluator, less the searched gains' values."""
    import json

    d = {k: C._plain(cfg[k]) for k in ("model", "metric", "sim", "space", "objective")}
    d["train"] = [C._plain(s) for s in cfg.train]
    d["gains"] = C._plain(cfg.gains)
    for a in d["space"]["axes"]:  # the searched values stay out, whichever group they lie in
        g, leaf = names.split(a["name"])
        d.get(g, {}).pop(leaf, None)
    return json.dumps(d, sort_keys=True, default=str)


_TRIAL_CACHE: dict[str, Any] = {}


def evaluate_trial(cfg) -> dict:
    """Score ``cfg.gains`` on the study's training scenarios (``swarm-sim`` trial mode).

    The compiled evaluator is kept across the trials of one process (Hydra's basic launcher
    runs them in turn in one process), as a user's sweep would reuse it. Returns the objectives
    of the point and ``feasible``; an infeasible point (``c1 >= c2`` ...) is not simulated.
    """
    from swarm_jax.params import param_violations
    from swarm_jax.search.problem import make_population_evaluator

    key = problem_key(cfg)
    point = C.params(cfg.gains, cfg.sim, cfg.metric, check=False)  # its rules counted below
    ax = axes(cfg.space)
    x = np.array([[float(names.value(point, a.name)) for a in ax]])  # any group's axis
    inside = all(a.low <= x[0, j] <= a.high for j, a in enumerate(ax))
    if param_violations(point) or not inside:
        return {"feasible": False, "objective": float(cfg.infeasible_value)}
    if key not in _TRIAL_CACHE:
        built = build(cfg, with_heldout=False)
        _TRIAL_CACHE.clear()
        _TRIAL_CACHE[key] = (built.problem, make_population_evaluator(built.problem, 1))
    problem, evaluate = _TRIAL_CACHE[key]
    if not problem.feasible(x)[0]:  # a study constraint
        return {"feasible": False, "objective": float(cfg.infeasible_value)}
    obj = evaluate(x)
    return {k: float(np.asarray(v)[0]) for k, v in obj.items()}
