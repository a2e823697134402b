"""Scenarios: start positions, obstacles and target, as a pytree of arrays.

The paper's two cases are fixed layouts (Sec. IV). Procedural families are pure functions of a
PRNG key and a static :class:`ScenarioSpec` (:func:`make_scenario` ``(key, spec)``), so a
batch is a ``vmap`` over keys and any variant is rebuilt from its seed and index.

Different numbers of robots or obstacles share one compiled program through padding: every
scenario carries ``robot_mask`` and ``obstacle_mask`` and inactive entries exert and feel no force.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass, fields
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np

from swarm_jax.errors import SwarmJaxError, check_seed, check_type


@jax.tree_util.register_dataclass
@dataclass(frozen=True)
class Scenario:
    """One environment. Shapes for one scenario (a batch adds a leading axis to every leaf).

    robot_x, robot_y, robot_mask: (n_robots,) start positions, active robots.
    obstacle_x, obstacle_y, obstacle_vx, obstacle_vy, obstacle_mask: (n_obstacles,) positions at
        t = 0, velocities ``v_o`` (eq. 11), active obstacles.
    rotation_dir: (n_obstacles,) ``c_or`` of eq. (17): +1 clockwise, -1 counter-clockwise.
    target_x, target_y, target_vx, target_vy: () target at t = 0 and its velocity ``v_t`` (eq. 9).
    is_trap: () 1.0 for trap families (escape is defined), else 0.0.
    """

    robot_x: jax.Array
    robot_y: jax.Array
    robot_mask: jax.Array
    obstacle_x: jax.Array
    obstacle_y: jax.Array
    obstacle_vx: jax.Array
    obstacle_vy: jax.Array
    obstacle_mask: jax.Array
    rotation_dir: jax.Array
    target_x: jax.Array
    target_y: jax.Array
    target_vx: jax.Array
    target_vy: jax.Array
    is_trap: jax.Array

    @property
    def n_robots(self) -> int:
        return self.robot_x.shape[-1]

    @property
    def n_obstacles(self) -> int:
        return self.obstacle_x.shape[-1]


def max_coordinate(dtype) -> float:
    """The largest coordinate magnitude a run in ``dtype`` accepts: ``sqrt(finfo.max) / 4``
    (float32: 4.6e18, float64: 3.4e153).

    Why: the force laws and the metrics square distances. Two points whose coordinates are at
    most ``M`` in magnitude differ by at most ``2M`` per axis, so their squared distance is at
    most ``8 M^2``; with ``M = sqrt(finfo.max) / 4`` that is ``finfo.max / 2``, finite with a
    factor of 2 to spare. In float32 a coordinate of 1e20 would square to ``inf``."""
    return float(np.sqrt(np.finfo(dtype).max) / 4)


def run_dtype(dtype=None) -> np.dtype:
    """``dtype`` as a NumPy float dtype; JAX's default float (float32 unless x64) for None."""
    d = np.dtype(jnp.result_type(float) if dtype is None else dtype)
    if d not in (np.float32, np.float64):
        raise SwarmJaxError(f"dtype must be float32 or float64, got {d}")
    if d == np.float64 and jnp.result_type(float) != jnp.float64:  # x64 off (here)
        raise SwarmJaxError("dtype float64 needs JAX's 64-bit mode: "
                            "jax.config.update('jax_enable_x64', True) first")
    return d


def check_coordinates(key: str, values, dtype, what: str = "coordinates") -> None:
    """Refuse (``ValueError`` naming ``key``) non-finite values and magnitudes above
    :func:`max_coordinate` of ``dtype``; ``values`` is an array of any shape."""
    v = np.asarray(values, dtype=np.float64)
    if not np.isfinite(v).all():
        bad = v[~np.isfinite(v)][:3].tolist()
        raise SwarmJaxError(f"{key} has non-finite {what}: {bad}")
    limit = max_coordinate(dtype)
    if v.size and np.abs(v).max() > limit:
        raise SwarmJaxError(
            f"{key} has {what} of magnitude {np.abs(v).max():.3g}, above the largest safe "
            f"magnitude in {np.dtype(dtype).name}, sqrt(finfo.max)/4 = {limit:.3g} (a squared "
            f"distance must not overflow); use sim.dtype=float64 or smaller units")


