"""Large scenes (swarm_jax.maps): pure functions of a key, walls as points closer than the
sensing range, occupancy grids as map_server reads them, the lattice start, the Hydra configs
and the large-scene figure. No compile: every test here runs on the host."""

import math
import re

import jax
import numpy as np
import pytest
from PIL import Image

from swarm_jax import config as C
from swarm_jax import maps as MP
from swarm_jax import scenarios as S
from swarm_jax.rollout import Trajectory


def _points(scn):
    mask = np.asarray(scn.obstacle_mask).astype(bool)
    return np.c_[np.asarray(scn.obstacle_x)[mask], np.asarray(scn.obstacle_y)[mask]]


def _robots(scn):
    mask = np.asarray(scn.robot_mask).astype(bool)
    return np.c_[np.asarray(scn.robot_x)[mask], np.asarray(scn.robot_y)[mask]]


def _gap(points, spacing):
    """The largest distance from a point to its nearest other point."""
    from scipy.spatial import cKDTree

    d, _ = cKDTree(points).query(points, k=2)
    return d[:, 1].max()


@pytest.mark.parametrize("family", ["maze", "forest", "corridor"])
def test_a_map_is_a_function_of_its_key(family):
    spec = MP.MapSpec(family=family, n_robots=16)
    a = MP.make_map(jax.random.PRNGKey(3), spec)
    b = MP.make_map(jax.random.PRNGKey(3), spec)
    c = MP.make_map(jax.random.PRNGKey(4), spec)
    for x, y in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b), strict=True):
        assert np.array_equal(np.asarray(x), np.asarray(y))
    pa, pc = _points(a), _points(c)
    assert pa.shape != pc.shape or not np.allclose(pa, pc)


def test_lattice_start_at_r0_spacing():
    xy = np.asarray(S.lattice(10, 20.0))
    assert xy.shape == (10, 2)
    d = np.hypot(*(xy[:, None] - xy[None]).transpose(2, 0, 1))
    assert np.isclose(d[d > 0].min(), 20.0)
    assert np.allclose(np.unique(np.round(xy[:, 0], 6)).size, 4)  # ceil(sqrt(10)) per row
    assert np.allclose((xy.max(0) + xy.min(0)) / 2, 0.0)
    with pytest.raises(ValueError, match="spacing > 0"):
        S.lattice(4, 0.0)


def test_maze_walls_are_a_perfect_maze_drawn_densely():
    """A perfect maze of c x r cells removes c r - 1 walls from the full grid (a spanning
    tree); its points are at most point_spacing apart along every wall."""
    cols, rows, cell = 5, 4, 100.0
    walls = MP.maze_walls(np.random.default_rng(0), cols, rows, cell)
    inner_and_outer = cols * rows * 2 + 2  # east + north of every cell, south and west sides
    assert len(walls) == inner_and_outer - (cols * rows - 1)
    scn = MP.make_map(jax.random.PRNGKey(0), MP.MapSpec(family="maze", n_robots=9,
                                                        maze_cells=(cols, rows),
                                                        maze_cell=cell, point_spacing=5.0))
    pts = _points(scn)
    assert _gap(pts, 5.0) <= 5.0 + 1e-3
    lo, hi = pts.min(0), pts.max(0)
    assert np.allclose(lo, 0.0, atol=1e-3) and np.allclose(hi, [cols * cell, rows * cell])
    robots = _robots(scn)
    assert ((robots > 0) & (robots < cell)).all()  # the start lattice lies in the first cell
    assert np.allclose([float(scn.target_x), float(scn.target_y)],
                       [(cols - 0.5) * cell, (rows - 0.5) * cell])


def test_forest_is_poisson_disc_and_clear_of_the_swarm():
    r = 30.0
    pts = MP.poisson_disc(np.random.default_rng(1), (400.0, 300.0), r)
    d = np.hypot(*(pts[:, None] - pts[None]).transpose(2, 0, 1))
    assert d[d > 0].min() >= r - 1e-9
    # maximal: no point of the rectangle lies 2 r or more from every tree
    g = np.stack(np.meshgrid(np.linspace(0, 400, 41), np.linspace(0, 300, 31)), -1)
    far = np.hypot(*(g.reshape(-1, 1, 2) - pts[None]).transpose(2, 0, 1)).min(1)
    assert far.max() < 2 * r
    spec = MP.MapSpec(family="forest", n_robots=25, clearing=40.0)
    scn = MP.make_map(jax.random.PRNGKey(2), spec)
    trees, robots = _points(scn), _robots(scn)
    near = np.hypot(*(robots[:, None] - trees[None]).transpose(2, 0, 1)).min()
    assert near > spec.clearing


