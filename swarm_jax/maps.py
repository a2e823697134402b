"""Large scenes: mazes, forests, corridors and occupancy-grid maps, for swarms of many robots.

Each family is a pure function of a PRNG key and a static :class:`MapSpec`
(``make_map(key, spec)``, as :func:`swarm_jax.scenarios.make_scenario` is for the small
families): the same key gives the same map. The maps are drawn on the host with NumPy
(a maze is a depth-first search, a forest a Poisson-disc sampling: sequential algorithms),
seeded from the key, and returned as one :class:`~swarm_jax.scenarios.Scenario`; a batch is a
loop over keys, padded to a common obstacle count (:func:`make_batch`).

Obstacles are points, as in the paper: walls (of a maze, a corridor, an occupied region of a
map) become rows of points ``point_spacing`` apart, closer than the sensing range ``r_beta`` so
that the repulsion of eq. (14) holds the robots off the wall. The robots start in a square
lattice at ``robot_spacing`` (the desired link distance ``r0`` by default,
:func:`swarm_jax.scenarios.lattice`), at rest.

* ``maze``: a perfect maze of ``maze_cells`` square cells of side ``maze_cell`` (a random
  depth-first search: one path between any two cells); start in the first cell, target in
  the last (opposite corners).
* ``forest``: trees (one point each) by Poisson-disc sampling (Bridson's algorithm) at least
  ``tree_spacing`` apart in a ``size`` rectangle, none within ``clearing`` of the start lattice
  or of the target; start on the left edge, target on the right.
* ``corridor``: a corridor ``corridor_width`` wide along a random polyline of
  ``corridor_turns`` bends (turns up to ``max_turn_deg``), closed at both ends; start at one
  end, target at the other.
* ``occupancy``: an occupancy-grid image as robotics tools write them (PNG or PGM, e.g. ROS
  ``map_server``: :func:`read_occupancy` reads its YAML): ``resolution`` length units per
  pixel, ``origin`` the lower-left corner, a pixel occupied when
  ``1 - lightness > occupied_thresh`` (dark; ``negate`` flips it; lightness in [0, 1], each
  image mode by its own range: 8-bit, 16-bit, bilevel, colour). Obstacle points lie
  along the boundaries between occupied and other cells, ``point_spacing`` apart.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import jax
import jax.numpy as jnp
import numpy as np

from swarm_jax import scenarios as S
from swarm_jax.errors import SwarmJaxError

MapFamily = Literal["maze", "forest", "corridor", "occupancy"]
MAP_FAMILIES: tuple[str, ...] = MapFamily.__args__


@dataclass(frozen=True)
class MapSpec:
    """Static description of a large-scene family (lengths in the paper's unit)."""

    family: MapFamily = "forest"
    n_robots: int = 64
    n_obstacles: int = 0  # padded size; 0: as many as the map has (a batch: its largest)
    rotation: S.Rotation = "cw"  # c_or of every obstacle (eq. 17); random: per map
    robot_spacing: float = 20.0  # lattice pitch of the start (r0 by default)
    point_spacing: float = 6.0  # obstacle points along a wall
    size: tuple[float, float] = (1200.0, 800.0)  # forest: the rectangle
    maze_cells: tuple[int, int] = (6, 6)  # maze: columns, rows
    maze_cell: float = 200.0  # maze: side of a cell
    tree_spacing: float = 40.0  # forest: Poisson-disc minimum distance
    clearing: float = 40.0  # forest: no tree this close to the start lattice or the target
    corridor_width: float = 150.0
    corridor_turns: int = 4
    corridor_length: tuple[float, float] = (300.0, 500.0)  # corridor: length of a leg
    max_turn_deg: float = 60.0
    image: str = ""  # occupancy: PNG / PGM path (or the ROS YAML that names it)
    resolution: float = 5.0  # occupancy: length units per pixel
    origin: tuple[float, float] = (0.0, 0.0)  # occupancy: lower-left corner of the image
    negate: bool = False
    occupied_thresh: float = 0.65
    start: tuple[float, float] | None = None  # occupancy: lattice centre (required)
    target: tuple[float, float] | None = None  # occupancy: target (required)

    def __post_init__(self):
        if self.family not in MAP_FAMILIES:
            raise SwarmJaxError(f"scenario.family must be one of {list(MAP_FAMILIES)}, "
                                f"got {self.family!r}")
        if self.rotation not in S.Rotation.__args__:
            raise SwarmJaxError(f"scenario.rotation must be cw, ccw or random, "
                                f"got {self.rotation!r}")
        if self.n_robots < 2:
            raise SwarmJaxError(f"scenario.n_robots must be >= 2 (N >= 2), got {self.n_robots}")
        if self.n_obstacles < 0:
            raise SwarmJaxError(f"scenario.n_obstacles must be >= 0, got {self.n_obstacles}")
        for key in ("robot_spacing", "point_spacing", "maze_cell", "tree_spacing",
                    "corridor_width", "resolution"):
            v = getattr(self, key)
            if not (math.isfinite(v) and v > 0):
                raise SwarmJaxError(f"scenario.{key} must be a finite number > 0, got {v}")
        for key in ("clearing", "max_turn_deg"):
            v = getattr(self, key)
            if not (isinstance(v, int | float) and math.isfinite(v) and v >= 0):
                raise SwarmJaxError(f"scenario.{key} must be a finite number >= 0, got {v}")
        for key in ("size", "corridor_length", "origin", "start", "target"):
            v = getattr(self, key)
            if v is not None and not all(isinstance(x, int | float) and math.isfinite(x)
                                         for x in v):
                raise SwarmJaxError(f"scenario.{key} must be finite numbers, got {list(v)}")
        for key in ("maze_cells", "n_robots", "n_obstacles", "corridor_turns"):
            v = getattr(self, key)
            if any(isinstance(x, bool) or not isinstance(x, int)
                   for x in (v if isinstance(v, tuple) else (v,))):
                raise SwarmJaxError(f"scenario.{key} must be integers, got {v!r}")
        if min(self.size) <= 0 or min(self.maze_cells) < 1 or self.corridor_turns < 0:
            raise SwarmJaxError("scenario.size must be > 0, scenario.maze_cells >= 1 and "
                                "scenario.corridor_turns >= 0, got "
                                f"{self.size}, {self.maze_cells}, {self.corridor_turns}")
        lo, hi = self.corridor_length
        if not 0 < lo <= hi:
            raise SwarmJaxError(f"scenario.corridor_length must be 0 < low <= high, got "
                                f"{self.corridor_length}")
        if not 0 <= self.occupied_thresh < 1:
            raise SwarmJaxError(f"scenario.occupied_thresh must be in [0, 1), got "
                                f"{self.occupied_thresh}")
        if self.family == "occupancy" and (not self.image or self.start is None
                                           or self.target is None):
            raise SwarmJaxError("scenario family 'occupancy' needs scenario.image, scenario.start "
                                "and scenario.target")


def _rng(key: jax.Array) -> np.random.Generator:
    """A NumPy generator seeded by the PRNG key's bits: the map is a function of the key."""
    return np.random.default_rng(np.asarray(jax.random.key_data(key)).ravel().tolist())


def wall_points(segments: np.ndarray, spacing: float) -> np.ndarray:
    """Points along wall segments ``(s, 2, 2)``, both ends included and at most ``spacing``
    apart; a point shared by two segments (a corner) appears once. ``(p, 2)``."""
    pts = []
    for a, b in np.asarray(segments, float):
        count = max(int(math.ceil(np.hypot(*(b - a)) / spacing)), 1)
        f = np.linspace(0.0, 1.0, count + 1)[:, None]
        pts.append(a + f * (b - a))
    if not pts:
        return np.zeros((0, 2))
    pts = np.concatenate(pts)
    _, first = np.unique(np.round(pts, 6), axis=0, return_index=True)
    return pts[np.sort(first)]


def maze_walls(rng: np.random.Generator, cols: int, rows: int, cell: float) -> np.ndarray:
    """The walls of a perfect maze (random depth-first search from cell (0, 0)) as segments
    ``(s, 2, 2)``; the outer boundary closed."""
    east = np.ones((cols, rows), bool)  # wall on the east side of cell (c, r)
    north = np.ones((cols, rows), bool)
    seen = np.zeros((cols, rows), bool)
    stack = [(0, 0)]
    seen[0, 0] = True
    while stack:
        c, r = stack[-1]
        nxt = [(c + dc, r + dr) for dc, dr in ((1, 0), (-1, 0), (0, 1), (0, -1))
               if 0 <= c + dc < cols and 0 <= r + dr < rows and not seen[c + dc, r + dr]]
        if not nxt:
            stack.pop()
            continue
        c2, r2 = nxt[rng.integers(len(nxt))]
        if c2 != c:
            east[min(c, c2), r] = False
        else:
            north[c, min(r, r2)] = False
        seen[c2, r2] = True
        stack.append((c2, r2))
    segs = [((0, 0), (cols, 0)), ((0, 0), (0, rows))]  # south and west boundary
    for c in range(cols):
        for r in range(rows):
            if east[c, r]:
                segs.append(((c + 1, r), (c + 1, r + 1)))
            if north[c, r]:
                segs.append(((c, r + 1), (c + 1, r + 1)))
    return np.asarray(segs, float) * cell


def poisson_disc(rng: np.random.Generator, size, r: float, k: int = 30) -> np.ndarray:
    """Bridson's Poisson-disc sampling of a ``size`` rectangle: points at least ``r`` apart,
    none of the gaps wider than about ``2 r``. ``(p, 2)``.

    The ``k`` candidates around an active point are tested together against the points of
    the 5 x 5 grid cells around each (cells of side ``r / sqrt 2`` hold one point at most)."""
    w, h = size
    cell = r / math.sqrt(2)
    gw, gh = int(math.ceil(w / cell)), int(math.ceil(h / cell))
    grid = -np.ones((gw + 4, gh + 4), np.int64)  # two empty cells of margin on every side
    pts = np.zeros((max(int(4 * w * h / (r * r)), 16), 2))
    pts[0] = rng.uniform((0, 0), (w, h))
    grid[int(pts[0, 0] / cell) + 2, int(pts[0, 1] / cell) + 2] = 0
    count, active = 1, [0]
    offsets = np.stack(np.meshgrid(np.arange(-2, 3), np.arange(-2, 3)), -1).reshape(-1, 2)
    while active:
        j = rng.integers(len(active))
        rad = rng.uniform(r, 2 * r, k)
        ang = rng.uniform(0, 2 * math.pi, k)
        cand = pts[active[j]] + np.stack([rad * np.cos(ang), rad * np.sin(ang)], -1)
        inside = (cand[:, 0] >= 0) & (cand[:, 0] < w) & (cand[:, 1] >= 0) & (cand[:, 1] < h)
        cand = cand[inside]
        g = (cand / cell).astype(np.int64) + 2
        near = grid[g[:, None, 0] + offsets[:, 0], g[:, None, 1] + offsets[:, 1]]  # (c, 25)
        d2 = np.sum((pts[np.maximum(near, 0)] - cand[:, None]) ** 2, -1)
        free = np.all((near < 0) | (d2 >= r * r), axis=1)
        if not free.any():
            active[j] = active[-1]
            active.pop()
            continue
        q = cand[np.argmax(free)]
        gq = (q / cell).astype(np.int64) + 2
        if count == len(pts):
            pts = np.concatenate([pts, np.zeros_like(pts)])
        pts[count] = q
        grid[gq[0], gq[1]] = count
        active.append(count)
        count += 1
    return pts[:count]


def corridor_walls(rng: np.random.Generator, width: float, turns: int, length, max_turn: float):
    """A corridor along a random polyline (``turns`` bends of at most ``max_turn`` degrees,
    legs of ``length`` (low, high)): ``(segments (s, 2, 2), centre line (turns + 2, 2))``. The
    walls are the centre line offset by ``width / 2`` each side (mitred corners), closed at
    both ends."""
    heading, p = 0.0, np.zeros(2)
    line = [p]
    for leg in range(turns + 1):
        if leg:
            heading += math.radians(rng.uniform(-max_turn, max_turn))
        p = p + rng.uniform(*length) * np.array([math.cos(heading), math.sin(heading)])
        line.append(p)
    line = np.asarray(line)
    d = np.diff(line, axis=0)
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    normals = np.stack([-d[:, 1], d[:, 0]], -1)  # left of each leg
    # at a vertex the offset line is the mitre: the mean normal scaled by 1 / cos(turn / 2)
    vn = np.concatenate([normals[:1], normals[:-1] + normals[1:], normals[-1:]])
    vn /= np.linalg.norm(vn, axis=1, keepdims=True)
    scale = 1.0 / np.maximum(np.sum(vn * np.concatenate([normals[:1], normals]), 1), 0.2)
    left = line + vn * (0.5 * width * scale)[:, None]
    right = line - vn * (0.5 * width * scale)[:, None]
    segs = [np.stack([a, b]) for wall in (left, right) for a, b in zip(wall[:-1], wall[1:],
                                                                        strict=True)]
    segs += [np.stack([left[0], right[0]]), np.stack([left[-1], right[-1]])]
    return np.asarray(segs), line


#: Image modes read as 8-bit colour channels (``P`` through its palette), and as 16-bit grey.
_MODES_8BIT = ("L", "LA", "P", "PA", "RGB", "RGBA")
_MODES_16BIT = ("I;16", "I;16L", "I;16B", "I;16N")


def _lightness(im, path: Path) -> np.ndarray:
    """The image ``im`` as lightness in ``[0, 1]`` (0 black, 1 white), ``(rows, cols)``: each
    mode normalised by its own range, colour channels averaged with alpha left out (as
    ``map_server`` averages them); a mode without a known range is refused naming the file."""
    mode = im.mode
    if mode == "1":
        return np.asarray(im, float)
    if mode in ("P", "PA"):
        im = im.convert("RGBA" if mode == "PA" or "transparency" in im.info else "RGB")
        mode = im.mode
    if mode in _MODES_8BIT:
        a = np.asarray(im, float)
        if a.ndim == 3:
            a = a[..., :3 if mode.startswith("RGB") else 1].mean(-1)
        return a / 255.0
    if mode in _MODES_16BIT or (mode == "I" and im.format == "PPM"):
        # 16-bit grey (PNG, TIFF; PGM: scaled by Pillow from its maxval to 0..65535)
        return np.asarray(im, float) / 65535.0
    raise SwarmJaxError(f"{path}: image mode {mode!r} ({im.format}) has no known range of "
                        "grey values: save the map as an 8- or 16-bit grey (or colour) PNG or PGM")


def _yaml_value(meta: dict, key: str, path: Path, kind: str):
    """``meta[key]`` checked strictly (``kind``: ``positive``, ``fraction``, ``origin``,
    ``flag``), or a ValueError naming the key and the file."""
    v = meta[key]
    real = lambda x: isinstance(x, int | float) and not isinstance(x, bool)  # noqa: E731
    if kind == "flag":  # 0/1 or true/false, never a string ("0" would read as true)
        if isinstance(v, bool) or (isinstance(v, int) and v in (0, 1)):
            return bool(v)
        raise SwarmJaxError(f"{path}: {key} must be 0, 1, true or false, got {v!r}")
    if kind == "origin":
        if not (isinstance(v, list) and len(v) in (2, 3) and all(real(x) and math.isfinite(x)
                                                                  for x in v)):
            raise SwarmJaxError(f"{path}: {key} must be [x, y] or [x, y, yaw] of finite numbers, "
                                f"got {v!r}")
        return tuple(float(x) for x in v[:2])
    if not (real(v) and math.isfinite(v)):
        raise SwarmJaxError(f"{path}: {key} must be a finite number, got {v!r}")
    if kind == "positive" and not v > 0:
        raise SwarmJaxError(f"{path}: {key} must be > 0, got {v!r}")
    if kind == "fraction" and not 0 <= v < 1:
        raise SwarmJaxError(f"{path}: {key} must be in [0, 1), got {v!r}")
    return float(v)


def read_occupancy(path: str | Path) -> dict:
    """An occupancy grid from an image (PNG, PGM, ...), or from the ROS ``map_server`` YAML
    that names one (its ``resolution``, ``origin``, ``negate``, ``occupied_thresh``).

    Returns ``{"lightness": (rows, cols) float in [0, 1], row 0 the top of the image,
    "resolution", "origin", "negate", "occupied_thresh"}`` (the YAML's values where it gives
    them). A pixel is occupied when ``1 - lightness > occupied_thresh`` (``negate``:
    ``lightness``), as ``map_server`` reads it; unknown (grey) cells count as not occupied.
    Every image mode is normalised by its own range (8-bit 255, 16-bit 65535, bilevel 1;
    colour: the mean of the colour channels); a mode without one (32-bit integer or float),
    a file that is not a readable image, larger than Pillow's decompression-bomb limit, or a
    YAML value of the wrong kind is refused, naming the file (and the key)."""
    import warnings

    from PIL import Image

    path = Path(path)
    meta: dict = {}
    if path.suffix.lower() in (".yaml", ".yml"):
        import yaml

        try:
            meta = yaml.safe_load(path.read_text())
        except FileNotFoundError:
            raise SwarmJaxError(f"scenario.image: no such file {path}") from None
        except (OSError, UnicodeDecodeError, yaml.YAMLError) as e:
            first = (str(e).strip().splitlines() or [type(e).__name__])[0]
            raise SwarmJaxError(f"{path}: not a readable YAML file ({first})") from None
        if not isinstance(meta, dict) or not isinstance(meta.get("image"), str) \
                or not meta["image"]:
            raise SwarmJaxError(f"{path}: an occupancy YAML must be a mapping with an 'image' "
                                f"entry (a file name), got {meta!r:.80}")
        kinds = {"resolution": "positive", "origin": "origin", "negate": "flag",
                 "occupied_thresh": "fraction"}
        meta = {"image": meta["image"], **{k: _yaml_value(meta, k, path, kind)
                                           for k, kind in kinds.items() if k in meta}}
        image = Path(meta.pop("image"))
        path = image if image.is_absolute() else path.parent / image
    if not path.exists():
        raise SwarmJaxError(f"scenario.image: no such file {path}")
    try:
        with warnings.catch_warnings():
            # above Pillow's pixel limit it warns, above twice the limit it refuses: both here
            warnings.simplefilter("error", Image.DecompressionBombWarning)
            with Image.open(path) as im:
                w, h = im.size  # from the header: nothing decoded yet
                if w * h > MAX_IMAGE_PIXELS:
                    raise SwarmJaxError(
                        f"{path}: an image of {w} x {h} pixels, above the {MAX_IMAGE_PIXELS} "
                        f"pixels a map may have (it would take about {_gib(w * h * 17)} to "
                        "read): downsample it and raise resolution")
                im.load()
                lightness = _lightness(im, path)
    except (Image.DecompressionBombWarning, Image.DecompressionBombError) as e:
        raise SwarmJaxError(f"{path}: too large an image ({e})") from None
    except (OSError, SyntaxError) as e:  # not an image, truncated, unreadable
        raise SwarmJaxError(f"{path}: not a readable image ({type(e).__name__}: {e})") from None
    return {"lightness": lightness, **meta}


def occupancy_walls(occupied: np.ndarray, resolution: float, origin) -> np.ndarray:
    """The boundaries between occupied and other cells of a grid (row 0 the top), as segments
    ``(s, 2, 2)`` in length units: maximal straight runs of pixel edges."""
    rows = np.shape(occupied)[0]
    occ = np.pad(np.asarray(occupied, bool), 1)  # padded: pixel (r, c) is occ[r + 1, c + 1]
    segs = []
    # pixel (r, c) spans x in [c, c + 1], y in [rows - 1 - r, rows - r] (pixel units)
    change = occ[1:, :] != occ[:-1, :]  # change[r]: between pixel rows r - 1 and r
    for r in range(change.shape[0]):
        for a, b in _runs(change[r]):  # padded columns [a, b): pixels a - 1 .. b - 2
            segs.append(((a - 1, rows - r), (b - 1, rows - r)))
    change = occ[:, 1:] != occ[:, :-1]  # change[:, c]: between pixel columns c - 1 and c
    for c in range(change.shape[1]):
        for a, b in _runs(change[:, c]):  # padded rows [a, b): pixels a - 1 .. b - 2
            segs.append(((c, rows + 1 - b), (c, rows + 1 - a)))
    if not segs:
        return np.zeros((0, 2, 2))
    return np.asarray(segs, float) * resolution + np.asarray(origin, float)[:2]


def _runs(mask: np.ndarray):
    """``[(start, end)]`` of the runs of True in a 1-D mask (end exclusive)."""
    d = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1), strict=True))


