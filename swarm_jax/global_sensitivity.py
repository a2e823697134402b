"""Global sensitivity of a study's metrics: Sobol' indices and Morris screening (SALib).

The local map of :mod:`swarm_jax.sensitivity` differentiates at one point; here the factors
vary over their whole ranges. A study run by the sweep engine on a ``saltelli`` or ``morris``
design (:data:`swarm_jax.space.DESIGNS`, e.g. ``swarm-sweep sweep=global_sensitivity``) gives
one output per design point: the metric averaged over the study's scenarios (per variant,
``success`` is 0 or 1; its scenario mean is the escape rate). From these, in the design's
order:

* :func:`sobol_indices`: first-order ``S1`` (the share of the output variance explained by a
  factor alone) and total ``ST`` (alone and through every interaction), with bootstrap
  confidence intervals (SALib.analyze.sobol, Saltelli's and Jansen's estimators);
* :func:`morris_indices`: ``mu*`` (mean absolute elementary effect: how much the output moves
  over a factor's range), ``mu`` (signed) and ``sigma`` (their spread: nonlinearity or
  interaction), SALib.analyze.morris.

Factors are the unit-interval coordinates of the design's axes (log axes in log), so ``mu*``
is in metric units per full range of a factor. An axis sampled as an offset
(``offset_of``, e.g. ``gains.c2 = gains.c1 + delta``, to keep ``c1 < c2`` of eq. 20) is the
factor ``"gains.c2 - gains.c1"``; then ``gains.c1`` varies at a fixed offset.
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd

from swarm_jax import names
from swarm_jax.errors import SwarmJaxError
from swarm_jax.space import Space

#: Output names: the summary metric (:func:`swarm_jax.results.summarize`) and the per-variant
#: column averaged over the scenarios into it. Any other metric column is averaged as it is.
OUTPUTS = {"escape_rate": "success", "formation_error_mean": "formation_error"}

#: The ``scenarios`` label of outputs averaged over every scenario of the study.
ALL = "all"


class DesignError(SwarmJaxError):
    """A results table that is not the design it is analysed as; the message says why."""


def design_space(source) -> Space:
    """The :class:`~swarm_jax.space.Space` of a study: a ``Space``, or a study directory, a
    multirun directory of shards or a study's ``results.parquet``, read from the study's
    ``manifest.json`` (its ``definition.sweep.space``)."""
    from swarm_jax.config import space_of
    from swarm_jax.results import shard_dirs

    if isinstance(source, Space):
        return source
    path = Path(source)
    if path.suffix == ".parquet":
        path = path.parent
    candidates = [path, *shard_dirs(path)] if path.is_dir() else []
    for d in candidates:
        if (d / "manifest.json").is_file():
            manifest = json.loads((d / "manifest.json").read_text())
            try:  # its constraints are parsed, never run (swarm_jax.expressions)
                return space_of(manifest["definition"]["sweep"]["space"])
            except SwarmJaxError as e:
                raise DesignError(f"{d / 'manifest.json'}: {e}") from None
    raise DesignError(f"{source}: no manifest.json of a study there; give the study's Space "
                      f"(swarm_jax.config.space_of) instead")


def outputs(df: pd.DataFrame, space: Space, metric: str = "escape_rate",
            by_scenario: bool = False) -> pd.DataFrame:
    """One output per design point, in the design's order: the ``metric`` averaged over the
    study's scenarios (``scenarios = "all"``) and, with ``by_scenario``, over each scenario
    family (``scenarios`` its ``scenario.name``). Columns ``reading, scenarios, point, value``.

    Refuses a table whose points are not the design of ``space`` (another design, another
    order, points left out)."""
    column = OUTPUTS.get(metric, metric)
    if column == "success" and column not in df.columns:
        from swarm_jax.results import with_success

        df = with_success(df)
    if column not in df.columns:
        raise DesignError(f"metric {metric!r}: no column {column!r} in the results; known: "
                          f"{sorted(OUTPUTS)} or a metric column")
    _check_design(df, space)
    df = df.assign(value=df[column].astype(float))
    frames = [df.assign(scenarios=ALL)]
    if by_scenario:
        frames.append(df.assign(scenarios=df["scenario.name"]))
    # mean over the scenarios of each point; NaN (a formation that never formed) is skipped
    return pd.concat([f.groupby(["reading", "scenarios", "point"], sort=False)["value"].mean()
                      .reset_index() for f in frames], ignore_index=True)


def _check_design(df: pd.DataFrame, space: Space) -> None:
    """Every reading holds exactly the points ``0 .. P-1`` of ``space``'s design, at its
    parameter values (to rounding)."""
    from swarm_jax.space import DESIGNS

    if space.sampler not in DESIGNS:
        raise DesignError(f"sweep.space.sampler is {space.sampler!r}: global sensitivity needs "
                          f"a design, one of {list(DESIGNS)}")
    design = space.raw_points()
    n = len(next(iter(design.values())))
    for reading, part in df.groupby("reading", sort=False):
        pts = part.groupby("point")[list(design)].first()
        if not np.array_equal(pts.index.to_numpy(), np.arange(n)):
            raise DesignError(f"reading {reading!r}: the results hold {len(pts)} points "
                              f"(ids {pts.index.min()}..{pts.index.max()}), the "
                              f"{space.sampler} design {n}: another design, or a partial table")
        for name, want in design.items():
            if not np.allclose(pts[name].to_numpy(), want, rtol=1e-12, atol=0.0):
                raise DesignError(f"reading {reading!r}: {name} of the results is not the "
                                  f"{space.sampler} design of this space (another seed, n or "
                                  f"axes?)")


def _groups(df: pd.DataFrame, space: Space, metrics: Sequence[str], by_scenario: bool):
    for metric in metrics:
        y = outputs(df, space, metric, by_scenario)
        for (reading, scenarios), part in y.groupby(["reading", "scenarios"], sort=False):
            yield metric, reading, scenarios, part.sort_values("point")["value"].to_numpy()


def _rng(seed: int) -> np.random.Generator:
    # a fresh generator per output: the bootstrap intervals of each are reproducible, and
    # SALib's Sobol' analysis would not seed itself from seed=0 (it tests ``if seed``)
    return np.random.default_rng(seed)


def _usable(y: np.ndarray) -> bool:
    # no index without every output, nor of an output that does not vary (0 / 0)
    return bool(np.isfinite(y).all() and np.ptp(y) > 0)


def _row(metric, reading, scenarios, space, i, y) -> dict:
    return {"reading": reading, "scenarios": scenarios, "metric": metric,
            "factor": space.axes[i].factor, "n_points": len(y),
            "missing": int((~np.isfinite(y)).sum()),
            "variance": float(np.nanvar(y)) if np.isfinite(y).any() else np.nan}


def _indices(df: pd.DataFrame, space: Space, metrics: Sequence[str], by_scenario: bool,
             keys: Sequence[str], analyze) -> pd.DataFrame:
    """One row per (reading, scenarios, metric, factor) with the ``keys`` of ``analyze(y)``
    (SALib's result for the outputs ``y`` in design order), NaN where ``y`` is not usable."""
    rows = []
    for metric, reading, scenarios, y in _groups(df, space, metrics, by_scenario):
        si = analyze(y) if _usable(y) else None
        for i in range(len(space.axes)):
            r = _row(metric, reading, scenarios, space, i, y)
            for k in keys:
                r[k] = float(si[k][i]) if si is not None else np.nan
            rows.append(r)
    return pd.DataFrame(rows)


def sobol_indices(df: pd.DataFrame, space: Space,
                  metrics: Sequence[str] = ("escape_rate", "formation_error_mean"),
                  by_scenario: bool = False, conf_level: float = 0.95,
                  num_resamples: int = 1000, seed: int = 0) -> pd.DataFrame:
    """Sobol' indices of each metric to each factor from a ``saltelli`` design's results.

    Tidy: one row per (reading, scenarios, metric, factor) with ``S1``, ``S1_conf``, ``ST``,
    ``ST_conf`` (half-widths of the bootstrap ``conf_level`` intervals), ``n_points``,
    ``missing`` (points without an output: a formation that never formed in any scenario) and
    ``variance`` (of the output). Indices are NaN where an output is missing or constant.
    """
    from SALib.analyze import sobol

    if space.sampler != "saltelli":
        raise DesignError(f"sweep.space.sampler is {space.sampler!r}: Sobol' indices need the "
                          f"saltelli design")
    return _indices(df, space, metrics, by_scenario, ("S1", "S1_conf", "ST", "ST_conf"),
                    lambda y: sobol.analyze(space.salib_problem(), y, calc_second_order=False,
                                            num_resamples=num_resamples, conf_level=conf_level,
                                            seed=_rng(seed)))


def morris_indices(df: pd.DataFrame, space: Space,
                   metrics: Sequence[str] = ("escape_rate", "formation_error_mean"),
                   by_scenario: bool = False, conf_level: float = 0.95,
                   num_resamples: int = 1000, seed: int = 0) -> pd.DataFrame:
    """Morris screening of each metric from a ``morris`` design's results.

    Tidy: one row per (reading, scenarios, metric, factor) with ``mu_star``, ``mu_star_conf``
    (bootstrap half-width), ``mu`` and ``sigma``, in metric units per full range of the factor,
    and ``n_points``, ``missing``, ``variance`` as :func:`sobol_indices`.
    """
    from SALib.analyze import morris

    if space.sampler != "morris":
        raise DesignError(f"sweep.space.sampler is {space.sampler!r}: Morris screening needs "
                          f"the morris design")
    x = space.unit_design()  # the design itself: elementary effects need its exact steps
    return _indices(df, space, metrics, by_scenario, ("mu_star", "mu_star_conf", "mu", "sigma"),
                    lambda y: morris.analyze(space.salib_problem(), x, y,
                                             num_resamples=num_resamples, conf_level=conf_level,
                                             num_levels=space.levels, seed=_rng(seed)))


def _short(factor: str) -> str:
    return " - ".join(names.leaf(p) for p in factor.split(" - "))


def plot_indices(indices: pd.DataFrame, title: str = ""):
    """Bar charts of :func:`sobol_indices` (``S1`` and ``ST`` per factor) or
    :func:`morris_indices` (``mu*`` and ``sigma``), with the confidence intervals as error
    bars: one panel per metric (rows) and (reading, scenarios) (columns)."""
    sobol = "S1" in indices.columns
    bars = ([("S1", "S1_conf", "first order $S_1$"), ("ST", "ST_conf", "total $S_T$")]
            if sobol else [("mu_star", "mu_star_conf", r"$\mu^*$"), ("sigma", None, r"$\sigma$")])
    metrics = list(dict.fromkeys(indices["metric"]))
    cols = list(dict.fromkeys(zip(indices["reading"], indices["scenarios"], strict=True)))
    fig, axes = plt.subplots(len(metrics), len(cols), squeeze=False, dpi=100,
                             figsize=(min(4.8 * len(cols), 16), 3.4 * len(metrics)))
    for (mi, metric), (ci, (reading, scenarios)) in (
            (m, c) for m in enumerate(metrics) for c in enumerate(cols)):
        ax = axes[mi][ci]
        part = indices[(indices["metric"] == metric) & (indices["reading"] == reading)
                       & (indices["scenarios"] == scenarios)]
        x = np.arange(len(part))
        width = 0.8 / len(bars)
        for j, (key, conf, label) in enumerate(bars):
            err = part[conf].to_numpy() if conf else None
            ax.bar(x + (j - (len(bars) - 1) / 2) * width, part[key].to_numpy(), width,
                   yerr=err, capsize=3, label=label, color=f"C{j}")
        ax.set_xticks(x, [_short(f) for f in part["factor"]])
        ax.axhline(0, color="0.3", lw=0.8)
        if sobol:
            ax.set_ylim(min(-0.1, ax.get_ylim()[0]), max(1.05, ax.get_ylim()[1]))
        note = "" if part["missing"].iloc[0] == 0 else f", {part['missing'].iloc[0]} missing"
        if not np.isfinite(part[bars[0][0]]).any():
            ax.text(0.5, 0.5, "n/a (output missing or constant)", ha="center",
                    transform=ax.transAxes)
        ax.set_title(f"{metric}\n{reading}, scenarios: {scenarios} "
                     f"({part['n_points'].iloc[0]} points{note})", fontsize=9)
        if mi == 0 and ci == 0:
            ax.legend(fontsize=8)
    if title:
        fig.suptitle(title, fontsize=11)
    fig.tight_layout()
    return fig
