"""Parameters (pytrees of floats) and static model options (the paper readings).

Three kinds of inputs are kept apart (see ``docs/architecture.md``):

* :class:`ModelOptions` and :class:`SimOptions` are *static*: hashable, they decide the
  compiled program (which reading of an ambiguous equation, which integrator, how many steps).
* :class:`Params` is a pytree of float arrays only. Thousands of variants differ in it, so every
  leaf may carry a batch shape; nothing in it decides a shape.
* The scenario (:mod:`swarm_jax.scenarios`) and the state (:class:`swarm_jax.swarm.State`) are data.

Symbols follow the paper (Table I): each field's comment names its symbol and equation, and
:data:`swarm_jax.analysis.labels.SYMBOLS` maps every gain to its symbol.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field, fields
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np

from swarm_jax.errors import SwarmJaxError
from swarm_jax.scenarios import on_device


def _pytree_dataclass(cls):
    """Frozen dataclass registered as a pytree whose fields are all data leaves."""
    cls = dataclass(frozen=True)(cls)
    names = [f.name for f in fields(cls)]
    return jax.tree_util.register_dataclass(cls, data_fields=names, meta_fields=[])


@_pytree_dataclass
class Gains:
    """Controller gains and radii, eqs. (9)-(25), defaults from Table I.

    Values Table I does not give (readings 3, 8) have documented defaults:
    ``k_ov = 0`` (obstacle damping, eq. 11) and ``r_alpha = 22`` (neighbour radius, eq. 2,
    calibrated to the paper's figures with the formation's connectivity as a criterion,
    docs/calibration.md; it must exceed ``r0`` for links to hold a formation, and a link
    stretched just past ``r0`` breaks for good: at 20.2371 the wall case's formation did).
    """

    k_tp: float = 2.8  # k_ip^t, eq. (10): attraction to the target
    k_tv: float = 0.9  # k_iv^t, eq. (9): damping relative to the target velocity
    r_tau: float = 50.0  # r^tau, eq. (10): slow-down radius around the target
    k_op: float = 70.0  # k_kp^op, eq. (14): repulsion, 1/d^2 part
    k_od: float = 1.4  # k_kp^{o delta}, eq. (14): repulsion, linear part
    r_beta: float = 30.0  # r^beta, eqs. (12)-(14): obstacle sensing range
    k_ov: float = 0.0  # k_kv^o, eq. (11): obstacle damping (not in Table I)
    c1: float = 0.7  # eq. (20): rotational gain constant when F_top . n_or > 0
    c2: float = 1.8  # eq. (20): rotational gain constant otherwise
    k_1j: float = 50.0  # k_ip^{1j}, eqs. (23)-(25): link repulsion scale
    k_2j: float = 1.2  # k_ip^{2j}, eqs. (23)-(25): link spring constant
    k_jv: float = 1.3  # k_iv^j, eq. (21): link damping
    r0: float = 20.0  # r_0^alpha: desired neighbour distance
    r1: float = 10.0  # r_1^alpha: "minimum desired distance", used by eq. (25)
    r_alpha: float = 22.0  # r^alpha, eq. (2): neighbour radius (not in Table I; calibrated)


@dataclass(frozen=True)
class Limits:
    """Actuator limits of the double integrator (1), which the paper calls a "limited velocity"
    without giving a value: the control input is clamped to ``|u| <= u_max`` and the velocity to
    ``|v| <= v_max`` (norm clamps, :mod:`swarm_jax.dynamics`). ``inf`` disables a limit."""

    v_max: float
    u_max: float


#: The named limits (the ``limits`` config group, ``swarm_jax/conf/limits/``): ``paper`` the
#: values calibrated to the paper's figures (``swarm-calibrate``, docs/calibration.md), the
#: default everywhere; ``none`` the unlimited double integrator.
LIMITS: dict[str, Limits] = {
    "paper": Limits(v_max=2.0, u_max=0.25),
    "none": Limits(v_max=math.inf, u_max=math.inf),
}


def limits_name(v_max, u_max, saturation: str = "hard") -> str:
    """The name of the limits ``(v_max, u_max)`` in :data:`LIMITS`, or ``"custom"``: recorded
    beside every result (``limits`` column, ``metrics.json``, manifest). Imposed by the smooth
    saturation (``SimOptions.saturation``) the name carries ``+smooth`` (``paper+smooth``);
    the hard clamp, the default, adds nothing."""
    name = next((n for n, lim in LIMITS.items()
                 if float(v_max) == lim.v_max and float(u_max) == lim.u_max), "custom")
    return name if saturation == "hard" else f"{name}+{saturation}"


@_pytree_dataclass
class SimParams:
    """Integration parameters: time step and the actuator limits of eq. (1) (:class:`Limits`;
    default: ``LIMITS["paper"]``). ``inf`` disables a limit."""

    dt: float = 0.05
    v_max: float = LIMITS["paper"].v_max
    u_max: float = LIMITS["paper"].u_max


@_pytree_dataclass
class MetricParams:
    """Thresholds used by the metrics (documented in ``docs/metrics.md``)."""

    goal_radius: float = 25.0  # every robot within this distance of the target -> reached
    robot_radius: float = 1.0  # robots are discs of this radius for collisions
    obstacle_radius: float = 0.0  # obstacles are points in the paper
    stall_speed: float = 0.05  # every robot slower than this ...
    stall_time: float = 20.0  # ... for this long, away from the target -> stalled
    settle_time: float = 20.0  # formation reference taken this long after it first connects
    overspeed_factor: float = 2.0  # overspeed_time: faster than this x the cruise speed
    implausible_factor: float = 10.0  # implausible: faster than this x the cruise speed
    turn_angle: float = 45.0  # degrees off the start-to-target heading: a "large" turn
    left_cone: float = 45.0  # degrees about the figure's -x axis: motion "to the left" of it
    direction_time: float = 120.0  # s: motion_direction sampled here (Fig. 8's t = 120 s)
    limit_tolerance: float = 1e-3  # relative slack of within_limits (rounding of the clamps)


@_pytree_dataclass
class Params:
    """Everything a variant may differ in; leaves are float arrays of any common batch shape."""

    gains: Gains = field(default_factory=Gains)
    sim: SimParams = field(default_factory=SimParams)
    metric: MetricParams = field(default_factory=MetricParams)


def as_arrays(params: Params, dtype=None) -> Params:
    """Cast every leaf to a JAX float array (default dtype unless given). A leaf that is host
    data (a Python float, a NumPy array) is cast on the host and put on the device as it is:
    ``jnp.asarray`` would run a conversion program per shape, which a command's process
    traces and lowers again (:func:`swarm_jax.scenarios.on_device`; NumPy rounds as XLA does,
    so the numbers are the same)."""
    dtype = dtype or jnp.result_type(float)

    def leaf(x):
        if isinstance(x, jax.Array):  # a JAX array, or a tracer inside a transformation
            return jnp.asarray(x, dtype=dtype)
        return on_device(x, dtype)

    return jax.tree_util.tree_map(leaf, params)


def flat_params(params: Params) -> dict[str, float]:
    """``{"gains.c1": 0.7, ...}``: the dotted names used by configs, sweeps and result tables."""
    out = {}
    for group in fields(params):
        sub = getattr(params, group.name)
        for f in fields(sub):
            out[f"{group.name}.{f.name}"] = getattr(sub, f.name)
    return out


def replace_flat(params: Params, **updates) -> Params:
    """``params`` with dotted-name leaves replaced: ``replace_flat(p, **{"gains.c1": x})``."""
    from swarm_jax import names  # (names reads the groups from Params: imported here)

    groups = {g.name: getattr(params, g.name) for g in fields(params)}
    for name, value in updates.items():
        group, leaf = names.split(name)
        if group not in groups or leaf not in {f.name for f in fields(groups[group])}:
            raise KeyError(f"unknown parameter {name!r}; known: {sorted(flat_params(params))}")
        groups[group] = dataclasses.replace(groups[group], **{leaf: value})
    return Params(**groups)


PARAM_NAMES: tuple[str, ...] = tuple(flat_params(Params()))

# --------------------------------------------------------------------------------------------
# Static options: the readings of the paper (docs/readings.md). Every field is a switch named
# after what it decides.

def _check_choice(key: str, value, literal) -> None:
    choices = literal.__args__
    if value not in choices:
        raise SwarmJaxError(f"{key} must be one of {list(choices)}, got {value!r}")


ObstacleSum = Literal["sum", "mean", "own", "neighbourhood"]
RotationGainForce = Literal["per_obstacle", "sum_sensed"]
RotationGainNorm = Literal["vector_sum", "sum_of_norms"]
LinkKd = Literal["eq25_printed", "eq24_zero_at_r1", "zero_at_r0"]
LinkKdSign = Literal["force", "potential"]


@dataclass(frozen=True)
class ModelOptions:
    """Which reading of each ambiguous equation the simulator uses (reading numbers of
    docs/readings.md in brackets). ``ModelOptions()`` is the project's default reading,
    :data:`PAPER_CALIBRATED` (the one ``simulate`` and every CLI run); :data:`PAPER_LITERAL`
    is every equation as printed.

    * ``obstacle_sum`` [2]: eq. (11) sums obstacle forces over **all** robots k (``"sum"``, literal;
      every robot gets the same term), or their ``"mean"``, or robot i's ``"own"`` forces only,
      or their mean over robot i's ``"neighbourhood"`` in the link graph (the robots within
      ``r_alpha``, i included: a robot's own repulsion is not diluted by distant robots; with
      every robot linked it is ``"mean"``; :func:`swarm_jax.controller.neighbourhood_mean`).
    * ``obstacle_damping_sign`` [3]: sign of ``k_kv^o c (v_k - v_o)`` in eq. (11); ``+1`` as printed
      (adds energy), ``-1`` a true damping. Its gain ``k_ov`` defaults to 0.
    * ``rotation``: the rotational field (15)-(20) on or off.
    * ``rotation_gain_force`` [5a]: ``F_op`` in ``F_top = F_t + F_op`` (19) is the one obstacle's
      force (``"per_obstacle"``) or the sum over the sensed obstacles (``"sum_sensed"``).
    * ``rotation_gain_norm`` [5b]: ``w = (1+c) ||F_t + F_op||`` (``"vector_sum"``, literal) or
      ``(1+c)(||F_t|| + ||F_op||)`` (``"sum_of_norms"``).
    * ``link_kd`` [7]: ``k_d`` from eq. (25) as printed, from eq. (24) solved for a zero at ``r1``,
      or ``-k_1j / r0`` (zero at ``r0``).
    * ``link_kd_sign`` [7]: ``+k_d`` as in the force (24) (``"force"``) or ``-k_d`` as in the
      potential (23) (``"potential"``).
    """

    obstacle_sum: ObstacleSum = "mean"  # calibrated; "sum" as printed
    obstacle_damping_sign: int = 1
    rotation: bool = True
    rotation_gain_force: RotationGainForce = "per_obstacle"
    rotation_gain_norm: RotationGainNorm = "vector_sum"
    link_kd: LinkKd = "zero_at_r0"  # calibrated; "eq25_printed" as printed
    link_kd_sign: LinkKdSign = "force"

    def __post_init__(self):
        _check_choice("model.obstacle_sum", self.obstacle_sum, ObstacleSum)
        if self.obstacle_damping_sign not in (1, -1):
            raise SwarmJaxError(
                f"model.obstacle_damping_sign must be +1 or -1, got {self.obstacle_damping_sign!r}"
            )
        _check_choice("model.rotation_gain_force", self.rotation_gain_force, RotationGainForce)
        _check_choice("model.rotation_gain_norm", self.rotation_gain_norm, RotationGainNorm)
        _check_choice("model.link_kd", self.link_kd, LinkKd)
        _check_choice("model.link_kd_sign", self.link_kd_sign, LinkKdSign)

    def program(self) -> ModelOptions:
        """The reading that names this one's compiled program in a study: its
        :data:`VALUE_SWITCHES` at their defaults (the program takes them as data,
        :meth:`values`) and, with the rotational field off, the two rotation switches too (they
        decide nothing then). Readings with the same ``program()`` share one program."""
        default = ModelOptions()
        moot = VALUE_SWITCHES + (() if self.rotation else _ROTATION_SWITCHES)
        return dataclasses.replace(self, **{f: getattr(default, f) for f in moot})

    def values(self) -> SwitchValues:
        """The :data:`VALUE_SWITCHES` of this reading as numbers (:class:`SwitchValues`)."""
        return SwitchValues(
            obstacle_damping_sign=float(self.obstacle_damping_sign),
            link_kd=float(LinkKd.__args__.index(self.link_kd)),
            link_kd_sign=-1.0 if self.link_kd_sign == "potential" else 1.0)

    def traced(self, values: SwitchValues) -> ModelOptions:
        """This reading (a :meth:`program`) with its value switches replaced by ``values``,
        traced numbers inside a study's program (:class:`TracedValues`); the other switches
        stay static."""
        fixed = {f.name: getattr(self, f.name) for f in fields(self)}
        traced = {f.name: getattr(values, f.name) for f in fields(values)}  # tracers as they are
        return TracedValues(**{**fixed, **traced})

    def describe(self) -> str:
        """Compact one-line tag of the reading, recorded beside every result."""
        return ",".join(f"{f.name}={getattr(self, f.name)}" for f in fields(self))

    def departures(self) -> str:
        """The switches where this reading departs from the literal one (for titles):
        ``"link_kd=zero_at_r0, rotation_gain_norm=sum_of_norms"``."""
        diff = [f"{f.name}={getattr(self, f.name)}" for f in fields(self)
                if getattr(self, f.name) != getattr(PAPER_LITERAL, f.name)]
        return ", ".join(diff) if diff else "every equation as printed"


@_pytree_dataclass
class SwitchValues:
    """A reading's :data:`VALUE_SWITCHES` as numbers (:meth:`ModelOptions.values`): the data a
    study's program takes for them. Leaves are float scalars; its fields name the switches."""

    obstacle_damping_sign: float  # +1 or -1
    link_kd: float  # index of the k_d formula in LinkKd (0 eq25_printed ... 2 zero_at_r0)
    link_kd_sign: float  # +1 "force", -1 "potential"


