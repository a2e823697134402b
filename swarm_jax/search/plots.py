"""Figures of a search: the Pareto front and the convergence curves (kept out of the numerics)."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402


def plot_pareto(df: pd.DataFrame, front: np.ndarray, reference: dict | None = None,
                title: str = ""):
    """Escape rate against formation error of every evaluated point, the front highlighted.

    ``df``: one row per point with ``escape_rate``, ``formation_error``; ``front``: bool mask;
    ``reference``: optional ``{"label", "escape_rate", "formation_error"}`` (e.g. the paper's
    gains) drawn as a star.
    """
    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    ok = np.isfinite(df["formation_error"].to_numpy(float))
    ax.scatter(df["formation_error"][ok], df["escape_rate"][ok], s=10, c="0.7",
               label=f"evaluated ({int(ok.sum())})")
    f = df[front].sort_values("formation_error")
    ax.plot(f["formation_error"], f["escape_rate"], "o-", c="C3", ms=5,
            label=f"Pareto front ({len(f)})")
    if reference is not None and np.isfinite(reference.get("formation_error", np.nan)):
        ax.scatter([reference["formation_error"]], [reference["escape_rate"]], marker="*",
                   s=180, c="C0", zorder=5, label=reference.get("label", "reference"))
    ax.set_xlabel("formation error (RMS of d_ij - r0, mean over scenarios)")
    ax.set_ylabel("escape rate (reached, no collision)")
    ax.set_ylim(-0.03, 1.03)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower right")
    ax.set_title(title, fontsize=9)
    return fig


def plot_convergence(conv: pd.DataFrame, title: str = ""):
    """Best objective so far against evaluations, one line per ``strategy``."""
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    for name, g in conv.groupby("strategy", sort=False):
        y = g["best_objective"].to_numpy(float)
        ax.step(g["evaluations"], np.where(np.isfinite(y), y, np.nan), where="post", label=name)
    ax.set_xlabel("evaluations (points x all training scenarios)")
    ax.set_ylabel("best scalarised objective so far (lower is better)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=9)
    return fig


def plot_seed_convergence(curves: pd.DataFrame, title: str = ""):
    """Best objective so far minus the best of all runs, against evaluations: the median over
    seeds and the min-max band per strategy. ``curves``: strategy, seed, evaluations,
    best_objective (one row per compiled call, a marker at each). The y axis is
    linear below 1e-5 and logarithmic above, as the strategies differ by 1e-4 near the optimum
    and by 0.5 at the first call."""
    fig, ax = plt.subplots(figsize=(6.4, 4.2))
    ok = np.isfinite(curves["best_objective"])
    floor = float(curves["best_objective"][ok].min())
    for i, (name, g) in enumerate(curves.groupby("strategy", sort=False)):
        y = g.pivot(index="evaluations", columns="seed", values="best_objective").sort_index()
        y = y.ffill()  # a run without a call at this count keeps its best so far
        y = y.where(np.isfinite(y)) - floor
        ax.plot(y.index, y.median(axis=1), "o-", ms=4, c=f"C{i}",
                label=f"{name} (median of {y.shape[1]})")
        ax.fill_between(y.index, y.min(axis=1), y.max(axis=1), color=f"C{i}", alpha=0.15, lw=0)
    ax.set_yscale("symlog", linthresh=1e-5)
    ax.set_xlabel("evaluations (points x all training scenarios)")
    ax.set_ylabel(f"best objective so far - {floor:.6g} (best of all runs)")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)
    ax.set_title(title, fontsize=9)
    return fig