def _refuse_booleans(key: str, value) -> None:
    """A coordinate is a number: ``True`` would read as 1, silently."""
    def walk(v):
        if isinstance(v, bool | np.bool_):
            return True
        if isinstance(v, np.ndarray | jax.Array):
            return np.dtype(v.dtype).kind == "b"
        return isinstance(v, list | tuple) and any(walk(x) for x in v)

    if walk(value):
        raise SwarmJaxError(f"{key} must be numbers, not booleans, got {value!r:.80}")


def _points(key: str, value, min_count: int, need: str = "") -> np.ndarray:
    """``value`` as a ``(k, 2)`` array of points, or a ``ValueError`` naming ``key`` and the
    shape it has; an empty list is ``(0, 2)``."""
    _refuse_booleans(key, value)
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise SwarmJaxError(f"{key} must be a list of [x, y] points (shape (k, 2)) of numbers, "
                            f"got {value!r}") from None
    if a.ndim == 1 and a.size == 0:
        a = a.reshape(0, 2)
    if a.ndim != 2 or a.shape[1] != 2:
        raise SwarmJaxError(f"{key} must be a list of [x, y] points (shape (k, 2)), got shape "
                            f"{a.shape}")
    if a.shape[0] < min_count:
        raise SwarmJaxError(f"{key} needs {need or f'at least {min_count} points'}, got "
                            f"{a.shape[0]}")
    return a


def _vector(key: str, value) -> np.ndarray:
    """``value`` as one ``[x, y]`` (shape ``(2,)``), or a ``ValueError`` naming ``key``."""
    _refuse_booleans(key, value)
    try:
        a = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise SwarmJaxError(f"{key} must be one [x, y] of numbers, got {value!r}") from None
    if a.shape != (2,):
        raise SwarmJaxError(f"{key} must be one [x, y] (shape (2,)), got shape {a.shape}")
    return a


def from_points(
    robots,
    obstacles,
    target,
    rotation: float | list[float] = 1.0,
    target_velocity=(0.0, 0.0),
    obstacle_velocity=None,
    is_trap: bool = False,
    dtype=None,
) -> Scenario:
    """Build one scenario from plain coordinates, validated first (``ValueError`` naming the
    argument, its shape and the rule).

    ``robots``: ``(n, 2)``, ``n >= 2``; ``obstacles``: ``(m, 2)``, ``m >= 0``; ``target``:
    ``(2,)``; ``rotation``: ``c_or`` of eq. (17), +1 or -1, one for all or ``(m,)``;
    ``target_velocity`` ``(2,)``; ``obstacle_velocity`` ``(2,)`` for all or ``(m, 2)``.
    ``dtype``: the run's float dtype (JAX's default float if None); coordinates are checked in
    it (finite, at most :func:`max_coordinate`).

    No obstacle (``obstacles=[]``) is open space: the scenario keeps one obstacle slot,
    masked (``obstacle_mask`` False), so that its shapes are those of any other scenario."""
    f = run_dtype(dtype)
    robots = _points("scenario.robots", robots, 2, "at least two robots (N >= 2)")
    obstacles = _points("scenario.obstacles", obstacles, 0)
    target = _vector("scenario.target", target)
    tv = _vector("scenario.target_velocity", target_velocity)
    m = obstacles.shape[0]
    if obstacle_velocity is None:
        vel = np.zeros((m, 2))
    else:
        _refuse_booleans("scenario.obstacle_velocity", obstacle_velocity)
        vel = np.asarray(obstacle_velocity, dtype=np.float64)
        if vel.shape == (2,):
            vel = np.broadcast_to(vel, (m, 2))
        elif vel.shape != (m, 2):
            raise SwarmJaxError(f"scenario.obstacle_velocity must be one [vx, vy] or one per "
                                f"obstacle (shape ({m}, 2)), got shape {vel.shape}")
    _refuse_booleans("scenario.rotation", rotation)
    rot = np.asarray(rotation, dtype=np.float64)
    if rot.ndim == 0:
        rot = np.full(m, float(rot))
    elif rot.shape != (m,):
        raise SwarmJaxError(f"scenario.rotation must be one value or one per obstacle (shape "
                            f"({m},)), got shape {rot.shape}")
    for key, arr in [("scenario.robots", robots), ("scenario.obstacles", obstacles),
                     ("scenario.target", target)]:
        check_coordinates(key, arr, f)
    for key, arr in [("scenario.target_velocity", tv), ("scenario.obstacle_velocity", vel)]:
        check_coordinates(key, arr, f, "velocities")
    if not np.isin(rot, (-1.0, 1.0)).all():
        raise SwarmJaxError(f"scenario.rotation must be +1 (cw) or -1 (ccw) per obstacle, got "
                            f"{rot.tolist()}")
    omask = np.ones(m, bool)
    if m == 0:  # open space: one masked slot keeps the obstacle axis
        obstacles, vel, rot, omask = np.zeros((1, 2)), np.zeros((1, 2)), np.ones(1), \
            np.zeros(1, bool)
    return Scenario(
        robot_x=on_device(robots[:, 0], f),
        robot_y=on_device(robots[:, 1], f),
        robot_mask=on_device(np.ones(robots.shape[0], bool)),
        obstacle_x=on_device(obstacles[:, 0], f),
        obstacle_y=on_device(obstacles[:, 1], f),
        obstacle_vx=on_device(vel[:, 0], f),
        obstacle_vy=on_device(vel[:, 1], f),
        obstacle_mask=on_device(omask),
        rotation_dir=on_device(rot, f),
        target_x=on_device(target[0], f),
        target_y=on_device(target[1], f),
        target_vx=on_device(tv[0], f),
        target_vy=on_device(tv[1], f),
        is_trap=on_device(float(is_trap), f),
    )