#: The switches that choose a number, not a computation: the sign of the obstacle damping
#: (reading 3), which formula gives k_d and its sign (7). Every other switch decides which
#: computation the program does. A study's program takes a reading's value switches as data,
#: so that the readings that differ in them alone share one compiled program
#: (:meth:`ModelOptions.program`); a single run (:func:`swarm_jax.simulate`) keeps them
#: static. Both give the same bits: a value switch selects a per-variant scalar (``k_d``,
#: ``+-k_ov``) before any pair is computed, so every operation on a pair, and the
#: multiply-adds XLA:CPU contracts into FMAs by how it fuses them, stays that of the static
#: program (tested on both pair paths, and on every reading of the interpretation study).
#: Switches chosen later do not keep the bits: the norm of reading 5b selected per pair, and
#: the shared term's ``sum`` or ``mean`` selected after the pair sums (on the neighbour lists
#: with ``k_ov > 0``), each changed the last bits of some trajectories, so they stay
#: computations.
VALUE_SWITCHES: tuple[str, ...] = tuple(f.name for f in fields(SwitchValues))
_ROTATION_SWITCHES: tuple[str, ...] = ("rotation_gain_force", "rotation_gain_norm")


class TracedValues(ModelOptions):
    """A reading inside a study's program whose value switches are traced numbers
    (:class:`SwitchValues`), made by :meth:`ModelOptions.traced`: the paper's law reads
    ``link_kd`` as the index of its formula and the two signs as +-1, and picks with a select
    (:func:`swarm_jax.fields.link_kd`, :func:`swarm_jax.fields.signed`). It lives only while a
    program is traced: it is never hashed, compared or recorded."""

    def __post_init__(self):  # the switches were checked on the reading it was made from
        pass