def _scenario(robots, obstacles, target, c_or: float, n_obstacles: int) -> S.Scenario:
    m = len(obstacles)
    if n_obstacles and m > n_obstacles:
        raise SwarmJaxError(f"scenario.n_obstacles ({n_obstacles}) is smaller than the map's "
                            f"{m} obstacle points: raise it (or 0: as many as needed)")
    scn = S.from_points(robots, obstacles if m else [(0.0, 0.0)], target, rotation=c_or,
                        is_trap=True)
    if not m:
        scn = dataclasses.replace(scn, obstacle_mask=jnp.zeros(1, bool))
    return S.pad(scn, len(robots), max(n_obstacles, scn.n_obstacles))


def make_map(key: jax.Array, spec: MapSpec) -> S.Scenario:
    """One scene of ``spec.family``: a pure function of ``key`` (one swarm, leaves ``(n,)``,
    ``(m,)``)."""
    rng = _rng(key)
    n, pitch = spec.n_robots, spec.robot_spacing
    side = math.ceil(math.sqrt(n)) * pitch  # extent of the start lattice
    if spec.family == "maze":
        cols, rows = spec.maze_cells
        walls = maze_walls(rng, cols, rows, spec.maze_cell)
        obstacles = wall_points(walls, spec.point_spacing)
        start = np.array([0.5, 0.5]) * spec.maze_cell
        target = (np.array([cols, rows]) - 0.5) * spec.maze_cell
    elif spec.family == "forest":
        w, h = spec.size
        start = np.array([spec.clearing + side / 2, h / 2])
        target = np.array([w - spec.clearing, h / 2])
        trees = poisson_disc(rng, spec.size, spec.tree_spacing)
        # keep the start lattice (a square around `start`) and the target clear
        gap = np.maximum(np.abs(trees - start) - side / 2, 0.0)
        away = (np.hypot(*gap.T) > spec.clearing) & (
            np.hypot(*(trees - target).T) > spec.clearing)
        obstacles = trees[away]
    elif spec.family == "corridor":
        walls, line = corridor_walls(rng, spec.corridor_width, spec.corridor_turns,
                                     spec.corridor_length, spec.max_turn_deg)
        obstacles = wall_points(walls, spec.point_spacing)
        d0 = (line[1] - line[0]) / np.linalg.norm(line[1] - line[0])
        start = line[0] + d0 * (side / 2 + spec.point_spacing)
        d1 = (line[-1] - line[-2]) / np.linalg.norm(line[-1] - line[-2])
        target = line[-1] - d1 * spec.corridor_width / 2
    else:
        grid = read_occupancy(spec.image)
        res = grid.get("resolution", spec.resolution)
        origin = grid.get("origin", spec.origin)
        negate = grid.get("negate", spec.negate)
        thresh = grid.get("occupied_thresh", spec.occupied_thresh)
        p_occ = grid["lightness"] if negate else 1.0 - grid["lightness"]
        check_occupancy(spec, p_occ > thresh, res, origin, spec.image)
        walls = occupancy_walls(p_occ > thresh, res, origin)
        obstacles = wall_points(walls, spec.point_spacing)
        start, target = np.asarray(spec.start, float), np.asarray(spec.target, float)
    if spec.family in ("maze", "corridor"):
        room = spec.maze_cell if spec.family == "maze" else spec.corridor_width
        if side + 2 * spec.point_spacing > room:
            key = "maze_cell" if spec.family == "maze" else "corridor_width"
            raise SwarmJaxError(f"scenario.{key} ({room:g}) cannot hold the start lattice of {n} "
                                f"robots at robot_spacing {pitch:g} (side {side:g}): widen it "
                                "or start fewer robots")
    robots = np.asarray(S.lattice(n, pitch)) + start
    if spec.rotation == "random":
        c_or = 1.0 if rng.integers(2) else -1.0
    else:
        c_or = 1.0 if spec.rotation == "cw" else -1.0
    return _scenario(robots, np.asarray(obstacles).reshape(-1, 2), target, c_or,
                     spec.n_obstacles)