def on_device(x, dtype=None) -> jax.Array:
    """``x`` as a JAX array of ``dtype``, cast on the host (NumPy rounds as XLA does) and put on
    the device as it is: ``jnp.asarray`` of host data runs an identity or conversion program
    per shape, which every process traces and lowers again (a study's scenarios are built
    at every command's start)."""
    return jax.device_put(np.asarray(x, dtype))


def validate_scenario(scn: Scenario) -> None:
    """Refuse (``ValueError`` naming the field) a scenario, single or batched, whose arrays
    disagree in shape, or whose coordinates or velocities are non-finite or above
    :func:`max_coordinate` of its own dtype, or whose rotation directions are not +-1 where
    an obstacle is active, or that has no active robot (in any scenario of a batch). What
    :func:`swarm_jax.simulate` checks before compiling."""
    check_type("scenario", scn, Scenario, " (from_points, make_scenario, paper_u_trap, ...)")
    f = scn.robot_x.dtype
    if not jnp.issubdtype(f, jnp.floating):
        raise SwarmJaxError(f"scenario.robot_x must be a float array, got {f}")
    f = run_dtype(f)
    rshape, oshape = np.shape(scn.robot_x), np.shape(scn.obstacle_x)
    if len(rshape) < 1 or rshape[-1] < 1:
        raise SwarmJaxError(f"scenario.robot_x must have shape (*B, n), n >= 1, got {rshape}")
    groups = {rshape: ("robot_x", "robot_y", "robot_mask"),
              oshape: ("obstacle_x", "obstacle_y", "obstacle_vx", "obstacle_vy",
                       "obstacle_mask", "rotation_dir")}
    for shape, names in groups.items():
        for name in names:
            if np.shape(getattr(scn, name)) != shape:
                raise SwarmJaxError(f"scenario.{name} has shape {np.shape(getattr(scn, name))}, "
                                    f"but scenario.{names[0]} has shape {shape}")
    batch = rshape[:-1]
    for name in ("target_x", "target_y", "target_vx", "target_vy", "is_trap"):
        if np.shape(getattr(scn, name)) != batch:
            raise SwarmJaxError(f"scenario.{name} has shape {np.shape(getattr(scn, name))}, "
                                f"but the scenario batch has shape {batch}")
    if oshape[:-1] != batch:
        raise SwarmJaxError(f"scenario.obstacle_x has shape {oshape}, but the scenario batch has "
                            f"shape {batch}")
    empty = ~np.asarray(scn.robot_mask, bool).any(-1)
    if empty.any():
        at = "" if not batch else f" at batch index {np.argwhere(empty)[:3].tolist()}"
        raise SwarmJaxError(f"scenario.robot_mask has no active robot{at}: an empty swarm is no "
                            "scenario (it would reach its target vacuously)")
    for name in ("robot_x", "robot_y", "obstacle_x", "obstacle_y", "target_x", "target_y"):
        check_coordinates(f"scenario.{name}", np.asarray(getattr(scn, name)), f)
    for name in ("obstacle_vx", "obstacle_vy", "target_vx", "target_vy"):
        check_coordinates(f"scenario.{name}", np.asarray(getattr(scn, name)), f, "velocities")
    rot, omask = np.asarray(scn.rotation_dir), np.asarray(scn.obstacle_mask, bool)
    if not np.isin(rot[omask], (-1.0, 1.0)).all():
        raise SwarmJaxError(f"scenario.rotation_dir must be +1 (cw) or -1 (ccw) for every active "
                            f"obstacle, got {np.unique(rot[omask])[:5].tolist()}")


