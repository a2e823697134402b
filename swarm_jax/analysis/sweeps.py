"""Reading a sweep's table: the effect of each swept axis alone, with its spread across
scenarios (:func:`marginal_effects`), the Pareto front of escape rate against formation error
(:func:`pareto_front`), the best points (:func:`best_table`), maps over two axes
(:func:`plot_maps`), and the tables themselves: a study's (:func:`load_results`) or a small
grid run in process (:func:`run_grid`), in the format of :func:`swarm_jax.results.load`.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping, Sequence

import jax.numpy as jnp
import numpy as np
import pandas as pd
from matplotlib import patheffects

from swarm_jax import plots as P
from swarm_jax import results as R
from swarm_jax import scenarios as S
from swarm_jax.analysis.labels import METRIC_LABELS, TABLE_I, axis_label
from swarm_jax.metrics import METRIC_NAMES
from swarm_jax.names import leaf
from swarm_jax.params import (
    DEFAULT_MODEL,
    ModelOptions,
    Params,
    SimOptions,
    flat_params,
    param_violations,
    replace_flat,
)
from swarm_jax.rollout import simulate

plt = P.plt


def _outlined(**kw) -> dict:
    """Text style readable on any colour of a map."""
    return {"color": "w", "fontsize": 9, "ha": "center", "va": "center",
            "path_effects": [patheffects.withStroke(linewidth=2.5, foreground="k")], **kw}


def marginal_effects(df: pd.DataFrame, metrics: Sequence[str] = ("success", "formation_error"),
                     axes: Sequence[str] | None = None) -> pd.DataFrame:
    """Effect of each swept axis alone, with its spread across scenarios.

    For every reading, axis value ``v`` and scenario, the metric is averaged over the variants
    whose axis equals ``v`` (all values of the other axes; NaN skipped, e.g. a formation that
    never formed). The rows then give the distribution of that per-scenario mean across the
    scenarios: ``mean``, ``q10``, ``q50``, ``q90``, ``min``, ``max``, ``n_scenarios``.

    ``metrics``: columns of the results table, or ``success`` (reached, no collision, finite).
    Returns columns ``reading, axis, metric, value`` and the statistics above.
    """
    df = R.with_success(df)
    df[R.SUCCESS] = df[R.SUCCESS].astype(float)
    axes = list(axes) if axes is not None else R.swept_columns(df)
    scen = ["scenario.name", "scenario.index"]
    parts = []
    for axis in axes:
        for metric in metrics:
            per = df.groupby(["reading", axis, *scen])[metric].mean()
            g = per.groupby(level=["reading", axis])
            stats = pd.DataFrame({
                "mean": g.mean(), "q10": g.quantile(0.1), "q50": g.median(),
                "q90": g.quantile(0.9), "min": g.min(), "max": g.max(), "n_scenarios": g.count(),
            }).reset_index().rename(columns={axis: "value"})
            stats.insert(1, "axis", axis)
            stats.insert(2, "metric", metric)
            parts.append(stats)
    if not parts:
        raise ValueError("the study sweeps no parameter: there is no marginal effect")
    return pd.concat(parts, ignore_index=True)


def plot_marginal_effects(me: pd.DataFrame, title: str = ""):
    """One panel per (axis, metric), a row per swept axis: the mean over scenarios, the
    10-90 % band across scenarios and their min-max, with the Table I value marked."""
    metrics = list(dict.fromkeys(me["metric"]))
    axes = list(dict.fromkeys(me["axis"]))
    fig, grid = plt.subplots(len(axes), len(metrics), figsize=(6.5 * len(metrics) + 0.5,
                             3.6 * len(axes) + 0.6), dpi=100, squeeze=False)
    readings = list(dict.fromkeys(me["reading"]))
    for j, metric in enumerate(metrics):
        for i, axis in enumerate(axes):
            ax = grid[i, j]
            for k, reading in enumerate(readings):
                part = me[(me.metric == metric) & (me.axis == axis) & (me.reading == reading)]
                part = part.sort_values("value")
                c = f"C{k}"
                tag = f"{reading}: " if len(readings) > 1 else ""
                ax.fill_between(part["value"], part["q10"], part["q90"], color=c, alpha=0.25,
                                label=f"{tag}10-90 % of scenarios")
                ax.plot(part["value"], part["min"], c=c, ls=":", lw=1,
                        label=f"{tag}min / max over scenarios")
                ax.plot(part["value"], part["max"], c=c, ls=":", lw=1)
                ax.plot(part["value"], part["mean"], c=c, marker="o", lw=2,
                        label=f"{tag}mean over {int(part['n_scenarios'].max())} scenarios")
            if axis in TABLE_I:
                ax.axvline(TABLE_I[axis], c="tab:red", ls="--", lw=1, label="paper (Table I)")
            ax.set_xlabel(axis_label(axis))
            ax.set_ylabel(METRIC_LABELS.get(metric, metric), fontsize=9)
            if metric == "success":
                ax.set_ylim(-0.05, 1.05)
            ax.grid(alpha=0.3)
    # one legend for every panel, above them, so that it hides no curve
    handles, labels = grid[0, 0].get_legend_handles_labels()
    height = fig.get_size_inches()[1]
    rows = -(-len(labels) // 4)
    fig.legend(handles, labels, loc="upper center", ncol=min(4, len(labels)), fontsize=9,
               bbox_to_anchor=(0.5, 1 - 0.4 / height))
    if title:
        fig.suptitle(title, fontsize=11, y=1 - 0.08 / height, va="top")
    fig.tight_layout(rect=(0, 0, 1, 1 - (0.5 + 0.22 * rows) / height))
    return fig


def pareto_front(summary: pd.DataFrame, maximize: str = "escape_rate",
                 minimize: str = "formation_error_mean") -> pd.DataFrame:
    """The points no other point beats on both: higher ``maximize`` and lower ``minimize``
    (:func:`swarm_jax.search.objectives.pareto_front`).

    Points where either is NaN (e.g. the formation never formed) are left out. Sorted by
    ``minimize``; duplicates of a front point are dropped.
    """
    from swarm_jax.search.objectives import pareto_front as front_mask

    on = front_mask(summary[maximize], summary[minimize])
    front = summary[on].sort_values([minimize, maximize], ascending=[True, False],
                                    kind="stable")
    return front.drop_duplicates([maximize, minimize])


def _swept(summary: pd.DataFrame) -> list[str]:
    return [c for c in R.param_columns(summary) if summary[c].nunique() > 1]


def _point_label(row, axes) -> str:
    return ", ".join(f"{leaf(a)}={row[a]:.3g}" for a in axes)


def plot_pareto(summary: pd.DataFrame, ax=None, maximize: str = "escape_rate",
                minimize: str = "formation_error_mean"):
    """Every parameter point (escape rate against formation error), the Pareto front
    highlighted and labelled with its parameter values, the paper's point starred."""
    own = ax is None
    if own:
        _, ax = plt.subplots(figsize=(12, 5.5), dpi=100)
    axes = _swept(summary)
    front = pareto_front(summary, maximize, minimize)
    ok = summary.dropna(subset=[maximize, minimize])
    for k, (reading, part) in enumerate(ok.groupby("reading", sort=False)):
        ax.scatter(part[minimize], part[maximize], s=40, c=f"C{k}", alpha=0.6,
                   edgecolors="none", label=f"{reading}: parameter points ({len(part)})")
    ax.step(front[minimize], front[maximize], where="post", c="k", lw=1.5, zorder=3)
    ax.scatter(front[minimize], front[maximize], s=90, facecolors="none", edgecolors="k",
               lw=1.5, zorder=4, label=f"Pareto front ({len(front)} points)")
    several = summary["reading"].nunique() > 1
    for _, row in front.iterrows():
        label = (f"{row['reading']}: " if several else "") + _point_label(row, axes)
        ax.annotate(label, (row[minimize], row[maximize]),
                    xytext=(6, -12), textcoords="offset points", fontsize=8)
    paper = _paper_rows(ok, axes)
    if len(paper):
        ax.scatter(paper[minimize], paper[maximize], marker="*", s=300, c="tab:red",
                   edgecolors="w", zorder=5, label="paper point (Table I)")
    elif axes:
        ax.plot([], [], " ", label="the paper's point (Table I) is not in this sweep")
    missing = len(summary) - len(ok)
    if missing:
        ax.plot([], [], " ", label=f"{missing} points left out (formation never formed)")
    ax.set_xlabel(METRIC_LABELS.get(minimize, minimize) + "  (lower is better)")
    ax.set_ylabel(METRIC_LABELS.get(maximize, maximize) + "\n(higher is better)", fontsize=9)
    ax.set_ylim(-0.05, 1.1)
    ax.annotate("better", xy=(0.03, 0.97), xytext=(0.13, 0.84), xycoords="axes fraction",
                fontsize=10, color="0.3", ha="center",
                arrowprops={"arrowstyle": "->", "color": "0.3", "lw": 1.5})
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    return ax.figure if own else ax