#: The most literal reading of every equation (docs/readings.md): what the text prints.
PAPER_LITERAL = ModelOptions(obstacle_sum="sum", link_kd="eq25_printed")

#: The reading the calibration to the paper's figures chose (``swarm-calibrate``,
#: docs/calibration.md), run under ``LIMITS["paper"]``: the project's default.
#: It departs from the literal text in two places: the obstacle term of eq. (11) is the mean over
#: the robots, not their sum (reading 2), and k_d puts the link zero at r0 (reading 7).
#: ``ModelOptions()`` is this reading.
PAPER_CALIBRATED = ModelOptions(
    obstacle_sum="mean",
    link_kd="zero_at_r0",
)

#: The reading the interpretation study chose when nothing limits the actuators: it reaches
#: both paper cases with their printed rotation directions, but (unlimited) by ejecting the
#: swarm at many times its cruise speed, not by a rotation at a limited velocity
#: (docs/calibration.md). It departs from the literal text in three places: F_op in eq. (19) is
#: the sum over the sensed obstacles (reading 5a), w uses ||F_t|| + ||F_op|| (5b) and k_d puts
#: the link zero at r0 (7).
ESCAPE_UNLIMITED = ModelOptions(
    obstacle_sum="sum",
    rotation_gain_force="sum_sensed",
    rotation_gain_norm="sum_of_norms",
    link_kd="zero_at_r0",
)

