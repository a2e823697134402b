"""docs/sharing.py's scaling table (``--table scaling``): scenes sized by the start lattice, the
run's length scaled with them, and one tiny end-to-end call of the script."""

import importlib.util
import math
from pathlib import Path

import jax
import numpy as np
import pytest

from swarm_jax import maps as MP

ROOT = Path(__file__).resolve().parents[1]


def _load():
    spec = importlib.util.spec_from_file_location("sharing", ROOT / "docs" / "sharing.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


SH = _load()


def test_the_scale_is_the_smallest_power_of_two_whose_maze_cell_holds_the_lattice():
    got = {n: SH.lattice_scale(n) for n in (1, 16, 64, 81, 82, 256, 361, 362, 1024, 1521, 1522)}
    assert got == {1: 1, 16: 1, 64: 1, 81: 1, 82: 2, 256: 2, 361: 2, 362: 4, 1024: 4, 1521: 4,
                   1522: 8}


@pytest.mark.parametrize("n", [16, 256, 1024])
def test_lattice_scaled_scenes_hold_the_start_lattice(n):
    specs, f = SH.scene_specs(n, "lattice")
    assert f == SH.lattice_scale(n)
    assert specs["forest"].size == (800.0 * f, 500.0 * f)
    assert specs["maze"].maze_cell == 200.0 * f
    side = math.ceil(math.sqrt(n)) * 20.0
    maze = MP.make_map(jax.random.PRNGKey(0), specs["maze"])  # refuses a cell too small
    x, y = np.asarray(maze.robot_x), np.asarray(maze.robot_y)
    assert x.min() > 0 and y.min() > 0 and max(x.max(), y.max()) < specs["maze"].maze_cell
    assert x.max() - x.min() == pytest.approx(side - 20.0)
    MP.check_size(specs["forest"])  # refuses a lattice outside the forest


def test_fixed_scenes_are_the_reading_tables():
    for n, cell in ((16, 200.0), (64, 200.0), (256, 400.0)):
        specs, f = SH.scene_specs(n, "fixed")
        assert (f, specs["forest"].size, specs["maze"].maze_cell) == (1, (800.0, 500.0), cell)


def test_scaling_table_end_to_end_at_four_robots(tmp_path, capsys):
    out = tmp_path / "t.md"
    SH.main(["--table", "scaling", "--sizes", "4", "--steps", "20", "--readings", "mean",
             "--out", str(out)])
    lines = out.read_text().splitlines()
    assert lines[0] == "### Scaling"
    head = [c.strip() for c in lines[2].strip("|").split("|")]
    assert head[:6] == ["N", "scene", "reading", "scale", "steps", "start dist."]
    assert "wall s / variant" in head
    rows = [[c.strip() for c in ln.strip("|").split("|")] for ln in lines[4:]]
    assert [r[:5] for r in rows] == [["4", "forest", "mean", "1", "20"],
                                     ["4", "maze", "mean", "1", "20"]]
    # the maze's start lattice sits in the first cell's centre, the target in the last one's;
    # the first sample is 0.5 s in, when a swarm from rest has moved at most u_max t^2 / 2 = 0.03
    assert float(rows[1][5]) == pytest.approx(math.hypot(400.0, 400.0), abs=0.04)
    assert float(rows[1][5]) != pytest.approx(math.hypot(400.0, 400.0), abs=1e-3)
    # 1 s at most 2 m/s from a start far away: nothing reached
    assert [r[head.index("centroid in")] for r in rows] == ["0/1", "0/1"]


def test_bad_arguments_are_refused_before_any_compute(capsys):
    with pytest.raises(SystemExit) as e:
        SH.main(["--table", "scaling", "--steps", "0"])
    assert e.value.code == 2
    assert "--steps" in capsys.readouterr().err
