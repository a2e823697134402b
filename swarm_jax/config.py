"""Typed Hydra configs (structured schemas) and their conversion to the simulator's inputs.

The packaged YAML files (``swarm_jax/conf/``: the app configs and the groups ``model/``,
``gains/``, ``scenario/``, ``sweep/``, ...) are merged onto these dataclasses, so a wrong type
or an unknown key fails at composition, naming the key.
Value rules (``c1 < c2``, positive radii, ...) are checked by :func:`build`, before anything
compiles, and raise :class:`ConfigError` naming the key and the rule.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import os
import textwrap
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jax
import jax.numpy as jnp
from hydra.core.config_store import ConfigStore
from omegaconf import MISSING, DictConfig, OmegaConf

from swarm_jax import scenarios as S
from swarm_jax.errors import SwarmJaxError, check_seed
from swarm_jax.params import (
    DEFAULT_MODEL,
    LIMITS,
    PARAM_NAMES,
    Gains,
    MetricParams,
    ModelOptions,
    Params,
    SimOptions,
    SimParams,
    dtype_violations,
    validate_params,
)

#: Python package holding the Hydra configs; it ships in the wheel with every YAML file.
CONFIG_MODULE = "swarm_jax.conf"
#: What the apps pass to ``hydra.main(config_path=...)``: found wherever the package is
#: installed (editable or not), whatever the working directory.
CONFIG_PATH = f"pkg://{CONFIG_MODULE}"
#: The same directory on disk, for ``hydra.initialize_config_dir(config_dir=str(CONFIG_DIR))``.
CONFIG_DIR = Path(__file__).resolve().parent / "conf"


class ConfigError(SwarmJaxError):
    """An invalid configuration value; the message names the key and the rule."""


def schema(name: str, source, defaults, label: str | None = None):
    """A config dataclass mirroring the fields of ``source`` (a params or options dataclass)
    with the values of ``defaults``, plus a ``name`` field when ``label`` is given; one
    definition of every default.

    Literal-typed options become ``str`` (OmegaConf has no Literal); their values are checked
    when the options are built, with the key named."""
    kinds = {"bool": bool, "int": int, "float": float}
    fs = [(f.name, kinds.get(str(f.type), str), field(default=getattr(defaults, f.name)))
          for f in dataclasses.fields(source)]
    if label is not None:
        fs.append(("name", str, field(default=label)))
    return dataclasses.make_dataclass(name, fs)


#: The readings of the paper (:class:`swarm_jax.params.ModelOptions`, docs/readings.md).
ModelConfig = schema("ModelConfig", ModelOptions, DEFAULT_MODEL, "paper_calibrated")
GainsConfig = schema("GainsConfig", Gains, Gains(), "paper")
MetricConfig = schema("MetricConfig", MetricParams, MetricParams(), "default")


@dataclass
class SimConfig:
    """Integration: ``dt`` and the limits are parameters (sweepable); the rest is static."""

    dt: float = 0.05
    v_max: float = LIMITS["paper"].v_max  # the limits group sets both (limits=paper | none)
    u_max: float = LIMITS["paper"].u_max
    n_steps: int = 12000
    integrator: str = "semi_implicit_euler"
    metric_every: int = 10
    record_every: int = 0
    dtype: str = "float32"
    # how the obstacle and link sums find their pairs: dense | cells | auto (by size)
    neighbours: str = "auto"
    neighbour_skin: float = 6.0  # cells: lists reach this far beyond r_beta and r_alpha
    # how the limits are imposed: hard (norm clamp) | smooth (tanh, for gradient work)
    saturation: str = "hard"


@dataclass
class ScenarioConfig:
    """A scenario family. ``family`` is a paper case (``paper_u_trap``, ``paper_u_trap_printed``,
    ``paper_wall``), a procedural family (``u_trap``, ``wall``, ``l_shape``, ``clutter``,
    ``open``) or ``custom`` (explicit ``robots``, ``obstacles``, ``target``)."""

    name: str = MISSING
    family: str = MISSING
    count: int = 1  # procedural: number of scenarios drawn
    seed: int = 0  # procedural: scenario i uses fold_in(PRNGKey(seed), i)
    index: int = 0  # swarm-sim: which of the drawn scenarios to run
    rotation: str | None = None  # cw | ccw | random; None keeps the family's own
    n_robots: int = 4
    n_obstacles: int = 16
    center: list[float] = field(default_factory=lambda: [200.0, 200.0])
    position_jitter: float = 20.0
    mouth_width: list[float] = field(default_factory=lambda: [90.0, 140.0])
    depth: list[float] = field(default_factory=lambda: [40.0, 80.0])
    orientation_deg: list[float] = field(default_factory=lambda: [-30.0, 30.0])
    spacing: list[float] = field(default_factory=lambda: [18.0, 26.0])
    start_distance: list[float] = field(default_factory=lambda: [120.0, 160.0])
    target_distance: list[float] = field(default_factory=lambda: [60.0, 100.0])
    cluster_size: float = 50.0
    clutter_box: float = 140.0
    # custom family: [[x, y], ...] lists (untyped here: OmegaConf cannot type nested lists)
    robots: Any = None
    obstacles: Any = None
    target: Any = None
    target_velocity: list[float] = field(default_factory=lambda: [0.0, 0.0])
    obstacle_velocity: list[float] = field(default_factory=lambda: [0.0, 0.0])
    # every robot's start moved uniformly within +-start_jitter in x and y, scenario i drawing
    # from fold_in(PRNGKey(seed), i): robustness to the start positions (count copies)
    start_jitter: float = 0.0
    # large scenes (swarm_jax.maps: maze, forest, corridor, occupancy); read by those only
    robot_spacing: float = 20.0  # start lattice pitch (r0 by default)
    point_spacing: float = 6.0  # obstacle points along a wall
    size: list[float] = field(default_factory=lambda: [1200.0, 800.0])  # forest rectangle
    maze_cells: list[int] = field(default_factory=lambda: [6, 6])  # maze: columns, rows
    maze_cell: float = 200.0
    tree_spacing: float = 40.0  # forest: Poisson-disc minimum distance
    clearing: float = 40.0  # forest: no tree this close to the start or the target
    corridor_width: float = 150.0
    corridor_turns: int = 4
    corridor_length: list[float] = field(default_factory=lambda: [300.0, 500.0])
    max_turn_deg: float = 60.0
    image: str = ""  # occupancy: PNG / PGM, or the ROS map_server YAML naming one
    resolution: float = 5.0  # occupancy: length units per pixel (the YAML's wins)
    origin: list[float] = field(default_factory=lambda: [0.0, 0.0])
    negate: bool = False
    occupied_thresh: float = 0.65
    start: Any = None  # occupancy: [x, y] centre of the start lattice (target: `target`)


#: The :class:`ScenarioConfig` keys only the large-scene families read (left out of a study's
#: definition for the other families, so that their study ids stay what they were).
MAP_KEYS: tuple[str, ...] = (
    "robot_spacing", "point_spacing", "size", "maze_cells", "maze_cell", "tree_spacing",
    "clearing", "corridor_width", "corridor_turns", "corridor_length", "max_turn_deg", "image",
    "resolution", "origin", "negate", "occupied_thresh", "start")


@dataclass
class SimAppConfig:
    """``swarm-sim``: one scenario, metrics, figures."""

    model: ModelConfig = field(default_factory=ModelConfig)  # type: ignore[valid-type]
    gains: GainsConfig = field(default_factory=GainsConfig)  # type: ignore[valid-type]
    metric: MetricConfig = field(default_factory=MetricConfig)  # type: ignore[valid-type]
    sim: SimConfig = field(default_factory=lambda: SimConfig(record_every=20))
    scenario: ScenarioConfig = field(default_factory=ScenarioConfig)
    animate: bool = False
    snapshots: int = 5


def cores() -> int:
    """The CPU cores this process may run on (its affinity mask where the OS has one): the
    value of ``${swarm_jax.cores:}``, the default of ``execution.cpu_devices``."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # no affinity mask on this OS (macOS)
        return os.cpu_count() or 1


