"""Figures: trajectories in the manner of Fig. 6/8, neighbour distances like Fig. 7, a GIF.

Plotting stays out of the numerical modules: everything here takes NumPy arrays of one
scenario and one trajectory (no batch axis).
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.collections import LineCollection  # noqa: E402

from swarm_jax.rollout import Trajectory  # noqa: E402
from swarm_jax.scenarios import Scenario  # noqa: E402

#: Robot colours: Okabe and Ito's colour-blind-safe palette without its vermillion (the
#: target's), black (the obstacles') and yellow (too faint on white); a robot beyond the
#: fifth takes the palette again with a dashed path.
ROBOT_COLOURS = ("#0072B2", "#E69F00", "#009E73", "#CC79A7", "#56B4E9")
#: The target: vermillion, a colour no robot has.
TARGET_COLOUR = "#D55E00"
#: More robots than this share one legend entry (the paths) instead of one each.
MAX_ROBOT_ENTRIES = 8


def robot_colour(i: int):
    return ROBOT_COLOURS[i % len(ROBOT_COLOURS)]


def _robot_style(i: int) -> str:
    return "-" if i < len(ROBOT_COLOURS) else "--"


def _np(x):
    return np.asarray(x)


def _obstacles(scn: Scenario, t: float = 0.0):
    mask = _np(scn.obstacle_mask).astype(bool)
    ox = _np(scn.obstacle_x) + _np(scn.obstacle_vx) * t
    oy = _np(scn.obstacle_y) + _np(scn.obstacle_vy) * t
    return ox[mask], oy[mask], _np(scn.rotation_dir)[mask]


def _active_paths(scn: Scenario, traj: Trajectory):
    """Recorded positions of the active robots, ``(T, n_active)`` each, and the times."""
    rmask = _np(scn.robot_mask).astype(bool)
    return _np(traj.px)[:, rmask], _np(traj.py)[:, rmask], _np(traj.t)


def _links(px, py, r_alpha):
    """Segments between robots closer than ``r_alpha`` (the links of eq. 22)."""
    segs = []
    for i in range(len(px)):
        for j in range(i + 1, len(px)):
            if np.hypot(px[i] - px[j], py[i] - py[j]) <= r_alpha:
                segs.append([(px[i], py[i]), (px[j], py[j])])
    return segs


def outcome_text(metrics: dict) -> str:
    """A run's outcome for a title: reached (when) or not, and ``STALLED``, ``IMPLAUSIBLE``
    (a peak speed above ``metric.implausible_factor`` x the cruise speed) or ``DIVERGED``
    when the metrics say so."""
    ttt = metrics.get("time_to_target", float("nan"))
    reached = bool(metrics.get("reached"))
    words = [f"reached at t={ttt:.0f} s" if reached and ttt == ttt else
             ("reached" if reached else "not reached")]
    if metrics.get("stalled"):
        words.append("STALLED")
    if metrics.get("implausible"):
        words.append(f"IMPLAUSIBLE (peak speed {metrics.get('max_speed', float('nan')):.3g})")
    if metrics.get("nonfinite"):
        words.append("DIVERGED")
    return "; ".join(words)


def _snapshot_labels(ax, px, py, t, snaps, r_alpha: float) -> None:
    """One ``t=...`` label per place: snapshots whose swarms lie within ``r_alpha`` of each
    other (a stalled swarm) share one label listing their times."""
    places: list[tuple[float, float, list[float]]] = []
    for s in snaps:
        cx, top = float(px[s].mean()), float(py[s].max())
        for place in places:
            if np.hypot(place[0] - cx, place[1] - top) < r_alpha:
                place[2].append(t[s])
                break
        else:
            places.append((cx, top, [t[s]]))
    for cx, top, times in places:
        ax.annotate("t=" + ", ".join(f"{x:.0f}" for x in times) + " s", (cx, top + 6),
                    ha="center", fontsize=7, zorder=6,
                    bbox=dict(boxstyle="round,pad=0.15", fc="w", ec="none", alpha=0.7))


def _legend_below(ax, ncol: int = 4):
    """The legend under the axes, off the paths."""
    return ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=ncol,
                     frameon=False)


def plot_trajectory(scn: Scenario, traj: Trajectory, r_beta: float, r_alpha: float,
                    title: str = "", n_snapshots: int = 5, ax=None, metrics: dict | None = None,
                    rotation: bool = True):
    """Obstacles with their sensing circles, the target, every robot's path, and formation
    snapshots with their links (Fig. 6/8). Coordinates in the paper's length unit; the
    legend sits below the map; a stalled, implausible or diverged run says so in the title.
    ``rotation``: the run's ``model.rotation`` (the legend names the sense of the rotational
    field only where the run had one)."""
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(8, 7.5), dpi=150)
    px, py, t = _active_paths(scn, traj)
    active = _np(scn.robot_mask).astype(bool)
    x0, y0 = _np(scn.robot_x)[active], _np(scn.robot_y)[active]
    ox, oy, rot = _obstacles(scn)
    for x, y in zip(ox, oy, strict=True):
        ax.add_patch(plt.Circle((x, y), r_beta, color="0.6", fill=False, ls=":", lw=0.7))
    ax.scatter(ox, oy, s=60, c="k", marker="s", label="obstacle", zorder=3)
    if len(rot):
        sense = ("clockwise" if rot.mean() > 0 else "counter-clockwise") if rotation else "no"
        ax.plot([], [], ls=":", c="0.6", label=f"sensing range $r^\\beta$ ({sense} rotation)")
    tx = float(scn.target_x) + float(scn.target_vx) * t
    ty = float(scn.target_y) + float(scn.target_vy) * t
    ax.plot(tx, ty, c=TARGET_COLOUR, lw=0.8, alpha=0.5)
    ax.scatter([float(scn.target_x)], [float(scn.target_y)], marker="*", s=300,
               c=TARGET_COLOUR, edgecolors="k", linewidths=0.6, label="target", zorder=4)
    n = px.shape[1]
    for i in range(n):
        c = robot_colour(i)
        label = (f"robot {i + 1}" if n <= MAX_ROBOT_ENTRIES else
                 f"paths of the {n} robots" if i == 0 else None)
        ax.plot(np.r_[x0[i], px[:, i]], np.r_[y0[i], py[:, i]], c=c, lw=1.2,
                ls=_robot_style(i), label=label)
        ax.scatter([x0[i]], [y0[i]], c=[c], marker="o",
                   s=30, edgecolors="k", zorder=4)
    t_end = t[-1]
    if metrics and metrics.get("reached") and np.isfinite(metrics.get("time_to_target", np.nan)):
        t_end = metrics["time_to_target"]  # after arrival the snapshots would pile up
    snaps = np.unique(np.searchsorted(t, np.linspace(t[0], t_end, n_snapshots)).clip(0, len(t) - 1))
    for s in snaps:
        ax.add_collection(LineCollection(_links(px[s], py[s], r_alpha), colors="0.2", lw=1.0))
        ax.scatter(px[s], py[s], c=[robot_colour(i) for i in range(n)], s=25,
                   edgecolors="k", zorder=5)
    _snapshot_labels(ax, px, py, t, snaps, r_alpha)
    ax.set_aspect("equal")
    ax.set_xlabel("x (length unit)")
    ax.set_ylabel("y (length unit)")
    if metrics:
        title = (title + "\n" if title else "") + (
            f"{outcome_text(metrics)}; "
            f"formation error {metrics.get('formation_error', float('nan')):.2f}; "
            f"min pair distance {metrics.get('min_pair_distance', float('nan')):.1f}; "
            f"collisions {int(metrics.get('collisions', 0))}")
    ax.set_title(title, fontsize=9)
    _legend_below(ax)
    ax.grid(alpha=0.3)
    return ax.figure if own else ax


def plot_distances(scn: Scenario, traj: Trajectory, r0: float, r_alpha: float, ax=None,
                   title: str = ""):
    """Distance of every robot pair over time (Fig. 7), with ``r0`` and ``r_alpha`` marked;
    the distance axis spans the data (from 0), the legend sits beside the axes."""
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(9, 4), dpi=150)
    px, py, t = _active_paths(scn, traj)
    n = px.shape[1]
    top = max(r0, r_alpha)
    k = 0
    for i in range(n):
        for j in range(i + 1, n):
            d = np.hypot(px[:, i] - px[:, j], py[:, i] - py[:, j])
            top = max(top, float(np.nanmax(d, initial=0.0)))
            ax.plot(t, d, lw=1.2, c=robot_colour(k), ls=_robot_style(k % 12),
                    label=f"$d_{{{i + 1}{j + 1}}}$" if n * (n - 1) // 2 <= 12 else None)
            k += 1
    ax.axhline(r0, c="k", ls="--", lw=0.8, label="$r_0^\\alpha$ (desired)")
    ax.axhline(r_alpha, c="0.45", ls=":", lw=1.0, label="$r^\\alpha$ (neighbour radius)")
    ax.set_xlabel("time (s)")
    ax.set_ylabel("distance between robots (length unit)")
    ax.set_ylim(0, 1.05 * top)
    ax.set_title(title or "Distances between robots (cf. Fig. 7)", fontsize=9)
    ax.legend(fontsize=7, loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    ax.grid(alpha=0.3)
    return ax.figure if own else ax


def plot_paper_comparison(scn: Scenario, traj: Trajectory, params, model, metrics: dict,
                          paper: str, title: str = ""):
    """A paper case as run (trajectory as in Fig. 6/8, neighbour distances as in Fig. 7)
    beside what the paper reports (``paper``, printed under the panels with the run's
    numbers). ``params``: :class:`~swarm_jax.params.Params` of the run; ``model`` its reading
    (named in the title by the switches where it departs from the literal reading)."""
    g, sp = params.gains, params.sim
    fig, (a, b) = plt.subplots(1, 2, figsize=(15, 6.5), dpi=110,
                               gridspec_kw={"width_ratios": [1.15, 1]})
    limits = ", ".join(f"{k} = {float(getattr(sp, k)):g}" for k in ("v_max", "u_max"))
    plot_trajectory(scn, traj, float(g.r_beta), float(g.r_alpha), ax=a, metrics=metrics,
                    rotation=bool(model.rotation),
                    title=f"{title}: {model.departures()}\n{limits}, "
                          f"r_alpha = {float(g.r_alpha):g}")
    plot_distances(scn, traj, float(g.r0), float(g.r_alpha), ax=b,
                   title="distances between robots (cf. Fig. 7)")
    fig.text(0.01, -0.02, paper + "\n" + run_summary(metrics), fontsize=9, va="top",
             wrap=True)
    fig.tight_layout()
    return fig


def run_summary(m: dict) -> str:
    """One paragraph of a run's metrics in the paper's terms (for captions)."""
    nan = float("nan")
    got = m.get
    reached = (f"reached at t = {got('time_to_target'):.1f} s" if got("reached")
               else "not reached")
    turn = {1.0: "left", -1.0: "right"}.get(got("first_turn_direction"), "none")
    sweep = "clockwise" if got("swept_angle", 0.0) < 0 else "counter-clockwise"
    return (f"This run: {reached}; links from t = {got('links_time', nan):.1f} s, connected "
            f"from t = {got('formed_time', nan):.1f} s; goes round {sweep} "
            f"({got('swept_angle', nan):.0f} degrees); first large turn {turn} at "
            f"t = {got('first_turn_time', nan):.1f} s; formation error "
            f"{got('formation_error', nan):.2f} (worst {got('formation_error_max', nan):.2f}); "
            f"peak speed {got('max_speed', nan):.2f}, peak acceleration "
            f"{got('max_accel', nan):.2f}; {int(got('collisions', 0))} collisions.")


def save_gif(scn: Scenario, traj: Trajectory, r_beta: float, r_alpha: float, path: Path,
             frames: int = 80, fps: int = 12) -> Path:
    """Animate the run (robots, links, obstacles at their current positions) into a GIF."""
    from matplotlib.animation import FuncAnimation, PillowWriter

    px, py, t = _active_paths(scn, traj)
    idx = np.linspace(0, len(t) - 1, min(frames, len(t))).round().astype(int)
    fig, ax = plt.subplots(figsize=(6, 5.5), dpi=100)
    allx = np.r_[px.ravel(), _obstacles(scn)[0], float(scn.target_x)]
    ally = np.r_[py.ravel(), _obstacles(scn)[1], float(scn.target_y)]
    pad = 20
    ax.set_xlim(allx.min() - pad, allx.max() + pad)
    ax.set_ylim(ally.min() - pad, ally.max() + pad)
    ax.set_aspect("equal")
    ax.set_xlabel("x (length unit)")
    ax.set_ylabel("y (length unit)")
    ox0, oy0, _ = _obstacles(scn)
    obs = ax.scatter(ox0, oy0, s=50, c="k", marker="s", label="obstacle")
    tgt = ax.scatter([float(scn.target_x)], [float(scn.target_y)], marker="*", s=200,
                     c=TARGET_COLOUR, edgecolors="k", linewidths=0.6, label="target")
    bots = ax.scatter(px[0], py[0], s=30, c=[robot_colour(i) for i in range(px.shape[1])],
                      edgecolors="k", zorder=5)
    ax.legend(fontsize=7, loc="upper left")
    links = LineCollection([], colors="0.2", lw=1.0)
    ax.add_collection(links)
    label = ax.set_title("")

    def draw(k):
        s = idx[k]
        ox, oy, _ = _obstacles(scn, t[s])
        obs.set_offsets(np.c_[ox, oy])
        tgt.set_offsets([[float(scn.target_x) + float(scn.target_vx) * t[s],
                          float(scn.target_y) + float(scn.target_vy) * t[s]]])
        bots.set_offsets(np.c_[px[s], py[s]])
        links.set_segments(_links(px[s], py[s], r_alpha))
        label.set_text(f"t = {t[s]:.1f} s")
        return obs, tgt, bots, links, label

    anim = FuncAnimation(fig, draw, frames=len(idx), blit=False)
    anim.save(path, writer=PillowWriter(fps=fps))
    plt.close(fig)
    return Path(path)


# ------------------------------------------------------------------------------------------
# Sweep figures

PAPER_POINT = {"gains.c1": 0.7, "gains.c2": 1.8}

#: Readings drawn as rows of a sweep's heatmap (a study of more draws the first ones).
MAX_READING_ROWS = 4

_LABELS = {
    "escape_rate": "escape rate (reached, no collision, within the limits)",
    "overspeed_escape_rate": "fraction escaped with a robot above 2x cruise speed",
    "formation_error_mean": "formation error, RMS of $d_{ij} - r_0$ (length unit)",
    "reached_rate": "fraction of scenarios reached",
}


def _axis_label(name: str) -> str:
    return {"gains.c1": "$c_1$ (eq. 20)", "gains.c2": "$c_2$ (eq. 20)",
            "gains.k_1j": "$k_{ip}^{1j}$ (eq. 24)", "gains.k_2j": "$k_{ip}^{2j}$ (eq. 24)",
            "gains.k_jv": "$k_{iv}^{j}$ (eq. 21)", "gains.r0": "$r_0^\\alpha$ (length unit)",
            "gains.r_alpha": "$r^\\alpha$ (length unit)", "sim.dt": "dt (s)"}.get(name, name)


def plot_metric_map(summary, x: str, y: str, metric: str, ax, cmap="viridis", vmin=None,
                    vmax=None, mark_paper: bool = True):
    """One summary metric over two swept axes (mean over everything else): a heatmap when the
    points form a grid, a scatter otherwise. Returns the mappable (for a colour bar)."""
    table = summary.groupby([y, x])[metric].mean()
    xs, ys = np.unique(summary[x]), np.unique(summary[y])
    # a product grid, possibly with holes (infeasible points, e.g. c1 >= c2): a heatmap
    on_grid = len(xs) > 1 and len(ys) > 1 and len(table) >= 0.3 * len(xs) * len(ys)
    if on_grid:
        grid = table.unstack(x).reindex(index=ys, columns=xs).to_numpy(float)
        ax.set_facecolor("0.85")  # holes: points not run (infeasible)
        mappable = ax.pcolormesh(_edges(xs), _edges(ys), np.ma.masked_invalid(grid), cmap=cmap,
                                 vmin=vmin, vmax=vmax, shading="flat")
        if np.isnan(grid).any():
            ax.fill_between([], [], color="0.85", label="not run (infeasible)")
    else:
        t = table.reset_index()
        mappable = ax.scatter(t[x], t[y], c=t[metric], cmap=cmap, vmin=vmin, vmax=vmax, s=25)
    if mark_paper and {x, y} <= set(PAPER_POINT):
        # white with a black edge: visible on every colour map
        ax.scatter([PAPER_POINT[x]], [PAPER_POINT[y]], marker="*", s=250, c="w",
                   edgecolors="k", label="paper (c1 = 0.7, c2 = 1.8)", zorder=5)
    if ax.get_legend_handles_labels()[0]:  # below the map, off its cells
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), ncol=2, fontsize=8,
                  frameon=False)
    ax.set_xlabel(_axis_label(x))
    ax.set_ylabel(_axis_label(y))
    return mappable


def _edges(v):
    v = np.asarray(v, float)
    if len(v) == 1:
        return np.array([v[0] - 0.5, v[0] + 0.5])
    mid = (v[1:] + v[:-1]) / 2
    return np.r_[v[0] - (mid[0] - v[0]), mid, v[-1] + (v[-1] - mid[-1])]


def plot_sweep_heatmap(df, summary, axes, title: str = ""):
    """The picture of a sweep: escape rate and formation error over the first two swept axes
    (one axis: curves; none: readings x scenarios).

    ``df``: the results table with its ``success`` column (``swarm_jax.results.with_success``);
    ``summary``: its per-point summary (``swarm_jax.results.summarize``); ``axes``: its swept
    columns in order (``swarm_jax.results.swept_columns``). Passed in, not computed here, so
    that the figures do not import the tables (``swarm_jax.outputs`` joins the two)."""
    if len(axes) >= 2:
        x, y = axes[0], axes[1]
        readings = list(dict.fromkeys(summary["reading"]))[:MAX_READING_ROWS]
        panels = [("escape_rate", "viridis", (0, 1), "Escape rate over the scenarios"),
                  ("formation_error_mean", "magma_r", (None, None),
                   "Mean formation error (NaN: never formed)")]
        if "overspeed_escape_rate" in summary.columns:
            panels.append(("overspeed_escape_rate", "Reds", (0, 1),
                           "Escapes above 2x the cruise speed"))
        fig, grid = plt.subplots(len(readings), len(panels), squeeze=False, dpi=110,
                                 figsize=(6 * len(panels), 4.8 * len(readings)))
        for row, reading in zip(grid, readings, strict=True):
            part = summary[summary["reading"] == reading]
            for ax, (metric, cmap, (lo, hi), name) in zip(row, panels, strict=True):
                m = plot_metric_map(part, x, y, metric, ax, cmap=cmap, vmin=lo, vmax=hi)
                fig.colorbar(m, ax=ax, label=_LABELS[metric])
                ax.set_title(f"{reading}: {name}" if len(readings) > 1 else name, fontsize=10)
        rest = [a for a in axes[2:]]
        note = f" (mean over {', '.join(rest)})" if rest else ""
        more = summary["reading"].nunique() - len(readings)
        note += f"; {more} more readings not drawn" if more > 0 else ""
        fig.suptitle(f"{title}{note}", fontsize=11)
    elif len(axes) == 1:
        x = axes[0]
        fig, a1 = plt.subplots(figsize=(8, 4.5), dpi=110)
        for reading, part in summary.groupby("reading"):
            part = part.sort_values(x)
            a1.plot(part[x], part["escape_rate"], marker="o", label=f"{reading}: escape rate")
        a1.set_xlabel(_axis_label(x))
        a1.set_ylabel(_LABELS["escape_rate"])
        a1.set_ylim(-0.05, 1.05)
        a1.grid(alpha=0.3)
        a1.legend(fontsize=8)
        a1.set_title(title, fontsize=10)
    else:
        table = df.pivot_table(index="reading", columns="scenario.name", values="success",
                               aggfunc="mean", sort=False)
        fig, a1 = plt.subplots(figsize=(1.6 * table.shape[1] + 4, 0.45 * table.shape[0] + 2),
                               dpi=110)
        # viridis, not red/green: success reads by lightness for every colour vision
        im = a1.imshow(table.to_numpy(float), cmap="viridis", vmin=0, vmax=1, aspect="auto")
        a1.set_xticks(range(table.shape[1]), table.columns, rotation=20, ha="right")
        a1.set_yticks(range(table.shape[0]), table.index, fontsize=8)
        for (i, j), v in np.ndenumerate(table.to_numpy(float)):
            a1.text(j, i, f"{v:.2f}", ha="center", va="center", fontsize=8,
                    color="k" if v > 0.6 else "w")
        fig.colorbar(im, ax=a1, label="success (reached, no collision)")
        a1.set_title(title, fontsize=10)
    fig.tight_layout()
    return fig


# ------------------------------------------------------------------------------------------
# Large scenes (swarm_jax.maps): thousands of obstacle points, hundreds of robots


def _link_segments(px, py, r_alpha):
    """Segments between robots within ``r_alpha`` (eq. 22), by a k-d tree (any swarm size)."""
    from scipy.spatial import cKDTree

    xy = np.c_[px, py]
    pairs = cKDTree(xy).query_pairs(r_alpha, output_type="ndarray")
    return np.stack([xy[pairs[:, 0]], xy[pairs[:, 1]]], axis=1) if len(pairs) else []


def plot_large_scene(scn: Scenario, traj: Trajectory | None = None, r_alpha: float = 30.0,
                     title: str = "", n_snapshots: int = 3, ax=None,
                     metrics: dict | None = None):
    """A map (obstacle points), the swarm at its start and at ``n_snapshots`` times along its
    run (robots as dots, their links of eq. 22 as lines) and every robot's path, legible at
    N = 1024 and M = 16 384: paths are one thin line collection coloured by robot index, the
    earlier snapshots drawn fainter than the last, heavy layers rasterised so that a vector
    file stays small; the legend sits below the map."""
    own = ax is None
    if own:
        fig, ax = plt.subplots(figsize=(10, 8), dpi=150)
    ox, oy, _ = _obstacles(scn)
    active = _np(scn.robot_mask).astype(bool)
    x0, y0 = _np(scn.robot_x)[active], _np(scn.robot_y)[active]
    n = len(x0)
    # obstacle points as large as their count allows (a few hundred trees stay visible)
    o_size = float(np.clip(3e4 / max(len(ox), 1), 1.5, 12.0))
    ax.scatter(ox, oy, s=o_size, c="k", marker="s", lw=0, label=f"obstacle points ({len(ox)})",
               rasterized=True, zorder=2)
    colours = plt.get_cmap("viridis")(np.linspace(0, 1, n))

    def swarm(x, y, faint: bool, label=None):
        ax.add_collection(LineCollection(_link_segments(x, y, r_alpha), colors="0.35",
                                         lw=0.3, alpha=0.35 if faint else 0.9,
                                         rasterized=True, zorder=3))
        ax.scatter(x, y, c=colours, s=3 if faint else 5, lw=0, alpha=0.45 if faint else 1.0,
                   rasterized=True, zorder=4, label=label)

    if traj is not None:
        px, py, t = _active_paths(scn, traj)
        paths = np.stack([np.c_[np.r_[x0[i], px[:, i]], np.r_[y0[i], py[:, i]]]
                          for i in range(n)])
        ax.add_collection(LineCollection(paths, colors=colours, lw=0.3, alpha=0.3,
                                         rasterized=True, zorder=1))
        t_end = t[-1]
        if metrics and metrics.get("reached") and np.isfinite(metrics.get("time_to_target",
                                                                          np.nan)):
            t_end = metrics["time_to_target"]
        snaps = np.unique(np.searchsorted(t, np.linspace(t[0], t_end, n_snapshots + 1)[1:])
                          .clip(0, len(t) - 1))
        for s in snaps:
            last = s == snaps[-1]
            swarm(px[s], py[s], faint=not last,
                  label=f"swarm at t = {', '.join(f'{t[q]:.0f}' for q in snaps)} s"
                  if last else None)
            ax.annotate(f"t={t[s]:.0f} s", (px[s].mean(), py[s].max()), ha="center",
                        va="bottom", fontsize=8, weight="bold" if last else None, zorder=6,
                        bbox=dict(boxstyle="round,pad=0.15", fc="w", ec="none", alpha=0.7))
    swarm(x0, y0, faint=traj is not None, label=f"start ({n} robots, colour = index)")
    ax.scatter([float(scn.target_x)], [float(scn.target_y)], marker="*", s=250,
               c=TARGET_COLOUR, edgecolors="w", label="target", zorder=5)
    ax.autoscale_view()
    ax.set_aspect("equal")
    ax.set_xlabel("x (length unit)")
    ax.set_ylabel("y (length unit)")
    if metrics:
        title = (title + "\n" if title else "") + (
            f"{outcome_text(metrics)}; "
            f"connectivity {metrics.get('connectivity', float('nan')):.2f}; "
            f"min pair distance {metrics.get('min_pair_distance', float('nan')):.1f}; "
            f"collisions {int(metrics.get('collisions', 0))}")
    ax.set_title(title, fontsize=9)
    leg = ax.legend(fontsize=7, loc="upper center", bbox_to_anchor=(0.5, -0.08), ncol=4,
                    frameon=False)
    # one legible marker each, whatever its size on the map
    for h, text in zip(leg.legend_handles, leg.get_texts(), strict=True):
        if hasattr(h, "set_sizes"):
            h.set_sizes([120.0 if text.get_text() == "target" else 30.0])
            h.set_alpha(1.0)
    return ax.figure if own else ax