def _paper_rows(summary: pd.DataFrame, axes: Sequence[str]) -> pd.DataFrame:
    if not axes:
        return summary.iloc[:0]
    near = np.ones(len(summary), bool)
    for a in axes:
        near &= np.isclose(summary[a].to_numpy(float), TABLE_I.get(a, np.nan), rtol=1e-6)
    return summary[near]


def best_table(summary: pd.DataFrame, k: int = 5) -> pd.DataFrame:
    """The ``k`` best points (:func:`swarm_jax.results.best_points`), swept axes and the
    columns that matter, ready to display."""
    cols = ["reading", *_swept(summary), "n_scenarios", "escape_rate", "reached_rate",
            "collision_rate", "formation_error_mean", "formation_error_q10",
            "formation_error_q90", "time_to_target_median"]
    return R.best_points(summary, k)[cols].reset_index(drop=True)


def plot_map(summary: pd.DataFrame, x: str, y: str, metric: str, ax, annotate: bool = True,
             title: str = "", **kw):
    """:func:`swarm_jax.plots.plot_metric_map` with its colour bar, the paper's point for
    any pair of axes, and (on small grids) the value written in each cell."""
    m = P.plot_metric_map(summary, x, y, metric, ax, mark_paper=False, **kw)
    ax.set_xlabel(axis_label(x))
    ax.set_ylabel(axis_label(y))
    ax.figure.colorbar(m, ax=ax, label=METRIC_LABELS.get(metric, metric))
    table = summary.groupby([y, x])[metric].mean()
    if annotate and len(table) <= 100:
        for (yv, xv), v in table.items():
            ax.text(xv, yv, "NaN" if np.isnan(v) else f"{v:.2f}", zorder=6, **_outlined())
    if x in TABLE_I and y in TABLE_I:
        on_grid = ((np.isclose(summary[x], TABLE_I[x]) & np.isclose(summary[y], TABLE_I[y]))
                   .any())
        ax.scatter([TABLE_I[x]], [TABLE_I[y]], marker="*", s=900, facecolors="none",
                   edgecolors="tab:red", linewidths=2.5, zorder=5,
                   label=f"paper ({leaf(x)} = {TABLE_I[x]:g}, "
                         f"{leaf(y)} = {TABLE_I[y]:g})"
                         + ("" if on_grid else ", not a grid point"))
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", fontsize=8, framealpha=0.9, markerscale=0.45)
    if title:
        ax.set_title(title, fontsize=10)
    return m