def group_help(choices) -> str:
    """The config groups of an app's ``--help``, one line each: the group, its current choice
    and every option Hydra can find for it (packaged, or added by ``hydra.searchpath``).

    ``choices`` is ``hydra.runtime.choices`` (group -> choice) of the composed app config, so
    the list holds exactly the groups the app's defaults list uses (Hydra's own groups, which
    ``--hydra-help`` lists, left out)."""
    from hydra.core.global_hydra import GlobalHydra

    groups = sorted(g for g in choices if g != "hydra" and not g.startswith("hydra/"))
    hydra_ = GlobalHydra.instance()
    wg = max(map(len, groups), default=0)
    wc = max((len(str(choices[g])) for g in groups), default=0)
    lines = []
    for g in groups:
        if hydra_.is_initialized():
            options = sorted(hydra_.config_loader().get_group_options(g))
        else:
            options = sorted(p.stem for p in (CONFIG_DIR / g).glob("*.yaml"))
        lead = f"  {g:<{wg}} = {str(choices[g]):<{wc}}  options: "
        lines += textwrap.wrap(", ".join(options), width=100, initial_indent=lead,
                               subsequent_indent=" " * len(lead), break_on_hyphens=False)
    return "\n".join(lines)


def register_resolvers() -> None:
    """The OmegaConf resolvers the packaged YAML files use: ``swarm_jax.cores`` and
    ``swarm_jax.group_help`` (:func:`cores`, :func:`group_help`)."""
    for name, fn in (("swarm_jax.cores", cores), ("swarm_jax.group_help", group_help)):
        if not OmegaConf.has_resolver(name):
            OmegaConf.register_new_resolver(name, fn)


