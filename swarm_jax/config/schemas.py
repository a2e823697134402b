"""The typed Hydra schemas: the dataclasses the packaged YAML files are merged onto, so
that a wrong type or an unknown key fails at composition, naming the key."""

from __future__ import annotations

import dataclasses
import typing
from dataclasses import dataclass, field
from typing import Any

from omegaconf import MISSING

from swarm_jax import maps as MP
from swarm_jax import scenarios as S
from swarm_jax import space as SP
from swarm_jax.params import (
    DEFAULT_MODEL,
    Gains,
    MetricParams,
    ModelOptions,
    SimOptions,
    SimParams,
)

#: Config types of the dataclass annotations (``from __future__`` strings): Literal-typed
#: options become ``str`` (OmegaConf has no Literal; their values are checked when the
#: options are built, with the key named), pairs become lists, an optional pair is untyped.
_KINDS = {"bool": bool, "int": int, "float": float, "str": str,
          "tuple[float, float]": list[float], "tuple[int, int]": list[int],
          "tuple[float, float] | None": Any, "float | None": float | None,
          "int | None": int | None, "str | None": str | None,
          "tuple[float, ...] | None": list[float] | None, "tuple[str, ...]": list[str]}


def mirror(source, defaults=None, skip=(), config=None) -> list[tuple]:
    """The config fields ``(name, type, field)`` of the dataclass ``source``, in its order,
    less ``skip``, with the values of ``defaults`` (an instance; default: ``source``'s own
    defaults): each default written once, where the simulator defines it. A field without a
    default is required (``MISSING``); ``config``: ``{name: (type, field)}`` for a field the
    config holds in another form (a nested schema)."""
    out = []
    for f in dataclasses.fields(source):
        if f.name in skip:
            continue
        if config and f.name in config:
            out.append((f.name, *config[f.name]))
            continue
        if defaults is not None:
            v = getattr(defaults, f.name)
        elif f.default is not dataclasses.MISSING:
            v = f.default
        elif f.default_factory is not dataclasses.MISSING:
            v = f.default_factory()
        else:
            v = MISSING
        kind = _KINDS.get(str(f.type), str)
        if isinstance(v, tuple | list):
            out.append((f.name, kind, field(default_factory=lambda v=tuple(v): list(v))))
        else:
            out.append((f.name, kind, field(default=v)))
    return out


def own(cls) -> list[tuple]:
    """The config fields ``(name, type, field)`` of a config-only dataclass ``cls``, typed as
    it is."""
    hints = typing.get_type_hints(cls)
    return [(f.name, hints[f.name], field(default=f.default, default_factory=f.default_factory))
            for f in dataclasses.fields(cls)]


def merged(name: str, doc: str, *sources, module: str = __name__) -> type:
    """A config dataclass of the fields of ``sources`` (lists from :func:`mirror` or
    :func:`own`) in their order, a name taken by an earlier source skipped; ``module``: the
    module that holds it (where pickle and the API reference look it up)."""
    fs: dict[str, tuple] = {}
    for src in sources:
        for f in src:
            fs.setdefault(f[0], f)
    cls = dataclasses.make_dataclass(name, list(fs.values()),
                                     namespace={"__doc__": doc, "__module__": module})
    for f in dataclasses.fields(cls):  # a made class has no source: the API reference finds
        if f.default_factory is not dataclasses.MISSING:  # a field by its class attribute
            setattr(cls, f.name, f.default_factory())  # (instances get their own, as ever)
    return cls


def schema(name: str, source, defaults, label: str | None = None):
    """A config dataclass mirroring the fields of ``source`` (a params or options dataclass)
    with the values of ``defaults``, plus a ``name`` field when ``label`` is given (see
    :func:`mirror`)."""
    fs = mirror(source, defaults)
    if label is not None:
        fs.append(("name", str, field(default=label)))
    return dataclasses.make_dataclass(name, fs)


#: The readings of the paper (:class:`swarm_jax.params.ModelOptions`, docs/readings.md).
ModelConfig = schema("ModelConfig", ModelOptions, DEFAULT_MODEL, "paper_calibrated")
GainsConfig = schema("GainsConfig", Gains, Gains(), "paper")
MetricConfig = schema("MetricConfig", MetricParams, MetricParams(), "default")


@dataclass
class _SimKeys:
    """The sim keys of the config alone."""

    dtype: str = "float32"  # float32 | float64 (the whole run: scenarios, parameters, state)