def plot_maps(summary: pd.DataFrame, x: str, y: str, metric: str, title: str = "",
              **kw):
    """:func:`plot_map` with one panel per reading of the study (a map averaged over
    readings would mix models)."""
    readings = list(dict.fromkeys(summary["reading"]))
    fig, axes = plt.subplots(1, len(readings), figsize=(min(10 * len(readings), 16), 6.2),
                             dpi=100, squeeze=False)
    rest = [a for a in _swept(summary) if a not in (x, y)]
    for ax, reading in zip(axes[0], readings, strict=True):
        part = summary[summary["reading"] == reading]
        note = f" (mean over {', '.join(leaf(a) for a in rest)})" if rest else ""
        plot_map(part, x, y, metric, ax, title=f"reading: {reading}{note}", **kw)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig


def load_results(path: str | None = None, study: str = "ci_smoke",
                 workdir: str | None = None):
    """The results table of ``path``; when ``path`` is empty, run ``study`` first (``swarm-sweep
    sweep=STUDY``, a fresh directory under ``workdir`` or a temporary one).

    Returns ``(df, path)``.
    """
    import subprocess
    import sys
    import tempfile
    from pathlib import Path

    if not path:
        root = Path(workdir) if workdir else Path(tempfile.mkdtemp(prefix=f"{study}_"))
        path = str(root / study)
        cmd = [sys.executable, "-m", "swarm_jax.cli.sweep", f"sweep={study}",
               f"hydra.run.dir={path}", "execution.progress=false"]
        run = subprocess.run(cmd, capture_output=True, text=True)
        if run.returncode:
            raise RuntimeError(f"{' '.join(cmd)} failed ({run.returncode}):\n{run.stderr}")
    return R.load(path), path