def register_configs() -> None:
    """Store the app schema of ``swarm-sim`` so its YAML file can name it in its defaults list
    (the group files are typed through it: no per-group schema entry shows up as an option)."""
    register_resolvers()
    ConfigStore.instance().store(name="sim_schema", node=SimAppConfig)


# ------------------------------------------------------------------------------------------
# Conversion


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
        return SimOptions(n_steps=d["n_steps"], integrator=d["integrator"],
                          metric_every=d["metric_every"], record_every=d["record_every"],
                          neighbours=d.get("neighbours", "auto"),
                          neighbour_skin=d.get("neighbour_skin", 6.0),
                          saturation=d.get("saturation", "hard"))
    except ValueError as e:
        raise ConfigError(str(e)) from None


def dtype_of(cfg) -> Any:
    name = _plain(cfg).get("dtype", "float32")
    if name not in ("float32", "float64"):
        raise ConfigError(f"sim.dtype must be float32 or float64, got {name!r}")
    if name == "float64" and not jax.config.jax_enable_x64:
        jax.config.update("jax_enable_x64", True)
    return jnp.dtype(name)


def params(gains_cfg, sim_cfg, metric_cfg) -> Params:
    g, s, m = _plain(gains_cfg), _plain(sim_cfg), _plain(metric_cfg)
    g.pop("name", None)
    m.pop("name", None)
    p = Params(
        gains=Gains(**{k: float(v) for k, v in g.items()}),
        sim=SimParams(dt=float(s["dt"]), v_max=float(s["v_max"]), u_max=float(s["u_max"])),
        metric=MetricParams(**{k: float(v) for k, v in m.items()}),
    )
    try:
        validate_params(p, dtype=_dtype_name(sim_cfg))  # in the run's dtype
    except ValueError as e:
        raise ConfigError(str(e)) from None
    return p


def _dtype_name(sim_cfg) -> str:
    name = _plain(sim_cfg).get("dtype", "float32")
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
    from swarm_jax import maps as MP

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
        batch = jax.tree_util.tree_map(lambda x: jnp.repeat(x[None], d["count"], 0), scn)
    elif family in S.FAMILIES:
        batch = S.make_batch(scenario_spec(cfg), d["seed"], d["count"])
    elif family in _map_families():
        from swarm_jax import maps as MP

        spec = map_spec(cfg)
        try:
            batch = MP.make_batch(spec, d["seed"], d["count"])
        except ValueError as e:
            raise ConfigError(str(e)) from None
    else:
        known = list(S.PAPER_CASES) + list(S.FAMILIES) + list(_map_families()) + ["custom"]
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


def _map_families() -> tuple[str, ...]:
    from swarm_jax.maps import MAP_FAMILIES

    return MAP_FAMILIES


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
    return Built(p, model, sim, scn, dtype)


# ------------------------------------------------------------------------------------------
# Sweeps (swarm-sweep)


@dataclass
class AxisConfig:
    name: str = MISSING  # dotted parameter name, e.g. gains.c1
    low: float | None = None
    high: float | None = None
    num: int | None = None  # grid sampler: points along the axis
    log: bool = False
    values: list[float] | None = None  # grid sampler: explicit values instead
    # another axis' name: this axis samples an offset and the parameter runs at that axis'
    # value plus it (e.g. gains.c2 = gains.c1 + delta keeps c1 < c2 for every point)
    offset_of: str | None = None