#: The default of ``ModelOptions()``, ``simulate``, ``swarm-sim``, ``swarm-sweep`` and
#: ``swarm-search``.
DEFAULT_MODEL = PAPER_CALIBRATED
assert DEFAULT_MODEL == ModelOptions(), "one default everywhere"

Integrator = Literal["semi_implicit_euler", "rk4"]
Neighbours = Literal["dense", "cells", "auto"]
Saturation = Literal["hard", "smooth"]


@dataclass(frozen=True)
class Capacities:
    """Fixed sizes of the neighbour structure (:mod:`swarm_jax.neighbours`), per robot.

    * ``obstacle_candidates``: obstacles in the 3 x 3 cells around a robot (cells of side
      ``r_beta + skin``), read when its lists are rebuilt;
    * ``obstacle_slots``: obstacles within ``r_beta + skin`` of it (the obstacle term, eq. 11);
    * ``robot_candidates``, ``robot_slots``: the same for robots within ``r_alpha + skin``
      (the link term, eq. 21).

    A variant that needs more is flagged and rerun with more (never truncated); while nothing
    overflows, the capacities change no number.
    """

    obstacle_candidates: int
    obstacle_slots: int
    robot_candidates: int
    robot_slots: int

    def __post_init__(self):
        for f in fields(self):
            v = getattr(self, f.name)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise SwarmJaxError(f"sim.capacities.{f.name} must be a positive integer, "
                                    f"got {v!r}")