def run_grid(axes: Mapping[str, Sequence[float]], scenarios: Mapping[str, S.Scenario],
             model: ModelOptions = DEFAULT_MODEL, sim: SimOptions | None = None,
             base: Params | None = None, reading: str = "default") -> pd.DataFrame:
    """A small grid (every combination of ``axes``) x scenarios, in one batched rollout, as a
    table in the format of :func:`swarm_jax.results.load` (one row per variant).

    ``axes``: dotted parameter name -> values; infeasible points are left out. ``scenarios``:
    name -> one scenario or a batch. For a few hundred variants; the sweep engine is for more.
    """
    base = Params() if base is None else base
    sim = SimOptions(n_steps=4000) if sim is None else sim
    names = list(axes)
    grid = np.array(list(itertools.product(*(np.asarray(v, float) for v in axes.values()))))
    flat = flat_params(base)
    bad = np.zeros(len(grid), bool)
    for _, mask in param_violations({**flat, **{k: grid[:, j] for j, k in enumerate(names)}}):
        bad |= np.asarray(mask)
    grid = grid[~bad]
    if not len(grid):
        raise ValueError(f"every point of the grid {dict(axes)} is infeasible")
    labels = [(name, i) for name, scn in scenarios.items() for i in range(S.batch_size(scn))]
    batch = S.stack(list(scenarios.values()))
    n_s, n_p = len(labels), len(grid)
    p_idx = np.repeat(np.arange(n_p), n_s)
    s_idx = np.tile(np.arange(n_s), n_p)
    params = replace_flat(base, **{k: jnp.asarray(grid[p_idx, j]) for j, k in enumerate(names)})
    metrics, _ = simulate(params, S.take(batch, jnp.asarray(s_idx)), model, sim)
    cols: dict = {"reading": reading, "variant": np.arange(n_p * n_s), "point": p_idx}
    for k, v in dataclasses.asdict(model).items():
        cols[f"model.{k}"] = v
    for k, v in flat.items():
        cols[k] = grid[p_idx, names.index(k)] if k in names else float(v)
    cols["scenario.name"] = [labels[s][0] for s in s_idx]
    cols["scenario.index"] = [labels[s][1] for s in s_idx]
    cols["scenario.is_trap"] = np.asarray(batch.is_trap)[s_idx] > 0
    for k in METRIC_NAMES:
        cols[k] = np.asarray(getattr(metrics, k))
    return pd.DataFrame(cols)