def test_corridor_walls_lie_half_a_width_from_the_centre_line():
    width = 150.0
    segs, line = MP.corridor_walls(np.random.default_rng(0), width, 3, (300.0, 400.0), 50.0)
    assert len(segs) == 2 * 4 + 2  # two walls of four legs, two end caps
    mid = segs[:-2].mean(1)  # middle of every side wall segment

    def dist_to_line(p):
        best = np.inf
        for a, b in zip(line[:-1], line[1:], strict=True):
            t = np.clip(np.dot(p - a, b - a) / np.dot(b - a, b - a), 0, 1)
            best = min(best, np.hypot(*(p - a - t * (b - a))))
        return best

    assert all(abs(dist_to_line(p) - width / 2) < 1e-6 * width for p in mid)
    scn = MP.make_map(jax.random.PRNGKey(1), MP.MapSpec(family="corridor", n_robots=16,
                                                        corridor_width=width))
    robots = _robots(scn)
    assert min(dist_to_line(p) for p in robots) >= 0.0
    assert max(dist_to_line(p) for p in robots) < width / 2


def _write_map(tmp_path, fmt="pgm"):
    """A 20 x 30 image: free (254) with a dark 4 x 6 block at rows 5-8, columns 10-15, and a
    grey (unknown, 205) block that must not count as occupied."""
    img = np.full((20, 30), 254, np.uint8)
    img[5:9, 10:16] = 0
    img[12:15, 2:5] = 205
    path = tmp_path / f"floor.{fmt}"
    Image.fromarray(img).save(path)
    (tmp_path / "floor.yaml").write_text(
        f"image: floor.{fmt}\nresolution: 2.0\norigin: [10.0, -5.0, 0.0]\nnegate: 0\n"
        "occupied_thresh: 0.65\nfree_thresh: 0.196\n")
    return path


@pytest.mark.parametrize("fmt", ["pgm", "png"])
def test_occupancy_points_follow_the_occupied_cells_boundary(tmp_path, fmt):
    """Through the map_server YAML: resolution 2 per pixel, origin (10, -5), row 0 on top. The
    dark block (columns 10-15, rows 5-8 of 20) is x in [30, 42], y in [17, 25]."""
    _write_map(tmp_path, fmt)
    spec = MP.MapSpec(family="occupancy", n_robots=4, image=str(tmp_path / "floor.yaml"),
                      point_spacing=1.0, start=(25.0, 5.0), target=(60.0, 20.0))
    scn = MP.make_map(jax.random.PRNGKey(0), spec)
    pts = _points(scn)
    x0, x1, y0, y1 = 30.0, 42.0, 17.0, 25.0
    on_edge = (np.isclose(pts[:, 0], x0) | np.isclose(pts[:, 0], x1)
               | np.isclose(pts[:, 1], y0) | np.isclose(pts[:, 1], y1))
    inside = ((pts[:, 0] >= x0 - 1e-6) & (pts[:, 0] <= x1 + 1e-6)
              & (pts[:, 1] >= y0 - 1e-6) & (pts[:, 1] <= y1 + 1e-6))
    assert on_edge.all() and inside.all()  # the grey block adds nothing
    assert len(pts) == 2 * (12 + 8)  # the perimeter (40) at spacing 1, corners once
    # negate flips the reading: now the free pixels are dark, i.e. occupied
    neg = MP.make_map(jax.random.PRNGKey(0), MP.MapSpec(
        family="occupancy", n_robots=4, image=str(tmp_path / f"floor.{fmt}"), negate=True,
        point_spacing=1.0, robot_spacing=5.0, start=(65.0, 65.0), target=(55.0, 60.0)))
    assert len(_points(neg)) > len(pts)  # (the swarm and its target in the now free block)


def _floor_image(mode: str) -> Image.Image:
    """The floor of :func:`_write_map` (free 254, the dark block 20, the grey block 205) in
    the image mode ``mode``, each mode at its own range."""
    img = np.full((20, 30), 254, np.uint8)
    img[5:9, 10:16] = 20
    img[12:15, 2:5] = 205
    if mode == "I;16":
        return Image.fromarray(img.astype(np.uint16) * 257)  # 254 * 257: the same lightness
    if mode == "1":
        return Image.fromarray(img > 127)
    if mode == "RGB":  # a coloured dark block: the mean of its channels is still dark
        rgb = np.repeat(img[..., None], 3, -1)
        rgb[5:9, 10:16] = (60, 0, 0)
        return Image.fromarray(rgb)
    if mode == "RGBA":  # alpha (half transparent) is not a colour channel
        return Image.fromarray(np.dstack([np.repeat(img[..., None], 3, -1),
                                          np.full((20, 30), 128, np.uint8)]))
    if mode == "LA":
        return Image.fromarray(np.dstack([img, np.full((20, 30), 255, np.uint8)]), "LA")
    if mode == "P":
        return Image.fromarray(img).convert("P")
    return Image.fromarray(img)


