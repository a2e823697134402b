"""The typed Hydra schemas: the dataclasses the packaged YAML files are merged onto, so
that a wrong type or an unknown key fails at composition, naming the key."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any

from omegaconf import MISSING

from swarm_jax.params import (
    DEFAULT_MODEL,
    LIMITS,
    Gains,
    MetricParams,
    ModelOptions,
)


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