@dataclass(frozen=True)
class SimOptions:
    """Static simulation options: they decide the compiled program.

    ``neighbours`` chooses how the obstacle and link sums find their pairs: ``dense`` (every
    pair, O(N M + N^2)), ``cells`` (neighbour lists built from a cell grid inside the step,
    :mod:`swarm_jax.neighbours`) or ``auto`` (by the numbers of robots and obstacles: dense for
    small swarms such as the paper's). ``neighbour_skin`` (length units) widens the lists beyond
    ``r_beta`` and ``r_alpha`` so that they are rebuilt only when some robot has moved half of
    it; ``capacities`` are their sizes (``None``: sized from the scenario by
    :func:`swarm_jax.simulate` and the sweep engine).

    ``saturation`` is how the actuator limits ``v_max``, ``u_max`` are imposed (a modelling
    choice, :mod:`swarm_jax.dynamics`): ``hard`` the norm clamp (the default of every result),
    ``smooth`` ``u u_max / sqrt(u_max^2 + |u|^2)`` on the input and, on the velocity, the
    identity up to ``0.9 v_max`` then a smooth approach to ``v_max``; differentiable, for
    gradient work: under the clamp the magnitude of a saturated input or velocity passes no
    derivative (docs/search.md, gradients through the actuator limits).
    """

    n_steps: int = 12000  # 600 s: the limited swarm needs about 430 s for the wall case
    integrator: Integrator = "semi_implicit_euler"
    metric_every: int = 10  # slow metrics (formation, reaching, stalling) every k steps
    record_every: int = 0  # 0: no trajectory; k > 0: record every k-th step
    neighbours: Neighbours = "auto"
    neighbour_skin: float = 6.0
    capacities: Capacities | None = None
    saturation: Saturation = "hard"

    def __post_init__(self):
        for key in ("n_steps", "metric_every"):
            v = getattr(self, key)
            if not isinstance(v, int) or isinstance(v, bool) or v < 1:
                raise SwarmJaxError(f"sim.{key} must be a positive integer, got {v!r}")
        _check_choice("sim.integrator", self.integrator, Integrator)
        if self.n_steps >= 2**31:  # the horizon the program takes is an int32 (horizon())
            raise SwarmJaxError(f"sim.n_steps must be below 2**31 (the horizon is an int32 in "
                                f"the program), got {self.n_steps}")
        if self.n_steps % self.metric_every:
            raise SwarmJaxError(f"sim.n_steps ({self.n_steps}) must be a multiple of "
                                f"sim.metric_every ({self.metric_every})")
        if not isinstance(self.record_every, int) or self.record_every < 0:
            raise SwarmJaxError(f"sim.record_every must be >= 0, got {self.record_every!r}")
        if self.record_every % self.metric_every:
            raise SwarmJaxError(f"sim.record_every ({self.record_every}) must be a multiple of "
                                f"sim.metric_every ({self.metric_every})")
        if self.record_every > self.n_steps:  # no step would be recorded
            raise SwarmJaxError(f"sim.record_every ({self.record_every}) must be <= sim.n_steps "
                                f"({self.n_steps})")
        _check_choice("sim.neighbours", self.neighbours, Neighbours)
        _check_choice("sim.saturation", self.saturation, Saturation)
        skin = self.neighbour_skin
        if (isinstance(skin, bool) or not isinstance(skin, (int, float))
                or not math.isfinite(skin) or skin <= 0):
            raise SwarmJaxError(f"sim.neighbour_skin must be a finite number > 0, got {skin!r}")
        if self.capacities is not None and not isinstance(self.capacities, Capacities):
            raise SwarmJaxError(f"sim.capacities must be a Capacities or None, "
                                f"got {self.capacities!r}")

    def program(self) -> SimOptions:
        """The options that name this one's compiled program in :func:`swarm_jax.simulate` and a
        study: with no trajectory recorded, ``n_steps`` at ``metric_every`` (the program takes
        the horizon as data, :meth:`horizon`), so that runs which differ in their horizon alone
        share one program; with a trajectory recorded, these options as they are (its length
        is a shape). The horizon is the trip count of the loop over blocks, which computes the
        same thing every trip: the numbers are the bits of a program compiled for the horizon
        (tested)."""
        return self if self.record_every else dataclasses.replace(self, n_steps=self.metric_every)

    def horizon(self):
        """``n_steps`` as the data :meth:`program`'s program takes (an int32 scalar), or
        ``None`` when a trajectory is recorded (the horizon is then part of the program)."""
        return None if self.record_every else np.int32(self.n_steps)