@pytest.mark.parametrize("mode, fmt", [("L", "png"), ("1", "png"), ("I;16", "png"),
                                       ("I;16", "pgm"), ("I;16", "tiff"), ("P", "png"),
                                       ("RGB", "png"), ("RGBA", "png"), ("LA", "png")])
def test_every_image_mode_reads_the_same_map(tmp_path, mode, fmt):
    """The floor in 8-bit grey, bilevel, 16-bit grey (PNG, TIFF; PGM opens 16-bit as mode I),
    palette, colour and with alpha: the same 40 obstacle points (a 16-bit PNG once read as an
    empty map: its values were clipped to 255, so its dark block, 20 * 257, read white)."""
    path = tmp_path / f"floor.{fmt}"
    _floor_image(mode).save(path)
    grid = MP.read_occupancy(path)
    assert grid["lightness"].shape == (20, 30)
    assert 0.0 <= grid["lightness"].min() and grid["lightness"].max() <= 1.0
    spec = MP.MapSpec(family="occupancy", n_robots=4, image=str(path), point_spacing=1.0,
                      resolution=2.0, origin=(10.0, -5.0), start=(25.0, 5.0),
                      target=(60.0, 20.0))
    assert len(_points(MP.make_map(jax.random.PRNGKey(0), spec))) == 2 * (12 + 8)


YAML_CASES = [
    ("negate: '0'", "negate must be 0, 1, true or false, got '0'"),
    ("negate: 2", "negate must be 0, 1, true or false, got 2"),
    ("negate: yes please", "negate must be 0, 1, true or false"),
    ("resolution: abc", "resolution must be a finite number, got 'abc'"),
    ("resolution: -5", "resolution must be > 0, got -5"),
    ("resolution: 0", "resolution must be > 0, got 0"),
    ("resolution: .nan", "resolution must be a finite number, got nan"),
    ("occupied_thresh: 1.5", "occupied_thresh must be in [0, 1), got 1.5"),
    ("origin: [1, abc]", "origin must be [x, y] or [x, y, yaw] of finite numbers"),
    ("origin: 5", "origin must be [x, y] or [x, y, yaw]"),
]


@pytest.mark.parametrize("line, message", YAML_CASES, ids=[c[0] for c in YAML_CASES])
def test_a_map_yaml_value_of_the_wrong_kind_is_refused_naming_key_and_file(tmp_path, line,
                                                                           message):
    _write_map(tmp_path)
    good = (tmp_path / "floor.yaml").read_text()
    key = line.split(":")[0]
    text = "".join(x for x in good.splitlines(True) if not x.startswith(key + ":"))
    (tmp_path / "floor.yaml").write_text(text + line + "\n")
    with pytest.raises(ValueError, match=re.escape(f"{tmp_path / 'floor.yaml'}: {message}")):
        MP.read_occupancy(tmp_path / "floor.yaml")


def test_negate_reads_yaml_booleans(tmp_path):
    """negate: 1 and true flip the map, 0 and false do not."""
    _write_map(tmp_path)
    good = (tmp_path / "floor.yaml").read_text()
    for value, flipped in (("0", False), ("false", False), ("1", True), ("true", True)):
        (tmp_path / "floor.yaml").write_text(good.replace("negate: 0", f"negate: {value}"))
        assert MP.read_occupancy(tmp_path / "floor.yaml")["negate"] is flipped


def test_unreadable_maps_are_refused_naming_the_file(tmp_path):
    _write_map(tmp_path, "png")
    cases = {"empty.yaml": (b"", "an occupancy YAML must be a mapping with an 'image' entry"),
             "list.yaml": (b"- 1\n- 2\n", "an occupancy YAML must be a mapping"),
             "bad.yaml": (b"image: [unclosed\n", "not a readable YAML file"),
             "noimage.yaml": (b"resolution: 1\n", "an occupancy YAML must be a mapping with"),
             "garbage.png": (b"not a png at all", "not a readable image"),
             "truncated.png": ((tmp_path / "floor.png").read_bytes()[:80],
                               "not a readable image")}
    for name, (data, message) in cases.items():
        (tmp_path / name).write_bytes(data)
        with pytest.raises(ValueError, match=re.escape(f"{tmp_path / name}: {message}")):
            MP.read_occupancy(tmp_path / name)
    (tmp_path / "missing.yaml").write_text("image: nowhere.png\n")
    with pytest.raises(ValueError, match="scenario.image: no such file .*nowhere.png"):
        MP.read_occupancy(tmp_path / "missing.yaml")
    for mode in ("I", "F"):  # 32-bit integer and float: no known range of grey values
        Image.new(mode, (4, 3)).save(tmp_path / f"wide_{mode}.tiff")
        with pytest.raises(ValueError, match=re.escape(
                f"{tmp_path / f'wide_{mode}.tiff'}: image mode {mode!r} (TIFF) has no known "
                "range")):
            MP.read_occupancy(tmp_path / f"wide_{mode}.tiff")