#: Integration: ``dt`` and the limits (:class:`swarm_jax.params.SimParams`, sweepable; the
#: limits group sets both, ``limits=paper | none``), the static options
#: (:class:`swarm_jax.params.SimOptions`, the capacities left to the engine) and the dtype.
SimConfig = merged("SimConfig", "Integration: ``dt`` and the limits are parameters "
                   "(sweepable); the rest is static.", mirror(SimParams),
                   mirror(SimOptions, skip=("capacities",)), own(_SimKeys))


@dataclass
class _DrawKeys:
    """The scenario keys that say which family and how many of it (before a spec's own)."""

    name: str = MISSING
    family: str = MISSING
    count: int = 1  # procedural: number of scenarios drawn
    seed: int = 0  # procedural: scenario i uses fold_in(PRNGKey(seed), i)
    index: int = 0  # swarm-sim: which of the drawn scenarios to run
    rotation: str | None = None  # cw | ccw | random; None keeps the family's own


@dataclass
class _CustomKeys:
    """The keys of the custom family, the moving target and obstacles, and the start jitter."""

    # custom family: [[x, y], ...] lists (untyped here: OmegaConf cannot type nested lists)
    robots: Any = None
    obstacles: Any = None
    target: Any = None
    target_velocity: list[float] = field(default_factory=lambda: [0.0, 0.0])
    obstacle_velocity: list[float] = field(default_factory=lambda: [0.0, 0.0])
    # every robot's start moved uniformly within +-start_jitter in x and y, scenario i drawing
    # from fold_in(PRNGKey(seed), i): robustness to the start positions (count copies)
    start_jitter: float = 0.0


#: A scenario family: its keys, then those of the procedural families
#: (:class:`swarm_jax.scenarios.ScenarioSpec`), of the custom family, and of the large scenes
#: (:class:`swarm_jax.maps.MapSpec`), a key named twice kept where it first comes.
ScenarioConfig = merged(
    "ScenarioConfig",
    "A scenario family. ``family`` is a paper case (``paper_u_trap``, "
    "``paper_u_trap_printed``, ``paper_wall``), a procedural family (``u_trap``, ``wall``, "
    "``l_shape``, ``clutter``, ``open``), a large scene (``maze``, ``forest``, ``corridor``, "
    "``occupancy``) or ``custom`` (explicit ``robots``, ``obstacles``, ``target``).",
    own(_DrawKeys), mirror(S.ScenarioSpec), own(_CustomKeys), mirror(MP.MapSpec))

#: The :class:`ScenarioConfig` keys only the large-scene families read (left out of a study's
#: definition for the other families, so that their study ids stay what they were): those
#: of :class:`swarm_jax.maps.MapSpec` that no other part of the scenario config has.
MAP_KEYS: tuple[str, ...] = tuple(
    f.name for f in dataclasses.fields(MP.MapSpec)
    if f.name not in {n for part in (_DrawKeys, S.ScenarioSpec, _CustomKeys)
                      for n in (g.name for g in dataclasses.fields(part))})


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
    progress: Any = "auto"  # the bar over the simulated time: auto | true | false


#: One axis of a study's space: the fields of :class:`swarm_jax.space.Axis` (``name`` a dotted
#: parameter name such as ``gains.c1``; ``num`` and ``values`` for the grid sampler; an
#: ``offset_of`` axis samples an offset from that axis, e.g. ``gains.c2 = gains.c1 + delta``
#: keeps ``c1 < c2`` for every point).
AxisConfig = merged("AxisConfig", "One swept parameter (:class:`swarm_jax.space.Axis`).",
                    mirror(SP.Axis))

#: A study's space: the fields of :class:`swarm_jax.space.Space` (``sampler`` one of
#: :data:`swarm_jax.space.SAMPLERS`; ``n`` the sample count of the random samplers, the base
#: samples of ``saltelli``, the trajectories of ``morris``; ``levels`` the grid levels of
#: ``morris``; ``constraints`` such as ``"gains.r_alpha > gains.r0"``), its axes
#: :class:`AxisConfig` (none by default).
_space = mirror(SP.Space, config={"axes": (list[AxisConfig], field(default_factory=list))})
# the keys in the order the config has always had (and swarm-sweep --help shows): the sampler
# and its counts first, then the axes (Space takes them first, as its one required field)
_axes = next(f for f in _space if f[0] == "axes")
_space.remove(_axes)
_space.insert(next(i for i, f in enumerate(_space) if f[0] == "seed") + 1, _axes)
SpaceConfig = merged("SpaceConfig", "A sampler over axes, with constraints "
                     "(:class:`swarm_jax.space.Space`).", _space)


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

    chunk_size: int = 2048  # the most variants per compiled call (chunks are balanced)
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
