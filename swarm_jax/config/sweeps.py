"""A composed ``swarm-sweep`` config into the engine's inputs: the :class:`~swarm_jax.sweep.Study`
(its space, scenarios, readings and the definition its id hashes) and the
:class:`~swarm_jax.sweep.Execution`."""

from __future__ import annotations

import dataclasses
import itertools

from omegaconf import DictConfig

from swarm_jax import maps as MP
from swarm_jax import names
from swarm_jax import neighbours as N
from swarm_jax.config.convert import (
    ConfigError,
    _integer,
    _plain,
    dtype_of,
    model_options,
    params,
    scenarios,
    sim_options,
)
from swarm_jax.config.schemas import MAP_KEYS, ReadingConfig
from swarm_jax.params import (
    LIMITS,
    PARAM_NAMES,
    Gains,
    Limits,
    ModelOptions,
    SimOptions,
    dtype_violations,
    validate_params,
)
from swarm_jax.space import DESIGNS, Axis, Space
from swarm_jax.sweep import Execution, Reading, Study, scenario_set


def execution(cfg):
    """The :class:`swarm_jax.sweep.Execution` of a composed ``swarm-sweep`` (or
    ``swarm-calibrate``) config, its ``execution`` and ``shard`` options validated:
    ``execution.chunk_size >= 1``, ``execution.cpu_devices >= 0`` (0: the devices JAX finds),
    ``shard.count >= 1``, ``0 <= shard.index < shard.count``. Raises :class:`ConfigError`
    naming the key before anything runs."""
    e, sh = _plain(cfg.execution), _plain(cfg.shard)
    chunk = _integer("execution.chunk_size", e["chunk_size"], 1)
    _integer("execution.cpu_devices", e["cpu_devices"], 0)
    if not isinstance(e["progress"], bool):
        raise ConfigError(f"execution.progress must be true or false, got {e['progress']!r}")
    cache = e.get("compilation_cache")
    if cache is not None and not isinstance(cache, str):
        raise ConfigError(f"execution.compilation_cache must be a directory or '', got "
                          f"{cache!r}")
    count = _integer("shard.count", sh["count"], 1)
    index = _integer("shard.index", sh["index"], 0)
    if index >= count:
        raise ConfigError(f"shard.index must be < shard.count, got shard.index={index}, "
                          f"shard.count={count}")
    return Execution(chunk_size=chunk, shard_index=index, shard_count=count,
                     progress=e["progress"])


#: The sim parameters a reading may set: the limits, the fields of
#: :class:`swarm_jax.params.Limits` (what a reading's ``limits`` preset sets too).
_SIM_OVERRIDES = tuple(f.name for f in dataclasses.fields(Limits))


def _reading_list(s, base_model: dict) -> list[dict]:
    """The study's readings: ``sweep.readings``, then every combination of
    ``sweep.reading_grid`` (``{switch: [values]}``, named ``value/value/...``); the base
    model alone if both are empty."""
    listed = [_plain(r) if isinstance(r, DictConfig) else dataclasses.asdict(r)
              for r in s.readings]
    grid = _plain(s.reading_grid) if s.reading_grid else {}
    known = {f.name for f in dataclasses.fields(ModelOptions)}
    if set(grid) - known:
        raise ConfigError(f"sweep.reading_grid: unknown model keys {sorted(set(grid) - known)}")
    for k, values in grid.items():
        if not isinstance(values, list) or not values:
            raise ConfigError(f"sweep.reading_grid.{k} must be a non-empty list, got {values!r}")
    for combo in itertools.product(*grid.values()) if grid else ():  # product() of nothing is ((),)
        over = dict(zip(grid, combo, strict=True))
        listed.append({"name": "/".join(str(v) for v in combo), "overrides": over,
                       "gains": {}, "sim": {}, "limits": None})
    return listed or [dataclasses.asdict(ReadingConfig(name=base_model.get("name", "model")))]


def _where(i: int, name: str) -> str:
    return f"sweep.readings[{i}] ({name})"