@dataclass
class SpaceConfig:
    sampler: str = "grid"  # grid | uniform | sobol | lhs | saltelli | morris
    # sample count for the random samplers; saltelli: base samples (n (D + 2) points);
    # morris: trajectories (n (D + 1) points)
    n: int = 0
    seed: int = 0
    axes: list[AxisConfig] = field(default_factory=list)
    constraints: list[str] = field(default_factory=list)  # e.g. "gains.r_alpha > gains.r0"
    levels: int = 4  # morris: grid levels per axis


@dataclass
class ReadingConfig:
    """A model variant run by the same study: ``overrides`` apply on top of ``model``; ``gains``
    and ``sim`` (``v_max``, ``u_max``: the limits) set parameters for this reading; ``limits``
    names a preset of :data:`swarm_jax.params.LIMITS` instead (``paper``, ``none``)."""

    name: str = MISSING
    overrides: dict[str, Any] = field(default_factory=dict)
    gains: dict[str, float] = field(default_factory=dict)  # e.g. {k_ov: 0.5} for this reading
    sim: dict[str, float] = field(default_factory=dict)  # e.g. {v_max: .inf} (unlimited)
    limits: str | None = None  # e.g. none: this reading without actuator limits


@dataclass
class StudyConfig:
    name: str = MISSING
    description: str = ""
    space: SpaceConfig = field(default_factory=SpaceConfig)
    scenarios: list[ScenarioConfig] = field(default_factory=list)
    readings: list[ReadingConfig] = field(default_factory=list)  # empty: just `model`
    # every combination of these model switches, as more readings: {switch: [values]}
    reading_grid: dict[str, Any] = field(default_factory=dict)


@dataclass
class ExecutionConfig:
    """How to run; changes no number."""

    chunk_size: int = 2048  # variants per compiled call
    cpu_devices: int = 0  # >0: split the host CPU into this many JAX devices; 0: as found
    progress: bool = True
    # directory of JAX's persistent compilation cache ("" : off): a rerun, a resumed run or
    # another shard of the same study loads the compiled chunk function instead of compiling
    compilation_cache: str = ""


@dataclass
class ShardConfig:
    index: int = 0
    count: int = 1


@dataclass
class SweepAppConfig:
    model: ModelConfig = field(default_factory=ModelConfig)  # type: ignore[valid-type]
    gains: GainsConfig = field(default_factory=GainsConfig)  # type: ignore[valid-type]
    metric: MetricConfig = field(default_factory=MetricConfig)  # type: ignore[valid-type]
    sim: SimConfig = field(default_factory=SimConfig)
    sweep: StudyConfig = field(default_factory=StudyConfig)
    execution: ExecutionConfig = field(default_factory=ExecutionConfig)
    shard: ShardConfig = field(default_factory=ShardConfig)


def _integer(key: str, v, low: int) -> int:
    if not isinstance(v, int) or isinstance(v, bool):
        raise ConfigError(f"{key} must be an integer, got {v!r}")
    if v < low:
        raise ConfigError(f"{key} must be >= {low}, got {v!r}")
    return v


def execution(cfg):
    """The :class:`swarm_jax.sweep.Execution` of a composed ``swarm-sweep`` (or
    ``swarm-calibrate``) config, its ``execution`` and ``shard`` options validated:
    ``execution.chunk_size >= 1``, ``execution.cpu_devices >= 0`` (0: the devices JAX finds),
    ``shard.count >= 1``, ``0 <= shard.index < shard.count``. Raises :class:`ConfigError`
    naming the key before anything runs."""
    from swarm_jax.sweep import Execution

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


def register_sweep_configs() -> None:
    register_configs()
    ConfigStore.instance().store(name="sweep_schema", node=SweepAppConfig)


@dataclass
class CalibrationConfig:
    """``swarm-calibrate``: how much of the ranking to show and the robustness checks."""

    top: int = 15  # rows of the ranked table printed and written to calibration.md
    robustness: bool = True  # rerun the winner with other dt, RK4, float64, perturbed starts
    copies: int = 64  # perturbed starts per paper case
    jitter: float = 2.0  # start positions moved uniformly within +-jitter (length units)
    seed: int = 0
    # scores closer than this do not tell combinations apart (0.05: 13 s of the 270 s, or a
    # criterion missed by 1 start in 20); among them the winner departs least from the text
    tolerance: float = 0.05
    # finer grids round the best point, for the best readings: at least one, more while the
    # best lies on the edge of the grid (at most this many; 0: the coarse grid only)
    refine_rounds: int = 1
    refine_readings: int = 3
    # the reading of Fig. 8's "towards the left" that scores (both are computed and reported):
    # turn (the heading turns counter-clockwise) | figure (moving to the figure's left, -x)
    left: str = "turn"


