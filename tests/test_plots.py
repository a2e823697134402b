"""``swarm_jax.plots`` on hand-built runs (no simulation): colours, axes, labels, titles."""

import matplotlib.colors as mcolors
import numpy as np
import pandas as pd
import pytest

from swarm_jax import plots
from swarm_jax import scenarios as S
from swarm_jax.rollout import Trajectory


def _run(steps: int = 11, moving: bool = True, spread: float = 20.0):
    """The paper's U-trap and a trajectory of its 4 robots: moving right 10 per sample, or
    standing still (a stalled swarm); robots 1 and 2 ``spread`` x 4 apart at the end."""
    scn = S.paper_u_trap()
    scn = type(scn)(**{k: np.asarray(v) for k, v in vars(scn).items()})
    t = np.arange(steps, dtype=float) * 10.0
    k = np.arange(steps, dtype=float)[:, None] if moving else np.zeros((steps, 1))
    px = scn.robot_x[None, :] + 10.0 * k
    py = np.broadcast_to(scn.robot_y, (steps, 4)).copy()
    py[:, 0] += np.linspace(0.0, 4 * spread, steps)  # d_12 grows to well above 3 r_alpha
    return scn, Trajectory(t=t, px=px, py=py, vx=np.zeros_like(px), vy=np.zeros_like(px))


def _rgb(c):
    return tuple(np.round(mcolors.to_rgb(c), 3))


def test_no_robot_has_the_target_colour_and_none_is_red():
    target = _rgb(plots.TARGET_COLOUR)
    robots = [_rgb(plots.robot_colour(i)) for i in range(12)]
    assert target not in robots and len(set(robots[:5])) == 5
    for r, g, b in robots:  # nothing red: red well above both green and blue
        assert not (r > 0.6 and g < 0.4 and b < 0.4)
    scn, traj = _run()
    ax = plots.plot_trajectory(scn, traj, 30.0, 20.2).axes[0]
    paths = [_rgb(line.get_color()) for line in ax.get_lines() if line.get_label().startswith(
        "robot")]
    assert len(paths) == 4 and target not in paths


def test_distances_axis_spans_the_data():
    scn, traj = _run(spread=30.0)
    top = max(np.hypot(traj.px[:, i] - traj.px[:, j], traj.py[:, i] - traj.py[:, j]).max()
              for i in range(4) for j in range(i + 1, 4))
    assert top > 3 * 20.2  # what the fixed axis cut off
    ax = plots.plot_distances(scn, traj, 20.0, 20.2).axes[0]
    lo, hi = ax.get_ylim()
    assert lo == 0 and top <= hi <= 1.1 * top
    refs = {line.get_label() for line in ax.get_lines()}
    assert {"$r_0^\\alpha$ (desired)", "$r^\\alpha$ (neighbour radius)"} <= refs


def test_snapshots_of_a_stalled_swarm_share_one_label_and_the_title_says_stalled():
    scn, traj = _run(moving=False, spread=0.0)
    metrics = {"reached": 0.0, "stalled": 1.0, "implausible": 0.0, "formation_error": 0.1,
               "min_pair_distance": 19.0, "collisions": 0}
    ax = plots.plot_trajectory(scn, traj, 30.0, 20.2, n_snapshots=5, metrics=metrics).axes[0]
    labels = [a.get_text() for a in ax.texts if a.get_text().startswith("t=")]
    assert len(labels) == 1 and labels[0].startswith("t=0, ") and labels[0].count(",") == 4
    assert "not reached; STALLED;" in ax.get_title()
    moving = plots.plot_trajectory(*_run(), 30.0, 20.2, n_snapshots=3).axes[0]
    assert len([a for a in moving.texts if a.get_text().startswith("t=")]) == 3


def test_an_implausible_run_says_so_in_its_title():
    scn, traj = _run()
    metrics = {"reached": 1.0, "time_to_target": 90.0, "implausible": 1.0, "max_speed": 41.3,
               "formation_error": 0.4, "min_pair_distance": 15.0, "collisions": 0}
    title = plots.plot_trajectory(scn, traj, 30.0, 20.2, metrics=metrics).axes[0].get_title()
    assert "reached at t=90 s; IMPLAUSIBLE (peak speed 41.3)" in title
    assert "STALLED" not in title


def test_the_legend_is_below_the_map_off_the_paths():
    scn, traj = _run()
    fig = plots.plot_trajectory(scn, traj, 30.0, 20.2)
    fig.canvas.draw()
    ax = fig.axes[0]
    legend = ax.get_legend().get_window_extent()
    assert legend.y1 < ax.get_window_extent().y0


@pytest.mark.parametrize("rotation, sense", [(True, "clockwise"), (False, "no")])
def test_the_legend_names_a_rotation_only_where_the_run_had_one(rotation, sense):
    scn, traj = _run()  # the paper's U-trap: clockwise rotation directions
    ax = plots.plot_trajectory(scn, traj, 30.0, 20.2, rotation=rotation).axes[0]
    labels = [t.get_text() for t in ax.get_legend().get_texts()]
    assert f"sensing range $r^\\beta$ ({sense} rotation)" in labels, labels


def test_the_interpretation_table_is_not_red_green():
    df = pd.DataFrame({"reading": ["a", "a", "b", "b"], "scenario.name": ["u", "w", "u", "w"],
                       "success": [True, False, True, True]})
    fig = plots.plot_sweep_heatmap(df, None, [])
    (image,) = fig.axes[0].get_images()
    assert image.get_cmap().name == "viridis"
    assert np.array_equal(image.get_array(), [[1.0, 0.0], [1.0, 1.0]])


@pytest.fixture(autouse=True)
def _close():
    yield
    plots.plt.close("all")