#: The most memory the building of one map may ask for (its obstacle points, the forest's
#: Poisson-disc grid, an occupancy image's pixels), as :func:`build_bytes` estimates it: a map
#: beyond it is refused before anything is allocated.
MAP_MEMORY_LIMIT = 4 * 2 ** 30

#: The most pixels an occupancy image may have, read from its header before it is decoded
#: (a 8192 x 8192 map; each pixel is read as a float64 lightness and an occupancy mask).
MAX_IMAGE_PIXELS = 8192 * 8192


def _gib(b: float) -> str:
    return f"{b / 2 ** 30:.3g} GiB"


def build_bytes(spec: MapSpec) -> tuple[int, str]:
    """An estimate of the memory that building one map of ``spec`` takes, and what decides it
    (the keys to change). Forest: the Poisson-disc sampler's grid (cells of side
    ``tree_spacing / sqrt 2``, 8 bytes each) and point buffer (``4 w h / tree_spacing^2``
    points of 16 bytes); maze, corridor: the wall points (length over ``point_spacing``, 16
    bytes each, twice while corners are merged); occupancy: not here (its image header,
    :func:`read_occupancy`)."""
    ps = spec.point_spacing
    if spec.family == "forest":
        w, h = spec.size
        r = spec.tree_spacing
        cell = r / math.sqrt(2)
        grid = (math.ceil(w / cell) + 4) * (math.ceil(h / cell) + 4) * 8
        pts = max(4 * w * h / (r * r), 16) * 16
        return int(grid + pts), f"scenario.tree_spacing={r:g} in scenario.size={list(spec.size)}"
    if spec.family == "maze":
        cols, rows = spec.maze_cells
        length = (2 * cols * rows + cols + rows) * spec.maze_cell
        why = (f"scenario.maze_cells={list(spec.maze_cells)} of scenario.maze_cell="
               f"{spec.maze_cell:g} at scenario.point_spacing={ps:g}")
        return int(32 * (length / ps + 2 * cols * rows + cols + rows)), why
    if spec.family == "corridor":
        legs = spec.corridor_turns + 1
        # a mitred wall is at most 5 times its leg (scale capped at 1 / 0.2)
        length = 2 * legs * 5 * spec.corridor_length[1] + 2 * 5 * spec.corridor_width
        why = (f"scenario.corridor_turns={spec.corridor_turns} legs up to "
               f"{spec.corridor_length[1]:g} at scenario.point_spacing={ps:g}")
        return int(32 * (length / ps + 2 * legs + 2)), why
    return 0, ""


