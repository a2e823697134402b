"""A composed config into the simulator's inputs (options, parameters, scenarios), each
value checked with the key named (:class:`ConfigError`) before anything compiles."""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from omegaconf import DictConfig, OmegaConf

from swarm_jax import maps as MP
from swarm_jax import scenarios as S
from swarm_jax.config.schemas import SimConfig
from swarm_jax.errors import SwarmJaxError, check_seed
from swarm_jax.params import (
    Gains,
    MetricParams,
    ModelOptions,
    Params,
    SimOptions,
    SimParams,
    validate_params,
)


class ConfigError(SwarmJaxError):
    """An invalid configuration value; the message names the key and the rule."""


def _plain(cfg) -> dict:
    return OmegaConf.to_container(cfg, resolve=True) if isinstance(cfg, DictConfig) else dict(cfg)


def model_options(cfg) -> ModelOptions:
    d = _plain(cfg)
    d.pop("name", None)
    try:
        return ModelOptions(**d)
    except (TypeError, ValueError) as e:
        raise ConfigError(str(e)) from None


def sim_options(cfg) -> SimOptions:
    d = _plain(cfg)
    try:
        return SimOptions(**{f.name: d[f.name] for f in dataclasses.fields(SimOptions)
                             if f.name in d})
    except ValueError as e:
        raise ConfigError(str(e)) from None


def dtype_of(cfg) -> Any:
    """The run's dtype (``sim.dtype``), with 64-bit JAX switched on for ``float64``."""
    name = _dtype_name(cfg)
    if name == "float64" and not jax.config.jax_enable_x64:
        jax.config.update("jax_enable_x64", True)
    return jnp.dtype(name)


def params(gains_cfg, sim_cfg, metric_cfg, check: bool = True) -> Params:
    """The :class:`Params` of the ``gains``, ``sim`` and ``metric`` nodes, validated in the
    run's dtype (:func:`swarm_jax.params.validate_params`; ``check=False``: not, for a caller
    that counts a broken rule rather than refusing it, such as a search trial)."""
    g, s, m = _plain(gains_cfg), _plain(sim_cfg), _plain(metric_cfg)
    g.pop("name", None)
    m.pop("name", None)
    p = Params(
        gains=Gains(**{k: float(v) for k, v in g.items()}),
        sim=SimParams(**{f.name: float(s[f.name]) for f in dataclasses.fields(SimParams)}),
        metric=MetricParams(**{k: float(v) for k, v in m.items()}),
    )
    if not check:
        return p
    try:
        validate_params(p, dtype=_dtype_name(sim_cfg))  # in the run's dtype
    except ValueError as e:
        raise ConfigError(str(e)) from None
    return p


def _dtype_name(sim_cfg) -> str:
    name = _plain(sim_cfg).get("dtype", SimConfig.dtype)
    if name not in ("float32", "float64"):
        raise ConfigError(f"sim.dtype must be float32 or float64, got {name!r}")
    return name


_ROTATION = {"cw": 1.0, "ccw": -1.0}


def scenario_spec(cfg) -> S.ScenarioSpec:
    """The static spec of a procedural family."""
    d = _plain(cfg)
    fields_ = {f.name for f in dataclasses.fields(S.ScenarioSpec)}
    kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items() if k in fields_}
    if kw.get("rotation") is None:
        kw.pop("rotation", None)
    for k, v in kw.items():
        if isinstance(v, tuple) and len(v) != 2:
            raise ConfigError(f"scenario.{k} must be [x, y] or [low, high], got {list(v)}")
    try:
        return S.ScenarioSpec(**kw)
    except ValueError as e:
        raise ConfigError(str(e)) from None


def map_spec(cfg):
    """The static spec of a large-scene family (:class:`swarm_jax.maps.MapSpec`)."""
    d = _plain(cfg)
    fields_ = {f.name for f in dataclasses.fields(MP.MapSpec)}
    kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items() if k in fields_}
    if kw.get("rotation") is None:
        kw.pop("rotation", None)
    for k in ("size", "maze_cells", "corridor_length", "origin", "start", "target"):
        v = kw.get(k)
        if v is not None and (not isinstance(v, tuple) or len(v) != 2):
            raise ConfigError(f"scenario.{k} must be [x, y] or [low, high], got {v!r}")
    try:
        return MP.MapSpec(**kw)
    except (TypeError, ValueError) as e:
        raise ConfigError(str(e)) from None