# --------------------------------------------------------------------------------------------
# Validation of parameter values (before anything compiles).

_POSITIVE = (
    "gains.k_tp",
    "gains.k_tv",
    "gains.r_tau",
    "gains.k_op",
    "gains.k_od",
    "gains.r_beta",
    "gains.k_1j",
    "gains.k_2j",
    "gains.k_jv",
    "gains.r0",
    "gains.r1",
    "gains.r_alpha",
    "sim.dt",
    "sim.v_max",
    "sim.u_max",
    "metric.goal_radius",
    "metric.stall_speed",
    "metric.stall_time",
    "metric.overspeed_factor",
    "metric.implausible_factor",
    "metric.turn_angle",
    "metric.left_cone",
)
_NON_NEGATIVE = (
    "gains.k_ov", "metric.robot_radius", "metric.obstacle_radius", "metric.settle_time",
    "metric.limit_tolerance", "metric.direction_time",
)


#: Parameters for which ``inf`` means "no limit" (the actuator limits of eq. 1).
UNBOUNDED: tuple[str, ...] = ("sim.v_max", "sim.u_max")


#: Lengths: compared with (squared) distances between robots, obstacles and the target, so
#: bounded like a coordinate (:func:`swarm_jax.scenarios.max_coordinate`).
LENGTHS: tuple[str, ...] = (
    "gains.r_tau", "gains.r_beta", "gains.r0", "gains.r1", "gains.r_alpha",
    "metric.goal_radius", "metric.robot_radius", "metric.obstacle_radius",
)