def check_size(spec: MapSpec) -> None:
    """Refuse a map whose building would ask for more than :data:`MAP_MEMORY_LIMIT`, naming
    the estimate and the keys, before anything is allocated."""
    need, why = build_bytes(spec)
    if need > MAP_MEMORY_LIMIT:
        raise SwarmJaxError(f"scenario family {spec.family!r}: {why} asks for about {_gib(need)} "
                            f"to build one map, above the limit of {_gib(MAP_MEMORY_LIMIT)} "
                            "(fewer, larger cells or points)")
    if spec.family == "forest":
        w, h = spec.size
        side = math.ceil(math.sqrt(spec.n_robots)) * spec.robot_spacing
        if side > h or 2 * spec.clearing + side > w:
            raise SwarmJaxError(
                f"scenario.n_robots ({spec.n_robots}) at scenario.robot_spacing "
                f"{spec.robot_spacing:g} start in a lattice of side {side:g}, which does not "
                f"fit the forest (scenario.size={list(spec.size)}, scenario.clearing="
                f"{spec.clearing:g}): the robots would start outside the map")


def check_occupancy(spec: MapSpec, occupied: np.ndarray, res: float, origin, path) -> None:
    """Refuse an occupancy scene whose start lattice or target lie outside the map, or whose
    target or a start lies in an occupied cell (``occupied``: row 0 the top)."""
    rows, cols = np.shape(occupied)
    x0, y0 = float(origin[0]), float(origin[1])
    x1, y1 = x0 + cols * res, y0 + rows * res

    def cell(x, y):
        c = np.floor((np.asarray(x) - x0) / res).astype(np.int64)
        r = rows - 1 - np.floor((np.asarray(y) - y0) / res).astype(np.int64)
        return np.clip(r, 0, rows - 1), np.clip(c, 0, cols - 1)

    tx, ty = spec.target
    if not (x0 <= tx < x1 and y0 <= ty < y1):
        raise SwarmJaxError(f"scenario.target {list(spec.target)} lies outside the map {path} "
                            f"(x in [{x0:g}, {x1:g}), y in [{y0:g}, {y1:g}))")
    if occupied[cell(tx, ty)]:
        raise SwarmJaxError(f"scenario.target {list(spec.target)} lies inside an obstacle of the "
                            f"map {path}")
    robots = np.asarray(S.lattice(spec.n_robots, spec.robot_spacing)) + np.asarray(spec.start)
    out = ((robots[:, 0] < x0) | (robots[:, 0] >= x1) | (robots[:, 1] < y0)
           | (robots[:, 1] >= y1))
    if out.any():
        raise SwarmJaxError(f"scenario.start {list(spec.start)}: {int(out.sum())} of the "
                            f"{spec.n_robots} robots of the start lattice lie outside the map "
                            f"{path} (x in [{x0:g}, {x1:g}), y in [{y0:g}, {y1:g}))")
    inside = occupied[cell(robots[:, 0], robots[:, 1])]
    if inside.any():
        raise SwarmJaxError(f"scenario.start {list(spec.start)}: {int(inside.sum())} of the "
                            f"{spec.n_robots} robots of the start lattice lie inside obstacles of "
                            f"the map {path}")


def make_batch(spec: MapSpec, seed: int, count: int) -> S.Scenario:
    """``count`` scenes of one family; scene ``i`` uses ``fold_in(PRNGKey(seed), i)``, padded
    to a common obstacle count (leaves ``(count, ...)``). A map too large to build, or one
    whose swarm would start outside it, is refused first (:func:`check_size`)."""
    if count < 1:
        raise SwarmJaxError(f"scenario.count must be >= 1, got {count}")
    check_size(spec)
    base = jax.random.PRNGKey(seed)
    return S.stack([make_map(jax.random.fold_in(base, i), spec) for i in range(count)])