# ------------------------------------------------------------------------------------------
# The paper's cases (Sec. IV)

PAPER_ROBOTS_U = [(20, 180), (30, 230), (40, 170), (10, 210)]
PAPER_U_OBSTACLES_PRINTED = [
    (200, 150), (200, 180), (200, 210), (200, 400), (180, 135),
    (160, 135), (140, 135), (180, 255), (180, 255), (160, 255),
]
#: reading 10: p_o4 = (200, 240); p_o8..p_o10 mirror p_o5..p_o7 at y = 255.
PAPER_U_OBSTACLES_CORRECTED = [
    (200, 150), (200, 180), (200, 210), (200, 240), (180, 135),
    (160, 135), (140, 135), (180, 255), (160, 255), (140, 255),
]
PAPER_U_TARGET = (280, 180)

PAPER_ROBOTS_WALL = [(10, 340), (30, 290), (40, 320), (60, 360)]
PAPER_WALL_OBSTACLES = [
    (230, 240), (230, 270), (230, 300), (230, 330), (140, 240),
    (170, 240), (200, 240), (140, 150), (140, 180), (140, 210),
]
PAPER_WALL_TARGET = (300, 300)


def paper_u_trap(corrected: bool = True) -> Scenario:
    """Case 1 (Fig. 6): U-shaped obstacle, clockwise rotation, target (280, 180); one
    scenario, robot leaves ``(n,)``, obstacle leaves ``(m,)``."""
    obstacles = PAPER_U_OBSTACLES_CORRECTED if corrected else PAPER_U_OBSTACLES_PRINTED
    return from_points(PAPER_ROBOTS_U, obstacles, PAPER_U_TARGET, rotation=1.0, is_trap=True)


def paper_wall() -> Scenario:
    """Case 2 (Fig. 8): wall of ten obstacles, counter-clockwise rotation, target (300, 300);
    one scenario, robot leaves ``(n,)``, obstacle leaves ``(10,)``."""
    return from_points(PAPER_ROBOTS_WALL, PAPER_WALL_OBSTACLES, PAPER_WALL_TARGET, rotation=-1.0,
                       is_trap=True)


# ------------------------------------------------------------------------------------------
# Procedural families

Family = Literal["u_trap", "wall", "l_shape", "clutter", "open"]
Rotation = Literal["cw", "ccw", "random"]
FAMILIES: tuple[str, ...] = Family.__args__
PAPER_CASES = {
    "paper_u_trap": lambda: paper_u_trap(True),
    "paper_u_trap_printed": lambda: paper_u_trap(False),
    "paper_wall": paper_wall,
}