@dataclass
class CalibrateAppConfig(SweepAppConfig):
    calibration: CalibrationConfig = field(default_factory=CalibrationConfig)


def register_calibrate_configs() -> None:
    register_configs()
    ConfigStore.instance().store(name="calibrate_schema", node=CalibrateAppConfig)


_SIM_OVERRIDES = ("v_max", "u_max")  # sim parameters a reading may set (the limits)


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


def _reading(i: int, r: dict, base_model: dict, base: Params, dtype=None):
    """One reading of a study, validated: its model switches and the parameters it sets."""
    from swarm_jax.sweep import Reading

    where = f"sweep.readings[{i}] ({r['name']})"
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
        over = [(f"gains.{k}", float(v)) for k, v in (r.get("gains") or {}).items()]
        over += [(f"sim.{k}", float(v)) for k, v in sim_over.items()]
    except (TypeError, ValueError) as e:
        raise ConfigError(f"{where}: parameter values must be numbers ({e})") from None
    reading = Reading(r["name"], model_options({**base_model, **r["overrides"]}),
                      tuple(sorted(over)))
    try:
        validate_params(reading.base(base), dtype=dtype)
    except ValueError as e:
        raise ConfigError(f"{where}: {e}") from None
    return reading


def _resolve_neighbours(sim: SimOptions, parts) -> SimOptions:
    """``sim`` with ``neighbours`` decided for the study's largest scenario family (``auto``:
    by size, :func:`swarm_jax.neighbours.mode`); the capacities are sized by the sweep engine."""
    from swarm_jax import neighbours as N

    n = max(p[3].n_robots for p in parts)
    m = max(p[3].n_obstacles for p in parts)
    return dataclasses.replace(sim, neighbours=N.mode(sim, n, m))


def space_of(sp: dict):
    """The :class:`swarm_jax.space.Space` of a study's ``sweep.space`` (a plain dict, as in a
    study's manifest ``definition``)."""
    from swarm_jax.space import Axis, Space

    return Space(
        axes=tuple(Axis(name=a["name"], low=a["low"], high=a["high"], num=a["num"],
                        log=a["log"], values=None if a["values"] is None else tuple(a["values"]),
                        offset_of=a.get("offset_of"))
                   for a in sp["axes"]),
        sampler=sp["sampler"], n=sp["n"], seed=sp["seed"],
        constraints=tuple(sp["constraints"]), levels=sp.get("levels", 4))


def study(cfg):
    """Validate and convert a composed ``swarm-sweep`` config into a :class:`Study`."""
    from swarm_jax.space import DESIGNS
    from swarm_jax.sweep import Study, scenario_set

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
    readings = [_reading(i, r, base_model, base, dtype)
                for i, r in enumerate(_reading_list(s, base_model))]
    rnames = [rd.name for rd in readings]
    if len(set(rnames)) != len(rnames):
        raise ConfigError(f"sweep.readings: names must be unique, got {rnames}")
    definition = {k: _plain(cfg[k]) for k in ("sweep", "model", "gains", "metric", "sim")}
    # options that did not exist when most studies were defined stay out of the definition
    # where they change nothing, so that those studies keep their ids: the large-scene keys
    # of the other families, and the neighbour options of a study on the dense path
    # (and the design keys of the space where they are unset: offsets, Morris levels;
    # the saturation where it is the hard clamp every study ran before it was an option)
    if definition["sim"].get("saturation", "hard") == "hard":
        definition["sim"].pop("saturation", None)
    dspace = definition["sweep"]["space"]
    for a in dspace["axes"]:
        if a.get("offset_of") is None:
            a.pop("offset_of", None)
    if dspace["sampler"] != "morris":
        dspace.pop("levels", None)
    for sc in definition["sweep"]["scenarios"]:
        if sc["family"] not in _map_families():
            for k in MAP_KEYS:
                sc.pop(k, None)
    sim = _resolve_neighbours(sim, parts)
    if sim.neighbours == "dense":
        definition["sim"].pop("neighbours", None)
        definition["sim"].pop("neighbour_skin", None)
    else:
        definition["sim"]["neighbours"] = "cells"
    return Study(name=s.name, space=space, base=base, scenarios=scenario_set(parts),
                 readings=tuple(readings), sim=sim, definition=definition)
