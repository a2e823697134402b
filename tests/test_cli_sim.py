"""``swarm-sim`` end to end, as a user runs it."""

import json
import re
import subprocess
import sys

import pytest


def _run(tmp_path, *overrides):
    cmd = [sys.executable, "-m", "swarm_jax.cli.sim", f"hydra.run.dir={tmp_path}", *overrides]
    return subprocess.run(cmd, capture_output=True, text=True, timeout=300)


def test_swarm_sim_writes_metrics_and_figures(tmp_path):
    r = _run(tmp_path, "scenario=paper_wall", "sim.n_steps=400", "sim.record_every=20",
             "gains.c1=0.5", "model=paper_literal", "animate=true")
    assert r.returncode == 0, r.stderr
    record = json.loads((tmp_path / "metrics.json").read_text())
    from swarm_jax.metrics import METRIC_NAMES

    assert set(record["metrics"]) == set(METRIC_NAMES)
    assert record["params"]["gains.c1"] == 0.5
    assert "link_kd=eq25_printed" in record["reading"]
    for name in ("trajectory.png", "distances.png", "animation.gif"):
        assert (tmp_path / name).stat().st_size > 1000, name
    # the terminal: what runs first, the metrics (rounded) before the figures are drawn, no
    # third-party INFO lines (matplotlib's animation writer logs one at INFO)
    lines = r.stdout.splitlines()
    assert lines[0].startswith("swarm-sim: paper_wall (4 robots, 10 obstacle points), "
                               "every equation as printed, limits=paper;")
    assert ("400 steps of 0.05 s (20 s simulated); 1 rollout program to compile, the batch "
            "padded to whole lane blocks") in lines[0]
    assert lines[1] == "compiling and running 400 steps ..."
    # compiled, or read from the test run's compilation cache: said as such either way
    assert re.fullmatch(r"done in [\d.]+ s: (compiling [\d.]+ s \(\d+ programs?\)|loading "
                        r"[\d.]+ s \(\d+ programs? read from the compilation cache\)|"
                        r"compiling or loading [\d.]+ s \(\d+ programs, \d+ read from the "
                        r"compilation cache\)), running [\d.]+ s", lines[2]), lines[2]
    # as the first line says: the rollout alone (the padding and the scenario's selection
    # are done on the host)
    assert record["programs"]["built"] == 1
    metric = next(i for i, x in enumerate(lines) if x.startswith("  min_pair_distance "))
    drawing = lines.index("drawing the figures and the animation ...")
    assert metric < drawing
    from swarm_jax.cli.terminal import format_metric

    shown = lines[metric].split()[-1]
    assert shown == format_metric("min_pair_distance", record["metrics"]["min_pair_distance"])
    assert len(shown) <= 5  # 3 significant digits, the file keeps them all
    assert "INFO" not in r.stdout + r.stderr and "[20" not in r.stdout
    # the process ends at once when done (cli.end_process): its last line and the whole log
    # of the run are still written
    assert lines[-1] == f"outputs in {tmp_path}"
    log_lines = (tmp_path / "sim.log").read_text().splitlines()
    assert "wrote trajectory.nc, trajectory.png, distances.png, animation.gif in" in log_lines[-1]


@pytest.mark.parametrize("override, message", [
    ("gains.c1=3.0", "gains.c1 must be < gains.c2"),
    ("sim.dt=-1", "sim.dt must be > 0"),
])
def test_swarm_sim_refuses_bad_input_before_compute(tmp_path, override, message):
    r = _run(tmp_path, override)
    assert r.returncode == 2
    assert message in r.stderr
    assert not (tmp_path / "metrics.json").exists()


def test_a_large_scene_gets_the_large_scene_figure_only(tmp_path):
    """A scene that ``auto`` sends to the neighbour path (64 robots in a forest) is drawn by
    plot_large_scene (map, swarm, paths); the per-robot and per-pair figures are not drawn."""
    import jax
    import numpy as np

    from swarm_jax import maps as MP
    from swarm_jax.cli.sim import write_figures
    from swarm_jax.params import Params, replace_flat
    from swarm_jax.rollout import Trajectory

    scn = jax.tree_util.tree_map(np.asarray, MP.make_map(
        jax.random.PRNGKey(0), MP.MapSpec(family="forest", n_robots=64)))
    steps = np.arange(1, 6, dtype=np.float32)[:, None]
    traj = Trajectory(t=steps[:, 0] * 10.0, px=scn.robot_x + 30.0 * steps,
                      py=np.broadcast_to(scn.robot_y, (5, 64)), vx=np.full((5, 64), 3.0),
                      vy=np.zeros((5, 64)))
    params = replace_flat(Params(), **{"gains.r_beta": 30.0, "gains.r_alpha": 20.2,
                                       "gains.r0": 20.0})
    paths = write_figures(tmp_path, scn, traj, params, {"reached": 0.0}, "forest")
    assert paths == [tmp_path / "large_scene.png"]
    assert paths[0].stat().st_size > 10_000
    assert not (tmp_path / "distances.png").exists()