@dataclass(frozen=True)
class ScenarioSpec:
    """Static description of a procedural family; ranges are ``(low, high)``, sampled uniformly.

    Geometry is built in a canonical frame (the obstacle opens towards -x, the target lies at +x
    behind it), then rotated by ``orientation_deg`` about the obstacle and moved to ``center``.
    """

    family: Family = "u_trap"
    n_robots: int = 4
    n_obstacles: int = 16  # padded maximum; obstacles that do not fit are masked out
    rotation: Rotation = "random"
    center: tuple[float, float] = (200.0, 200.0)
    position_jitter: float = 20.0  # the obstacle centre moves uniformly within this radius
    mouth_width: tuple[float, float] = (90.0, 140.0)  # U-trap opening (also wall length)
    depth: tuple[float, float] = (40.0, 80.0)  # U-trap arm length (also L-shape arm)
    orientation_deg: tuple[float, float] = (-30.0, 30.0)
    spacing: tuple[float, float] = (18.0, 26.0)  # distance between neighbouring obstacles
    start_distance: tuple[float, float] = (120.0, 160.0)  # start cluster from the obstacle
    target_distance: tuple[float, float] = (60.0, 100.0)  # target behind the obstacle
    cluster_size: float = 50.0  # robots start in a square of this side (jittered grid)
    clutter_box: float = 140.0  # clutter: obstacles uniform in a square of this side

    def __post_init__(self):
        # ranges and the centre given as lists are read as the tuples they stand for (checked
        # below, and the spec stays hashable: the generators are cached by spec)
        for f in fields(self):
            if isinstance(getattr(self, f.name), list):
                object.__setattr__(self, f.name, tuple(getattr(self, f.name)))
        if self.family not in FAMILIES:
            raise SwarmJaxError(
                f"scenario.family must be one of {list(FAMILIES)}, got {self.family!r}")
        if self.rotation not in Rotation.__args__:
            raise SwarmJaxError(f"scenario.rotation must be cw, ccw or random, "
                                f"got {self.rotation!r}")
        if self.n_robots < 2:
            raise SwarmJaxError(f"scenario.n_robots must be >= 2 (N >= 2), got {self.n_robots}")
        if self.n_obstacles < 1:
            raise SwarmJaxError(f"scenario.n_obstacles must be >= 1, got {self.n_obstacles}")
        for key in ("position_jitter", "cluster_size", "clutter_box"):
            v = getattr(self, key)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise SwarmJaxError(f"scenario.{key} must be a finite number >= 0, got {v!r}")
        if self.cluster_size <= 0:
            raise SwarmJaxError(f"scenario.cluster_size must be > 0, got {self.cluster_size}")
        if len(self.center) != 2 or not all(math.isfinite(c) for c in self.center):
            raise SwarmJaxError(f"scenario.center must be a finite [x, y], got {list(self.center)}")
        for f in fields(self):
            v = getattr(self, f.name)
            if isinstance(v, tuple) and f.name != "center":
                lo, hi = v
                if not (math.isfinite(lo) and math.isfinite(hi)) or lo > hi:
                    raise SwarmJaxError(
                        f"scenario.{f.name} must be a finite range low <= high, got {v}")
                if f.name in ("mouth_width", "depth", "spacing", "start_distance") and lo <= 0:
                    raise SwarmJaxError(f"scenario.{f.name} must be > 0, got {v}")


def _uniform(key, rng: tuple[float, float], shape=()):
    return jax.random.uniform(key, shape, minval=rng[0], maxval=rng[1])


def _polyline_points(vertices: jax.Array, spacing, n: int):
    """``n`` candidate points every ``spacing`` along a polyline (k, 2); mask those past its end."""
    seg = vertices[1:] - vertices[:-1]
    seg_len = jnp.linalg.norm(seg, axis=-1)
    cum = jnp.concatenate([jnp.zeros(1), jnp.cumsum(seg_len)])
    s = jnp.arange(n) * spacing
    idx = jnp.clip(jnp.searchsorted(cum, s, side="right") - 1, 0, seg.shape[0] - 1)
    frac = (s - cum[idx]) / seg_len[idx]
    pts = vertices[idx] + frac[:, None] * seg[idx]
    return pts, s <= cum[-1] + 1e-6


def _obstacle_polyline(spec: ScenarioSpec, key) -> jax.Array:
    """Canonical-frame polyline of the family (obstacle back at x = 0, opening towards -x)."""
    kw, kd = jax.random.split(key)
    w = _uniform(kw, spec.mouth_width)
    d = _uniform(kd, spec.depth)
    if spec.family == "u_trap":  # arm, back wall, arm
        return jnp.array([[-1.0, 0.0], [0.0, 0.0], [0.0, 0.0], [-1.0, 0.0]]) * d + jnp.array(
            [[0.0, -0.5], [0.0, -0.5], [0.0, 0.5], [0.0, 0.5]]) * w
    if spec.family == "l_shape":  # back wall, one arm
        return jnp.stack([jnp.array([0.0, 0.5]) * w, jnp.array([0.0, -0.5]) * w,
                          jnp.array([-1.0, -0.5]) * jnp.stack([d, w])])
    # wall
    return jnp.array([[0.0, -0.5], [0.0, 0.5]]) * w