def dtype_violations(flat: dict, dtype) -> list[tuple[str, object]]:
    """The rules of the run's float ``dtype`` that ``flat`` breaks (pairs as
    :func:`param_violations`): a finite value that overflows to ``inf`` in ``dtype``, a
    nonzero one below its smallest normal number (it would flush to 0, or lose its digits:
    float32 ``tiny`` = 1.2e-38), and a length (:data:`LENGTHS`) above the largest safe
    coordinate, ``sqrt(finfo.max) / 4`` (its square must stay finite; float32: 4.6e18).
    Checked in float64, so the rules of float32 are those a float64 run does not have."""
    fi = np.finfo(dtype)
    name = np.dtype(dtype).name
    length = float(np.sqrt(fi.max) / 4)
    f = {k: np.asarray(v, dtype=np.float64) for k, v in flat.items()}
    shape = np.broadcast_shapes(*(v.shape for v in f.values()))
    rules: list[tuple[str, object]] = []
    for k, v in f.items():
        finite = np.isfinite(v)
        with np.errstate(over="ignore"):
            cast = v.astype(dtype)
        rules.append((f"{k} overflows {name} (largest finite {float(fi.max):.3g}; "
                      f"float64 holds more)", finite & ~np.isfinite(cast)))
        rules.append((f"{k} underflows {name} (smallest normal {float(fi.tiny):.3g}; "
                      f"give 0, or run in float64)", finite & (v != 0) & (np.abs(v) < fi.tiny)))
        if k in LENGTHS:
            rules.append((f"{k} is a length above the largest safe magnitude in {name}, "
                          f"sqrt(finfo.max)/4 = {length:.3g} (its square must not overflow)",
                          finite & np.isfinite(cast) & (np.abs(v) > length)))
    return [(m, np.broadcast_to(b, shape)) for m, b in rules if np.any(b)]