def test_an_image_beyond_the_decompression_limit_is_refused(tmp_path, monkeypatch):
    """Above Pillow's pixel limit (lowered here: a real one is 89 million pixels), refused
    before its pixels are decoded."""
    _write_map(tmp_path, "png")
    monkeypatch.setattr(Image, "MAX_IMAGE_PIXELS", 100)
    with pytest.raises(ValueError, match=re.escape(f"{tmp_path / 'floor.png'}: too large an "
                                                   "image")):
        MP.read_occupancy(tmp_path / "floor.png")


def test_bad_map_specs_are_refused_naming_the_key(tmp_path):
    with pytest.raises(ValueError, match="needs scenario.image, scenario.start"):
        MP.MapSpec(family="occupancy")
    with pytest.raises(ValueError, match="scenario.point_spacing must be a finite number > 0"):
        MP.MapSpec(point_spacing=0.0)
    with pytest.raises(ValueError, match="scenario.maze_cell .* cannot hold the start lattice"):
        MP.make_map(jax.random.PRNGKey(0), MP.MapSpec(family="maze", n_robots=100,
                                                      maze_cell=100.0))
    with pytest.raises(ValueError, match="no such file"):
        MP.make_map(jax.random.PRNGKey(0), MP.MapSpec(
            family="occupancy", image=str(tmp_path / "none.pgm"), start=(0, 0), target=(1, 1)))


def _compose(*overrides):
    return C.compose("sim", *overrides)


def test_the_scenario_configs_build_the_map_families(tmp_path):
    small = {"maze": ["scenario.maze_cells=[3,2]"], "forest": ["scenario.size=[500,300]"],
             "corridor": ["scenario.corridor_turns=1"]}
    for name, extra in small.items():
        scn = C.scenarios(_compose(f"scenario={name}", "scenario.count=2", *extra).scenario)
        assert scn.robot_x.shape == (2, 64)
        assert S.batch_size(scn) == 2 and scn.n_obstacles > 20
    _write_map(tmp_path)
    cfg = _compose("scenario=occupancy", f"scenario.image={tmp_path / 'floor.yaml'}",
                   "scenario.start=[25,5]", "scenario.target=[60,20]", "scenario.n_robots=4")
    assert C.scenarios(cfg.scenario).n_obstacles > 0
    with pytest.raises(C.ConfigError, match="needs scenario.image"):
        C.scenarios(_compose("scenario=occupancy").scenario)
    with pytest.raises(C.ConfigError, match="cannot hold the start lattice"):
        C.scenarios(_compose("scenario=maze", "scenario.maze_cell=50").scenario)
    sim = C.sim_options(_compose("sim.neighbours=cells").sim)
    assert sim.neighbours == "cells"
    with pytest.raises(C.ConfigError, match="sim.neighbours must be one of"):
        C.sim_options(_compose("sim.neighbours=grid").sim)


def test_large_scene_figure_at_1024_robots():
    """The figure draws every obstacle point, every robot's path and the swarm at a few
    times, at N = 1024 on a map of thousands of points (a made-up trajectory: no compile)."""
    import matplotlib.pyplot as plt

    from swarm_jax.plots import plot_large_scene

    spec = MP.MapSpec(family="forest", n_robots=1024, size=(2400.0, 1600.0),
                      tree_spacing=30.0, clearing=60.0)
    scn = MP.make_map(jax.random.PRNGKey(0), spec)
    assert scn.n_obstacles > 2000
    n, steps = 1024, 40
    t = np.arange(1, steps + 1, dtype=float)
    px = np.asarray(scn.robot_x)[None] + 10.0 * t[:, None]
    py = np.asarray(scn.robot_y)[None] + np.sin(t / 5)[:, None]
    traj = Trajectory(t=t, px=px, py=py, vx=np.zeros_like(px), vy=np.zeros_like(py))
    fig = plot_large_scene(scn, traj, r_alpha=30.0, n_snapshots=2,
                           metrics={"reached": False, "connectivity": 1.0})
    ax = fig.axes[0]
    paths = [c for c in ax.collections if len(c.get_paths()) == n]
    assert paths, "one line per robot"
    dots = [c for c in ax.collections if c.get_offsets().shape[0] == scn.n_obstacles]
    assert dots, "every obstacle point drawn"
    assert "not reached" in ax.get_title()
    assert math.isclose(ax.get_aspect(), 1.0)
    plt.close(fig)