def start_cluster(key: jax.Array, n: int, size: float) -> jax.Array:
    """``n`` random start positions in a square of side ``size`` centred on 0, unlinked as
    the paper's are but never on top of each other: one per cell of a jittered grid (cells
    drawn at random), so two robots are at least 0.4 cell sides apart. Shape ``(n, 2)``."""
    k_cells, k_jit = jax.random.split(key)
    side = math.ceil(math.sqrt(n))
    cell = size / side
    cells = jax.random.permutation(k_cells, side * side)[:n]
    centres = (jnp.stack([cells % side, cells // side], axis=-1) + 0.5) * cell - size / 2
    return centres + jax.random.uniform(k_jit, (n, 2), minval=-0.3, maxval=0.3) * cell


def lattice(n: int, spacing: float) -> jax.Array:
    """``n`` start positions on a square lattice of pitch ``spacing`` (``r0``, the desired
    link distance, makes every neighbour a link at rest), ``ceil(sqrt(n))`` per row, rows
    filled in turn, centred on 0. Shape ``(n, 2)``; the large scenes of :mod:`swarm_jax.maps`
    start their swarms this way."""
    if n < 1 or not (math.isfinite(spacing) and spacing > 0):
        raise SwarmJaxError(f"a lattice needs n >= 1 robots and spacing > 0, got n={n}, "
                            f"spacing={spacing}")
    cols = math.ceil(math.sqrt(n))
    i = np.arange(n)
    grid = np.stack([i % cols, i // cols], axis=-1).astype(float)
    grid -= (grid.max(0) + grid.min(0)) / 2
    return jnp.asarray(grid * spacing)


def make_scenario(key: jax.Array, spec: ScenarioSpec) -> Scenario:
    """One procedural scenario of ``spec.family``: a pure function of ``key``; robot leaves
    ``(spec.n_robots,)``, obstacle leaves ``(spec.n_obstacles,)``.

    Robots start in a square cluster (:func:`start_cluster`) ``start_distance`` in front of
    the obstacle, the target
    lies ``target_distance`` behind it. Batch with ``jax.vmap(lambda k: make_scenario(k, spec))``.
    """
    k_geo, k_sp, k_rot, k_pos, k_start, k_cl, k_tg, k_dir, k_clut = jax.random.split(key, 9)
    m = spec.n_obstacles
    if spec.family == "clutter":
        pts = (jax.random.uniform(k_clut, (m, 2)) - 0.5) * spec.clutter_box
        omask = jnp.ones(m, bool)
    elif spec.family == "open":
        pts = jnp.zeros((m, 2))
        omask = jnp.zeros(m, bool)
    else:
        verts = _obstacle_polyline(spec, k_geo)
        pts, omask = _polyline_points(verts, _uniform(k_sp, spec.spacing), m)
    start_d = _uniform(k_start, spec.start_distance)
    depth_hint = spec.depth[1] if spec.family in ("u_trap", "l_shape") else 0.0
    start = jnp.array([-depth_hint, 0.0]) - jnp.stack([start_d, 0.0])
    robots = start + start_cluster(k_cl, spec.n_robots, spec.cluster_size)
    target = jnp.stack([_uniform(k_tg, spec.target_distance), 0.0])
    theta = jnp.deg2rad(_uniform(k_rot, spec.orientation_deg))
    rot = jnp.array([[jnp.cos(theta), -jnp.sin(theta)], [jnp.sin(theta), jnp.cos(theta)]])
    r = jnp.sqrt(jax.random.uniform(k_pos)) * spec.position_jitter
    phi = jax.random.uniform(jax.random.fold_in(k_pos, 1)) * 2 * jnp.pi
    centre = jnp.asarray(spec.center) + r * jnp.stack([jnp.cos(phi), jnp.sin(phi)])
    place = lambda p: p @ rot.T + centre  # noqa: E731
    robots, pts, target = place(robots), place(pts), place(target)
    if spec.rotation == "random":
        c_or = jnp.where(jax.random.bernoulli(k_dir), 1.0, -1.0)
    else:
        c_or = jnp.asarray(1.0 if spec.rotation == "cw" else -1.0)
    f = jnp.result_type(float)
    zeros_m = jnp.zeros(m, f)
    return Scenario(
        robot_x=robots[:, 0].astype(f), robot_y=robots[:, 1].astype(f),
        robot_mask=jnp.ones(spec.n_robots, bool),
        obstacle_x=jnp.where(omask, pts[:, 0], 0.0).astype(f),
        obstacle_y=jnp.where(omask, pts[:, 1], 0.0).astype(f),
        obstacle_vx=zeros_m, obstacle_vy=zeros_m, obstacle_mask=omask,
        rotation_dir=jnp.full(m, c_or, f),
        target_x=target[0].astype(f), target_y=target[1].astype(f),
        target_vx=jnp.zeros((), f), target_vy=jnp.zeros((), f),
        is_trap=jnp.asarray(float(spec.family in ("u_trap", "l_shape")), f),
    )


#: Scenarios a family's generator program draws per call (:func:`make_batch`). Every count runs
#: this one program, block after block: so scenario ``i`` has the same bits in a batch of any
#: size (a program compiled for a single scenario rounded some coordinates otherwise, by one
#: float32 step, than the program for several), and a family compiles once whatever the counts
#: asked of it (a generator's program takes 3-4 s to compile on a 2-core CPU).
GENERATOR_BLOCK = 64


def make_batch(spec: ScenarioSpec, seed: int, count: int) -> Scenario:
    """``count`` scenarios of one family, leaves ``(count, n)`` / ``(count, m)``; scenario
    ``i`` uses ``fold_in(PRNGKey(seed), i)``, and its numbers do not depend on ``count``
    (drawn :data:`GENERATOR_BLOCK` at a time by one program)."""
    check_type("spec", spec, ScenarioSpec)
    check_seed("seed", seed)
    if isinstance(count, bool) or not isinstance(count, int):
        raise SwarmJaxError(f"count must be an integer, got {count!r}")
    if count < 1:
        raise SwarmJaxError(f"scenario.count must be >= 1, got {count}")
    root = jax.random.PRNGKey(seed)
    inside = isinstance(root, jax.core.Tracer)  # inside a transformation: its jit's options
    draw = _generator(spec, top=not inside)
    blocks = [draw(_block_keys(root, np.int32(start)))
              for start in range(0, count, GENERATOR_BLOCK)]
    if inside:  # joined where it runs
        return jax.tree_util.tree_map(lambda *xs: jnp.concatenate(xs)[:count], *blocks)
    # joined and cut on the host (on_device): no program depends on the count
    return jax.tree_util.tree_map(
        lambda *xs: on_device(np.concatenate([np.asarray(x) for x in xs])[:count]), *blocks)


@jax.jit
def _block_keys(root: jax.Array, start: jax.Array) -> jax.Array:
    """The keys of scenarios ``start ... start + GENERATOR_BLOCK - 1``: ``fold_in(root, i)``,
    ``(GENERATOR_BLOCK, 2)`` (integer operations: the same bits however they are compiled)."""
    return jax.vmap(lambda i: jax.random.fold_in(root, i))(start + jnp.arange(GENERATOR_BLOCK))


#: Compiler options of the generators' programs, by backend: on the CPU, LLVM at optimisation
#: level 1 instead of XLA's default (3). A generator runs once per study, so its program's
#: compile is what a study waits for: 1.3-2.3 s against 2.1-3.1 s per family here, with the
#: bits of the default's for every family, seed and dtype tried (``python -m
#: benchmarks.generator_options``; level 0 changes some bits: LLVM contracts no multiply-adds).
GENERATOR_OPTIONS: dict[str, dict] = {"cpu": {"xla_backend_optimization_level": 1}}


@functools.cache
def _generator(spec: ScenarioSpec, top: bool = True):
    """The batched generator of ``spec``, ``keys (GENERATOR_BLOCK, 2) -> Scenario``, one jitted
    function per spec: a process that builds the same family twice (a study's scenario groups,
    a notebook's cells, the tests) traces and compiles it once, not once per call. At the top
    level (``top``) compiled with :data:`GENERATOR_OPTIONS`; inside another program a plain
    ``jax.jit`` (JAX takes compiler options on the outermost jit only)."""
    draw = jax.vmap(functools.partial(make_scenario, spec=spec))
    if not top:
        return jax.jit(draw)
    return jax.jit(draw, compiler_options=GENERATOR_OPTIONS.get(jax.default_backend()))


# ------------------------------------------------------------------------------------------
# Padding and stacking


def pad(scn: Scenario, n_robots: int, n_obstacles: int) -> Scenario:
    """Pad the last axis of robot and obstacle leaves to the given counts with masked entries:
    ``(*B, n)`` -> ``(*B, n_robots)``, ``(*B, m)`` -> ``(*B, n_obstacles)``.

    Padded robots sit at distinct far-away points (they never interact: masks exclude them).
    """
    check_type("scenario", scn, Scenario)
    n, m = scn.n_robots, scn.n_obstacles
    if n_robots < n or n_obstacles < m:
        raise SwarmJaxError(
            f"cannot pad ({n} robots, {m} obstacles) down to ({n_robots}, {n_obstacles})")

    def grow(x, k, fill):
        widths = [(0, 0)] * (x.ndim - 1) + [(0, k)]
        return jnp.pad(x, widths, constant_values=fill)

    far = 1e6 + 10.0 * jnp.arange(n_robots - n)
    far = jnp.broadcast_to(far, scn.robot_x.shape[:-1] + far.shape)
    return Scenario(
        robot_x=jnp.concatenate([scn.robot_x, far.astype(scn.robot_x.dtype)], axis=-1),
        robot_y=grow(scn.robot_y, n_robots - n, 1e6),
        robot_mask=grow(scn.robot_mask, n_robots - n, False),
        obstacle_x=grow(scn.obstacle_x, n_obstacles - m, 0.0),
        obstacle_y=grow(scn.obstacle_y, n_obstacles - m, 0.0),
        obstacle_vx=grow(scn.obstacle_vx, n_obstacles - m, 0.0),
        obstacle_vy=grow(scn.obstacle_vy, n_obstacles - m, 0.0),
        obstacle_mask=grow(scn.obstacle_mask, n_obstacles - m, False),
        rotation_dir=grow(scn.rotation_dir, n_obstacles - m, 1.0),
        target_x=scn.target_x, target_y=scn.target_y,
        target_vx=scn.target_vx, target_vy=scn.target_vy, is_trap=scn.is_trap,
    )


def stack(scenarios: list[Scenario]) -> Scenario:
    """Concatenate scenarios (single ``(n,)`` or batched ``(V_k, n)``) along a leading batch
    axis, padding to fit: leaves ``(sum V_k, max n)``."""
    if isinstance(scenarios, Scenario) or not isinstance(scenarios, list | tuple) \
            or not scenarios:
        raise SwarmJaxError(f"scenarios must be a non-empty list of swarm_jax.Scenario, got "
                            f"{type(scenarios).__name__}")
    for i, s in enumerate(scenarios):
        check_type(f"scenarios[{i}]", s, Scenario)
    return _stacked(list(scenarios))


@jax.jit
def _stacked(scenarios: list[Scenario]) -> Scenario:
    """:func:`stack` as one program per list of shapes: as separate JAX operations the padding
    and concatenation were a few dozen small programs, each traced and lowered again by every
    process that builds a study (most of a second of a command's start). It only moves and
    fills values, so the numbers are the same."""
    batched = [jax.tree_util.tree_map(lambda x: x[None], s) if s.robot_x.ndim == 1 else s
               for s in scenarios]
    n = max(s.n_robots for s in batched)
    m = max(s.n_obstacles for s in batched)
    padded = [pad(s, n, m) for s in batched]
    return jax.tree_util.tree_map(lambda *xs: jnp.concatenate(xs, axis=0), *padded)


def jitter_starts(scn: Scenario, seed: int, jitter: float) -> Scenario:
    """A batch with every active robot's start moved uniformly within ``+-jitter`` in x and y;
    scenario ``i`` draws from ``fold_in(PRNGKey(seed), i)`` (robustness to the start positions,
    e.g. 64 perturbed copies of a paper case). Leaves ``(S, n)``."""
    s = batch_size(scn)
    keys = jax.vmap(lambda i: jax.random.fold_in(jax.random.PRNGKey(seed), i))(jnp.arange(s))
    shift = jax.vmap(lambda k: jax.random.uniform(k, (2, scn.n_robots), minval=-1.0,
                                                  maxval=1.0))(keys) * jitter
    dtype = scn.robot_x.dtype
    moved = lambda x, d: jnp.where(scn.robot_mask, x + d.astype(dtype), x)  # noqa: E731
    return dataclasses.replace(scn, robot_x=moved(scn.robot_x, shift[:, 0]),
                               robot_y=moved(scn.robot_y, shift[:, 1]))


def batch_size(scn: Scenario) -> int:
    """Number of scenarios in a batched ``Scenario`` (1 for a single one)."""
    return 1 if scn.robot_x.ndim == 1 else scn.robot_x.shape[0]


def take(scn: Scenario, i) -> Scenario:
    """Scenario(s) ``i`` of a batch: leaves ``(V, n)`` -> ``(n,)`` (an int ``i``) or
    ``(len(i), n)`` (an index array)."""
    check_type("scenario", scn, Scenario)
    leaves = jax.tree_util.tree_leaves((scn, i))
    if any(isinstance(x, jax.core.Tracer) for x in leaves):
        return jax.tree_util.tree_map(lambda x: x[i], scn)
    # concrete: indexed on the host (a copy of values; indexing a JAX array compiles a small
    # program per shape, which every process traces and reads back again), then put where the
    # batch was committed, if on one device
    idx = np.asarray(i)

    def one(x):
        where = x.devices() if isinstance(x, jax.Array) and x.committed else set()
        return jax.device_put(np.asarray(x)[idx], where.pop() if len(where) == 1 else None)

    return jax.tree_util.tree_map(one, scn)