def _reading(i: int, r: dict, base_model: dict):
    """One reading of a study: its model switches and the parameters it sets, their keys and
    types checked (their values are checked once the study has resolved them,
    :func:`_check_values`)."""
    where = _where(i, r["name"])
    unknown = set(r["overrides"]) - {f.name for f in dataclasses.fields(ModelOptions)}
    if unknown:
        raise ConfigError(f"{where}.overrides: unknown model keys {sorted(unknown)}")
    bad_gains = set(r.get("gains") or {}) - {f.name for f in dataclasses.fields(Gains)}
    if bad_gains:
        raise ConfigError(f"{where}.gains: unknown gains {sorted(bad_gains)}")
    bad_sim = set(r.get("sim") or {}) - set(_SIM_OVERRIDES)
    if bad_sim:
        raise ConfigError(f"{where}.sim: a reading may set {list(_SIM_OVERRIDES)}, "
                          f"not {sorted(bad_sim)}")
    sim_over = dict(r.get("sim") or {})
    if r.get("limits") is not None:
        if r["limits"] not in LIMITS:
            raise ConfigError(f"{where}.limits must be one of {list(LIMITS)}, "
                              f"got {r['limits']!r}")
        if sim_over:
            raise ConfigError(f"{where}: give either limits or sim, not both")
        sim_over = dataclasses.asdict(LIMITS[r["limits"]])
    try:
        over = [(names.join("gains", k), float(v)) for k, v in (r.get("gains") or {}).items()]
        over += [(names.join("sim", k), float(v)) for k, v in sim_over.items()]
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{where}: parameter values must be numbers ({e})") from None
    return Reading(r["name"], model_options({**base_model, **r["overrides"]}),
                   tuple(sorted(over)))


def _check_values(study: Study, dtype) -> None:
    """Every reading's parameters (:attr:`Study.reading_params`, resolved once) obey the
    rules of :func:`swarm_jax.params.validate_params` in the run's ``dtype`` (a reading that
    sets none runs the base, which :func:`~swarm_jax.config.convert.params` checked)."""
    for i, (rd, p) in enumerate(zip(study.readings, study.reading_params, strict=True)):
        if not rd.params:
            continue
        try:
            validate_params(p, dtype=dtype)
        except ValueError as e:
            raise ConfigError(f"{_where(i, rd.name)}: {e}") from None


def _resolve_neighbours(sim: SimOptions, parts) -> SimOptions:
    """``sim`` with ``neighbours`` decided for the study's largest scenario family (``auto``:
    by size, :func:`swarm_jax.neighbours.mode`); the capacities are sized by the sweep engine."""
    n = max(p[3].n_robots for p in parts)
    m = max(p[3].n_obstacles for p in parts)
    return dataclasses.replace(sim, neighbours=N.mode(sim, n, m))


def space_of(sp: dict):
    """The :class:`swarm_jax.space.Space` of a study's ``sweep.space`` (a plain dict, as in a
    study's manifest ``definition``)."""
    return Space(
        axes=tuple(Axis(name=a["name"], low=a["low"], high=a["high"], num=a["num"],
                        log=a["log"], values=None if a["values"] is None else tuple(a["values"]),
                        offset_of=a.get("offset_of"))
                   for a in sp["axes"]),
        sampler=sp["sampler"], n=sp["n"], seed=sp["seed"],
        constraints=tuple(sp["constraints"]), levels=sp.get("levels", Space.levels))


#: The nodes of a composed ``swarm-sweep`` config that decide a study's numbers.
ID_NODES = ("sweep", "model", "gains", "metric", "sim")