def scenarios(cfg, dtype=None) -> S.Scenario:
    """The scenario batch a scenario config describes: leaves ``(count, ...)``."""
    d = _plain(cfg)
    family = d["family"]
    if d["count"] < 1:
        raise ConfigError(f"scenario.count must be >= 1, got {d['count']}")
    try:
        check_seed("scenario.seed", d.get("seed", 0))
    except SwarmJaxError as e:
        raise ConfigError(str(e)) from None
    for key in ("target_velocity", "obstacle_velocity"):
        v = d.get(key)
        if not (isinstance(v, list) and len(v) == 2):
            raise ConfigError(f"scenario.{key} must be one [vx, vy], got {v!r}")
    rot = d.get("rotation")
    if rot is not None and rot not in ("cw", "ccw", "random"):
        raise ConfigError(f"scenario.rotation must be cw, ccw or random, got {rot!r}")
    if family in S.PAPER_CASES or family == "custom":
        try:
            if family == "custom":
                if d["robots"] is None or d["obstacles"] is None or d["target"] is None:
                    raise ValueError("scenario family 'custom' needs scenario.robots, "
                                     "scenario.obstacles and scenario.target")
                scn = S.from_points(d["robots"], d["obstacles"], d["target"],
                                    rotation=_ROTATION.get(rot or "cw", 1.0),
                                    target_velocity=d["target_velocity"],
                                    obstacle_velocity=d["obstacle_velocity"],
                                    is_trap=True, dtype=dtype)
            else:
                scn = S.PAPER_CASES[family]()
        except ValueError as e:
            raise ConfigError(str(e)) from None
        if rot in _ROTATION:
            scn = dataclasses.replace(scn, rotation_dir=jnp.full_like(scn.rotation_dir,
                                                                     _ROTATION[rot]))
        elif rot == "random":
            raise ConfigError(f"scenario.rotation=random applies to procedural families, "
                              f"not {family!r}")
        if d["target_velocity"] != [0.0, 0.0] and family != "custom":
            v = jnp.asarray(d["target_velocity"], scn.target_x.dtype)
            scn = dataclasses.replace(scn, target_vx=v[0], target_vy=v[1])
        # copied on the host: as JAX operations these were a small program per leaf, which
        # every process traces and lowers again (a tenth of a second or more per command)
        batch = jax.tree_util.tree_map(
            lambda x: S.on_device(np.repeat(np.asarray(x)[None], d["count"], 0)), scn)
    elif family in S.FAMILIES:
        spec = scenario_spec(cfg)
        # the layout is drawn around the centre: one far out of the float range is refused by
        # name here, before the family's generator is compiled (the built coordinates are
        # checked again below, for what the offsets add)
        try:
            S.check_coordinates("scenario.center", spec.center, dtype or jnp.float32)
        except SwarmJaxError as e:
            raise ConfigError(str(e)) from None
        batch = S.make_batch(spec, d["seed"], d["count"])
    elif family in MP.MAP_FAMILIES:
        spec = map_spec(cfg)
        try:
            batch = MP.make_batch(spec, d["seed"], d["count"])
        except ValueError as e:
            raise ConfigError(str(e)) from None
    else:
        known = list(S.PAPER_CASES) + list(S.FAMILIES) + list(MP.MAP_FAMILIES) + ["custom"]
        raise ConfigError(f"scenario.family must be one of {known}, got {family!r}")
    jitter = d.get("start_jitter", 0.0)
    if not (isinstance(jitter, int | float) and math.isfinite(jitter) and jitter >= 0):
        raise ConfigError(f"scenario.start_jitter must be a finite number >= 0, got {jitter!r}")
    if jitter > 0:
        batch = S.jitter_starts(batch, d["seed"], float(jitter))
    if dtype is not None:
        batch = jax.tree_util.tree_map(
            lambda x: x.astype(dtype) if jnp.issubdtype(x.dtype, jnp.floating) else x, batch)
    try:  # in the run's dtype: coordinates that are finite in float64 may not be in float32
        S.validate_scenario(batch)
    except ValueError as e:
        raise ConfigError(f"scenario {d.get('name')!r}: {e}") from None
    return batch


@dataclass(frozen=True)
class Built:
    """Everything a run needs, validated."""

    params: Params
    model: ModelOptions
    sim: SimOptions
    scenarios: S.Scenario
    dtype: Any


def build(cfg) -> Built:
    """Validate and convert a composed app config (``model``, ``gains``, ``sim``, ``metric``,
    ``scenario``). Raises :class:`ConfigError` before anything is compiled."""
    dtype = dtype_of(cfg.sim)
    model = model_options(cfg.model)
    sim = sim_options(cfg.sim)
    p = params(cfg.gains, cfg.sim, cfg.metric)
    scn = scenarios(cfg.scenario, dtype)
    if "snapshots" in cfg:  # swarm-sim's figure
        _integer("snapshots", cfg.snapshots, 0)
    if "progress" in cfg:  # swarm-sim's bar
        from swarm_jax.cli.terminal import check_progress

        try:
            check_progress(cfg.progress)
        except ValueError as e:
            raise ConfigError(str(e)) from None
    return Built(p, model, sim, scn, dtype)


def _integer(key: str, v, low: int) -> int:
    if not isinstance(v, int) or isinstance(v, bool):
        raise ConfigError(f"{key} must be an integer, got {v!r}")
    if v < low:
        raise ConfigError(f"{key} must be >= {low}, got {v!r}")
    return v