def param_violations(flat: dict, dtype=None) -> list[tuple[str, object]]:
    """Every rule a parameter set breaks, as ``(message, mask)`` pairs; ``mask`` marks the
    offending elements (leaves may be batched). One rule table serves
    :func:`validate_params` (which raises) and the sweep's feasibility filter (which counts).

    ``flat`` maps dotted names (``"gains.c1"``) to scalars or arrays (the names of the rules),
    or is a :class:`Params` (read as :func:`flat_params` names it). The rotational constants
    obey eq. (20)'s rules: ``-1 < c1``, ``0 < c2``, ``c1 < c2``. With ``dtype`` (the run's
    float dtype) the rules of :func:`dtype_violations` too.
    """
    if isinstance(flat, Params):
        flat = flat_params(flat)
    f = {k: np.asarray(v, dtype=float) for k, v in flat.items()}
    shape = np.broadcast_shapes(*(v.shape for v in f.values()))
    rules: list[tuple[str, object]] = []

    def rule(message, bad):
        bad = np.broadcast_to(bad, shape)
        if bad.any():
            rules.append((message, bad))

    for k, v in f.items():
        if k in UNBOUNDED:
            rule(f"{k} must be a number (inf: no limit)", np.isnan(v) | (v == -np.inf))
        else:
            rule(f"{k} must be finite", ~np.isfinite(v))
    for k in _POSITIVE:
        rule(f"{k} must be > 0", f[k] <= 0)
    for k in _NON_NEGATIVE:
        rule(f"{k} must be >= 0", f[k] < 0)
    c1, c2 = f["gains.c1"], f["gains.c2"]
    rule("gains.c1 must be > -1 (eq. 20)", c1 <= -1)
    rule("gains.c2 must be > 0 (eq. 20)", c2 <= 0)
    rule("gains.c1 must be < gains.c2 (eq. 20)", c1 >= c2)
    rule("metric.turn_angle must be < 180 (degrees)", f["metric.turn_angle"] >= 180)
    rule("metric.left_cone must be < 180 (degrees)", f["metric.left_cone"] >= 180)
    if dtype is not None:
        rules += dtype_violations(flat, dtype)
    # docs/readings.md, reading 8: the neighbour radius must exceed the links' rest length r0,
    # or a formation at r0 has no link to hold it (after the range rules, which name a
    # length that is too large for its dtype first)
    r_alpha, r0 = f["gains.r_alpha"], f["gains.r0"]
    rule("gains.r_alpha must be > gains.r0 (a link must reach beyond its rest length)",
         np.isfinite(r_alpha) & np.isfinite(r0) & (r0 > 0) & (r_alpha > 0) & (r_alpha <= r0))
    return rules


def validate_params(params: Params, dtype=None) -> None:
    """Raise ``ValueError`` naming the key and the rule for the first invalid value.

    Works on scalars and on batched leaves (every element is checked). ``dtype``: the float
    dtype of the run (``float32``, ``float64``), whose range the values must fit
    (:func:`dtype_violations`); None checks the rules of every dtype only.
    """
    flat = _check_leaves(params)
    for message, bad in param_violations(flat, dtype):
        keys = [k for k in flat if message.startswith(k) or f" {k}" in message]
        shown = ", ".join(
            f"{k}={_offending(np.asarray(flat[k], float), bad)}" for k in dict.fromkeys(keys))
        raise SwarmJaxError(f"{message}, got {shown}")


def _check_leaves(params) -> dict:
    """Refuse a ``Params`` whose structure or leaves are not numbers (a string, None, a
    complex), naming the key, before any rule is read; returns its :func:`flat_params` (the
    names the rules read)."""
    if not isinstance(params, Params):
        raise SwarmJaxError(f"params must be a swarm_jax.Params, got {type(params).__name__}")
    for group, cls in (("gains", Gains), ("sim", SimParams), ("metric", MetricParams)):
        if not isinstance(getattr(params, group), cls):
            raise SwarmJaxError(f"params.{group} must be a swarm_jax.{cls.__name__}, got "
                                f"{type(getattr(params, group)).__name__}")
    flat = flat_params(params)
    for k, v in flat.items():
        if isinstance(v, str | bytes | bool) or v is None:
            raise SwarmJaxError(f"{k} must be a number, got {v!r}")
        a = np.asarray(v)
        if not (np.issubdtype(a.dtype, np.floating) or np.issubdtype(a.dtype, np.integer)):
            raise SwarmJaxError(f"{k} must be a real number, got {v!r} ({a.dtype})")
    return flat


def _offending(v, bad):
    v = np.broadcast_to(v, np.shape(bad))
    return v.item() if v.ndim == 0 else v[bad][:3].tolist()