#: The keys added to the config after studies had been run without them: ``(node, keys,
#: enters(node, sim))``, where ``node`` is ``sim``, ``space``, each ``axis`` or each
#: ``scenario`` of the definition and ``sim`` the study's resolved options. Such a key enters
#: the definition only where it is read or set away from what every earlier study ran with.
LATE_KEYS = (
    ("sim", ("saturation",),  # the hard clamp every study ran before it was an option
     lambda node, sim: node.get("saturation", "hard") != "hard"),
    ("sim", ("neighbours", "neighbour_skin"),  # the neighbour path, not the dense one
     lambda node, sim: sim.neighbours != "dense"),
    ("axis", ("offset_of",), lambda node, sim: node.get("offset_of") is not None),
    ("space", ("levels",), lambda node, sim: node["sampler"] == "morris"),
    ("scenario", MAP_KEYS, lambda node, sim: node["family"] in MP.MAP_FAMILIES),
)


def id_definition(cfg, sim: SimOptions, batching: str = "minor_axis") -> dict:
    """The definition a study's id hashes (:attr:`swarm_jax.sweep.Study.study_id`) and its
    manifest records: the resolved :data:`ID_NODES` of ``cfg``, less each key of
    :data:`LATE_KEYS` where it does not enter (so that the studies defined before it keep
    their ids), with ``sim.neighbours`` the path ``sim`` takes where it is not the dense one
    (``cells``, which an ``auto`` resolved to), and ``batching`` the layout the study's scenes
    run in (:func:`swarm_jax.rollout.layout`) where it is not the lane layout every study
    ran in before it existed (it decides a variant's last bits)."""
    d = {k: _plain(cfg[k]) for k in ID_NODES}
    space = d["sweep"]["space"]
    nodes = {"sim": [d["sim"]], "space": [space], "axis": space["axes"],
             "scenario": d["sweep"]["scenarios"]}
    for where, keys, enters in LATE_KEYS:
        for node in nodes[where]:
            if not enters(node, sim):
                for k in keys:
                    node.pop(k, None)
    if sim.neighbours != "dense":
        d["sim"]["neighbours"] = "cells"
    if batching != "minor_axis":
        d["batching"] = batching
    return d


def study(cfg):
    """Validate and convert a composed ``swarm-sweep`` config into a :class:`Study`."""
    s = cfg.sweep
    dtype = dtype_of(cfg.sim)
    sim = sim_options(cfg.sim)
    if sim.record_every:
        raise ConfigError("sim.record_every must be 0 in a sweep (metrics only, no trajectories)")
    base = params(cfg.gains, cfg.sim, cfg.metric)
    space = space_of(_plain(s.space))
    if space.sampler in DESIGNS:  # a design is run whole or refused, here before anything
        space.points(base)
    for i, a in enumerate(space.axes):  # every point lies within its axis' ends or values
        ends = [v for v in (a.values or (a.low, a.high)) if v is not None]
        if a.name in PARAM_NAMES and ends:
            for message, _ in dtype_violations({a.name: ends}, dtype):
                raise ConfigError(f"sweep.space.axes[{i}] ({a.name}): {message}, got "
                                  f"{list(ends)}")
    if not s.scenarios:
        raise ConfigError("sweep.scenarios is empty: a study needs at least one scenario family")
    names = [sc.name for sc in s.scenarios]
    if len(set(names)) != len(names):
        raise ConfigError(f"sweep.scenarios: names must be unique, got {names}")
    parts = []
    for i, sc in enumerate(s.scenarios):
        try:
            parts.append((sc.name, sc.family, sc.seed, scenarios(sc, dtype)))
        except ConfigError as e:  # which of the study's scenarios
            raise ConfigError(f"sweep.scenarios[{i}] ({sc.name}): {e}") from None
    base_model = _plain(cfg.model)
    readings = [_reading(i, r, base_model) for i, r in enumerate(_reading_list(s, base_model))]
    rnames = [rd.name for rd in readings]
    if len(set(rnames)) != len(rnames):
        raise ConfigError(f"sweep.readings: names must be unique, got {rnames}")
    sim = _resolve_neighbours(sim, parts)
    scns = scenario_set(parts)
    definition = id_definition(cfg, sim, scns.batching)
    out = Study(name=s.name, space=space, base=base, scenarios=scns,
                readings=tuple(readings), sim=sim, definition=definition)
    _check_values(out, dtype)
    return out
