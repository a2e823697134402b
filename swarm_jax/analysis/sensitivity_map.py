"""The autodiff sensitivity map: the :func:`elasticities` ``(g / m) dm/dg`` of the derivatives
that :func:`swarm_jax.sensitivity.sensitivities` returns (metrics x parameters, dimensionless),
and :func:`plot_sensitivity_map`, which draws them on one colour scale.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from matplotlib import colors as mcolors

from swarm_jax import plots as P
from swarm_jax.analysis.labels import SYMBOLS
from swarm_jax.params import Params, flat_params

plt = P.plt


def elasticities(sens: pd.DataFrame, params: Params | None = None) -> pd.DataFrame:
    """``(g / m) dm/dg``: the relative change of each metric per relative change of each
    parameter, from the frame of :func:`swarm_jax.sensitivity.sensitivities`.

    Rows: the differentiable metrics whose value is not 0; columns: the parameters
    differentiated by. Dimensionless, so one colour scale serves every pair. NaN for a
    parameter whose value is 0 (``k_ov`` in Table I): its elasticity is undefined.
    """
    params = Params() if params is None else params
    flat = flat_params(params)
    d = sens[sens["differentiable"].astype(bool)]
    value = d["value"].to_numpy(float)
    d = d[np.abs(value) > 1e-9]
    wrt = [c for c in d.columns if c in flat]
    g = np.array([flat[c] for c in wrt], float)
    out = d[wrt].to_numpy(float) * g[None, :] / d["value"].to_numpy(float)[:, None]
    out[:, g == 0] = np.nan  # a gain at 0 has no relative change: undefined, not 0
    return pd.DataFrame(out, index=d.index, columns=wrt)


def plot_sensitivity_map(elast: pd.DataFrame, ax=None, title: str = ""):
    """Metrics x parameters, coloured by elasticity on a symmetric log scale (red: the metric
    grows with the parameter, blue: it shrinks), the value written in each cell."""
    own = ax is None
    if own:
        _, ax = plt.subplots(figsize=(13, 0.55 * len(elast) + 2.6), dpi=100)
    e = elast.to_numpy(float)
    top = np.nanmax(np.abs(e)) if np.isfinite(e).any() else 1.0
    top = max(top, 1e-3)
    norm = mcolors.SymLogNorm(linthresh=min(0.01, top), vmin=-top, vmax=top, base=10)
    im = ax.imshow(np.ma.masked_invalid(e), cmap="RdBu_r", norm=norm, aspect="auto")
    ax.set_facecolor("0.8")
    for (i, j), v in np.ndenumerate(e):
        dark = np.isfinite(v) and abs(float(norm(v)) - 0.5) > 0.3
        ax.text(j, i, _short(v), ha="center", va="center", fontsize=8,
                color="w" if dark else "k")
    ax.set_xticks(range(e.shape[1]), [SYMBOLS.get(c, c) for c in elast.columns], fontsize=11)
    ax.set_yticks(range(e.shape[0]), [m.replace("_", " ") for m in elast.index], fontsize=9)
    ax.set_xlabel("parameter g (Table I symbol); n/a: g = 0 in Table I, elasticity undefined")
    ax.set_ylabel("metric m (mean over scenarios)")
    ax.figure.colorbar(im, ax=ax, label="elasticity (g/m) dm/dg (dimensionless, symlog)")
    ax.set_title(title or "Autodiff sensitivity: relative change of each metric per "
                 "relative change of each parameter", fontsize=10)
    return ax.figure if own else ax


def _short(v: float) -> str:
    if np.isnan(v):
        return "n/a"
    if v == 0 or abs(v) >= 100:
        return f"{v:.0f}"
    return f"{v:.2g}" if abs(v) >= 0.01 else f"{v:.0e}"
